"""ARD relevance: what the transition GPs learned about each feature.

With an ARD squared-exponential kernel each feature ``i`` has a length scale ``l_i``; a short
length scale means the velocity field changes quickly along that feature, so the feature is
*relevant* (Rasmussen & Williams 2006, Sec. 5.1). Relevance is reported as ``1 / l_i`` in the
feature's own units (metres for positions and curb distances, the ``tr`` code for the light).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .features import get_feature_set

__all__ = ["length_scales", "ard_relevance", "plot_ard", "ard_report", "ard_markdown"]


def length_scales(model, transitions_only: bool = False) -> np.ndarray:
    """Fitted length scales of every GP of a fitted CASNSC model: ``(G, 2, d)``.

    ``G`` patterns (unitary and transition, or transitions only), the two outputs ``v_x`` and
    ``v_y``, ``d`` features of the model's feature set, in the features' own units
    (:attr:`~bayes_casnsc.patterns.GPPosterior.feature_lengthscale`).
    """
    model._check_fitted()
    keys = [k for k in sorted(model.gps_) if not transitions_only or k[0] != k[1]]
    if not keys:
        raise ValueError("the model has no GP pattern of the requested kind")
    return np.stack([model.gps_[k].feature_lengthscale.numpy() for k in keys])


def ard_relevance(model, transitions_only: bool = False) -> list[dict]:
    """Per-feature summary of the fitted length scales (both outputs, all patterns).

    Returns
    -------
    list of dicts, one per feature: ``feature``, ``median_lengthscale``, ``q25``, ``q75``,
    ``median_relevance`` (``1 / l``), ``n`` (number of length scales summarised).
    """
    ls = length_scales(model, transitions_only)  # (G, 2, d)
    names = get_feature_set(model.feature_set).dims
    out = []
    for i, name in enumerate(names):
        v = ls[..., i].ravel()
        out.append({
            "feature": name,
            "median_lengthscale": float(np.median(v)),
            "q25": float(np.quantile(v, 0.25)),
            "q75": float(np.quantile(v, 0.75)),
            "median_relevance": float(np.median(1.0 / v)),
            "n": int(v.size),
        })
    return out


def plot_ard(models: Mapping[str, object], ax=None, transitions_only: bool = False):
    """Box plots of ``log10`` length scale per feature, one group per model (feature set)."""
    import matplotlib.pyplot as plt

    if ax is None:
        n_boxes = sum(len(get_feature_set(m.feature_set).dims) for m in models.values())
        _, ax = plt.subplots(figsize=(max(5.0, 0.85 * n_boxes + 1.0), 4))
    data, labels, pos, p = [], [], [], 0
    for name, m in models.items():
        ls = length_scales(m, transitions_only)
        for i, f in enumerate(get_feature_set(m.feature_set).dims):
            data.append(np.log10(ls[..., i].ravel()))
            labels.append(f"{name}\n{f}")
            pos.append(p)
            p += 1
        p += 0.6
    ax.boxplot(data, positions=pos, widths=0.6)
    ax.set_xticks(pos)
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylabel("log10 length scale (shorter = more relevant)")
    ax.set_title("ARD length scales of the GP motion patterns")
    return ax


def ard_report(tracks, scene, feature_sets=("asnsc", "casnsc1", "casnsc2", "casnsc3"),
               progress: bool = False, **fit_kwargs) -> tuple[dict, dict]:
    """Fit one CASNSC model per feature set and summarise its length scales.

    Returns ``(models, table)``: both keyed by method name (``ASNSC``, ``CASNSC-1``, ...),
    ``table[name]`` as returned by :func:`ard_relevance`.
    """
    from .casnsc.estimator import CASNSC

    models, table = {}, {}
    for fs in feature_sets:
        m = CASNSC(feature_set=fs, progress=progress, **fit_kwargs).fit(tracks, scene)
        models[m.method] = m
        table[m.method] = ard_relevance(m)
    return models, table


def ard_markdown(table: Mapping[str, list]) -> str:
    """Markdown table of :func:`ard_report`'s summary."""
    lines = ["| method | feature | median l | IQR | median 1/l |", "|---|---|---|---|---|"]
    for name, rows in table.items():
        for r in rows:
            lines.append(f"| {name} | {r['feature']} | {r['median_lengthscale']:.2f} | "
                         f"[{r['q25']:.2f}, {r['q75']:.2f}] | {r['median_relevance']:.3f} |")
    return "\n".join(lines) + "\n"
