"""Tests of bayes_casnsc.plotting.plot_reliability (headless, MPLBACKEND=Agg)."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from bayes_casnsc.evaluation.metrics import candidate_hits, expected_calibration_error  # noqa: E402
from bayes_casnsc.plotting import plot_reliability  # noqa: E402


def _curves():
    rng = np.random.default_rng(0)
    w = rng.dirichlet(np.ones(4), size=50)  # 50 cases, 4 candidates
    correct = np.array([rng.choice(4, p=p) for p in w])  # calibrated by construction
    good = (w.ravel(), candidate_hits(w, correct).ravel())
    single = (np.ones(50), rng.random(50) < 0.7)  # a J = 1 method
    return {"calibrated": good, "constant velocity": single}


def test_plot_reliability_returns_axes_headless(tmp_path):
    assert matplotlib.get_backend().lower() == "agg"
    curves = _curves()
    ax = plot_reliability(curves)
    fig = ax.figure
    assert isinstance(fig, matplotlib.figure.Figure)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == "perfectly calibrated"
    for name, (conf, hits) in curves.items():
        ece = expected_calibration_error(conf, hits)
        assert any(lab.startswith(f"{name} (ECE {ece:.3f}") for lab in labels)
    # diagonal + one line per method, one scatter (marker sizes = bin counts) per method
    assert len(ax.lines) == 3 and len(ax.collections) == 2
    sizes = ax.collections[1].get_sizes()  # the J = 1 method: one bin with all pairs
    assert sizes.tolist() == [410.0]
    assert ax.get_xlim() == (0.0, 1.0) and ax.get_ylim() == (0.0, 1.0)
    fig.savefig(tmp_path / "reliability.png")
    assert (tmp_path / "reliability.png").stat().st_size > 0
    plt.close(fig)


def test_plot_reliability_on_given_axes_and_bins():
    fig, (a, b) = plt.subplots(1, 2)
    out = plot_reliability(_curves(), ax=b, n_bins=5)
    assert out is b and not a.lines
    # at most n_bins points per method
    assert all(len(line.get_xdata()) <= 5 for line in b.lines[1:])
    plt.close(fig)


def test_plot_reliability_errors():
    with pytest.raises(ValueError, match="non-empty mapping"):
        plot_reliability({})
    with pytest.raises(ValueError, match="pair"):
        plot_reliability({"m": np.ones(3)})
    with pytest.raises(ValueError, match="confidences"):
        plot_reliability({"m": ([0.5, 1.5], [0, 1])})
    plt.close("all")
