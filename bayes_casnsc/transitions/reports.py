"""Reports of a fitted :class:`~.bayes.BayesianTransitionModel`: the Markdown table of its
context weights and the plot of a context effect.

The functions read a fitted model through its public methods only (``w_summary``,
``predict_proba``, ``feature_names_``), so this module does not import :mod:`.bayes`, which
imports it for :meth:`~.bayes.BayesianTransitionModel.summary_markdown`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..exceptions import ParameterError
from .context import check_phi
from .data import check_source

__all__ = ["summary_markdown", "plot_context_effect"]


def summary_markdown(model: Any, min_source_rows: int = 0,
                     only_credible: bool = False, max_rows: int | None = None) -> str:
    """The :meth:`~.bayes.BayesianTransitionModel.w_summary` table of ``model`` in Markdown,
    followed by the pooled scales ``tau_f`` (with pooling).

    Parameters
    ----------
    model : fitted BayesianTransitionModel
    min_source_rows : int, keep sources with at least this many rows
    only_credible : bool, keep entries whose 90% interval excludes 0
    max_rows : int, optional, keep the entries with the largest ``|mean|``

    Returns
    -------
    str
    """
    rows = [r for r in model.w_summary() if r["n_source"] >= min_source_rows
            and (not only_credible or r["q05"] > 0 or r["q95"] < 0)]
    if max_rows is not None:
        rows = sorted(rows, key=lambda r: -abs(r["mean"]))[:max_rows]
        rows.sort(key=lambda r: (r["source"], r["target"], r["feature"]))
    lines = ["| source | target | n(k) | n(k->j) | feature | mean | 90% interval | P(w>0) |",
             "|---:|---:|---:|---:|:---|---:|:---:|---:|"]
    for r in rows:
        lines.append(f"| {r['source']} | {r['target']}{' (stay)' if r['source'] == r['target'] else ''}"
                     f" | {r['n_source']} | {r['n_pair']} | {r['feature']} | {r['mean']:+.2f} | "
                     f"[{r['q05']:+.2f}, {r['q95']:+.2f}] | {r['p_pos']:.2f} |")
    if model.tau_samples_ is not None:
        tau = model.tau_samples_.numpy()
        parts = [f"{n} {tau[:, f].mean():.2f} [{np.quantile(tau[:, f], 0.05):.2f}, "
                 f"{np.quantile(tau[:, f], 0.95):.2f}]" for f, n in enumerate(model.feature_names_)]
        lines.append("")
        lines.append("Pooled scales tau_f (mean [90% interval]): " + "; ".join(parts))
    return "\n".join(lines) + "\n"


def _effect_contexts(model: Any, k: int, feature: str, values: np.ndarray,
                     base_phi: np.ndarray | None,
                     link: Mapping[str, float] | None) -> np.ndarray:
    """The contexts ``(m, p)`` of :func:`plot_context_effect` along ``values``."""
    names = model.feature_names_
    if feature not in names:
        raise ParameterError(f"unknown feature {feature!r}; the model has {names}")
    base = model.phi_mean_[k] if base_phi is None else check_phi(base_phi, names)[0]
    phi = np.repeat(base[None, :], values.size, axis=0)
    phi[:, names.index(feature)] = values
    for name, factor in (link or {}).items():
        if name not in names or name == feature:
            raise ParameterError(f"link names an unknown or the plotted feature: {name!r}")
        phi[:, names.index(name)] = float(factor) * values
    return phi


def plot_context_effect(model: Any, k: int, feature: str,
                        values: Sequence[float] = (-1.0, 0.0, 1.0),
                        base_phi: np.ndarray | None = None,
                        link: Mapping[str, float] | None = None, ax: Any = None,
                        show_counts: bool = True, atom_names: Mapping[int, str] | None = None):
    """Plot ``p(j | k, phi)`` against one feature, with 90% posterior bands.

    Parameters
    ----------
    model : fitted BayesianTransitionModel
    k : int, source atom
    feature : str, one of ``model.feature_names_``
    values : sequence of float, values of ``feature`` on the x axis (signals: -1 red, 0
        yellow/unknown, +1 green)
    base_phi : (p,) array, the other features (default: their mean over the source's rows)
    link : dict feature -> factor, optional; these features are set to ``factor * value``
        (e.g. ``{"sig_r": -1.0}`` moves along complementary signal phases, where
        ``sig_r = -sig_l``)
    ax : matplotlib Axes, optional
    show_counts : bool, draw the smoothed count model as dotted lines
    atom_names : dict atom -> str, optional, readable atom names for the legend and title

    Returns
    -------
    matplotlib Axes
    """
    model._check_fitted()
    k = check_source(k, model.support_)
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    P = model.predict_proba_samples(k, _effect_contexts(model, k, feature, values, base_phi, link))
    mean = P.mean(0)
    lo, hi = np.quantile(P, [0.05, 0.95], axis=0)
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(4.5, 3.2))
    cnt = np.exp(model.log_count_proba(k))
    for c, j in enumerate(model.support_[k]):
        label = f"-> {j}" + (" (stay)" if j == k else "")
        if atom_names and j in atom_names and j != k:
            label += f" {atom_names[j]}"
        line, = ax.plot(values, mean[:, c], marker="o", label=label)
        ax.fill_between(values, lo[:, c], hi[:, c], color=line.get_color(), alpha=0.2)
        if show_counts:
            ax.axhline(cnt[c], color=line.get_color(), ls=":", lw=1)
    ax.set_xlabel(feature + "".join(f", {n} = {float(c):+g} {feature}"
                                    for n, c in (link or {}).items()))
    ax.set_ylabel(f"p(next atom | atom {k}, {feature})")
    ax.set_ylim(0, 1)
    name = f" {atom_names[k]}" if atom_names and k in atom_names else ""
    ax.set_title(f"atom {k}{name} ({model.source_rows_[k]} transitions)", fontsize="medium")
    ax.legend(fontsize="small")
    return ax
