import numpy as np
import pytest

from bayes_casnsc.relevance import ard_relevance, length_scales, plot_ard


def test_ard_summary_matches_the_fitted_length_scales(fitted_asnsc):
    ls = length_scales(fitted_asnsc)
    assert ls.shape == (len(fitted_asnsc.gps_), 2, 2)
    rows = ard_relevance(fitted_asnsc)
    assert [r["feature"] for r in rows] == ["x", "y"]
    for i, r in enumerate(rows):
        v = ls[..., i].ravel()
        assert r["median_lengthscale"] == pytest.approx(np.median(v))
        assert r["q25"] <= r["median_lengthscale"] <= r["q75"]
        assert r["median_relevance"] == pytest.approx(np.median(1 / v))
        assert r["n"] == v.size
    trans = length_scales(fitted_asnsc, transitions_only=True)
    assert trans.shape[0] == sum(1 for i, j in fitted_asnsc.gps_ if i != j)
    ax = plot_ard({"ASNSC": fitted_asnsc})
    assert len(ax.get_xticklabels()) == 2
