"""Figures: the scene, dictionary atoms on the map, and predicted sets (paper Fig. 4 style).

All functions draw on a given matplotlib ``Axes`` (or make one) and return it; nothing is
shown or saved implicitly. Import matplotlib with a non-interactive backend in scripts.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .dictionary.grid import GridSpec
from .evaluation.metrics import calibration_bins, expected_calibration_error
from .prediction import PredictionSet
from .scene.scene import Scene

__all__ = ["plot_scene", "plot_atoms", "plot_prediction", "plot_comparison", "plot_reliability"]

CURB_COLOR = "#2e8b3a"
OBS_COLOR = "#e75480"
FUTURE_COLOR = "#1f5fbf"
PRED_COLOR = "#d62728"


def _axes(ax=None, figsize=(6, 6)):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=figsize)
    return ax


def plot_scene(scene: Scene | None, ax=None, show_zones: bool = True, show_labels: bool = False):
    """Curbs (green), crosswalks (hatched grey) and corner zones (dotted) of a scene."""
    ax = _axes(ax)
    if scene is not None:
        m = scene.map
        for cw in m.crosswalks.values():
            poly = np.vstack([cw.polygon, cw.polygon[:1]])
            ax.fill(poly[:, 0], poly[:, 1], facecolor="0.85", edgecolor="0.6", hatch="///",
                    linewidth=0.5, zorder=0)
            if show_labels:
                c = cw.polygon.mean(0)
                ax.text(c[0], c[1], f"{cw.id}\n({cw.signal_id})", fontsize=6, ha="center")
        for c in m.curbs.values():
            ax.plot(c.points[:, 0], c.points[:, 1], color=CURB_COLOR, lw=2, zorder=1)
        if show_zones:
            for corner in m.corners.values():
                if corner.zone is not None:
                    z = np.vstack([corner.zone, corner.zone[:1]])
                    ax.plot(z[:, 0], z[:, 1], ls=":", color="0.4", lw=0.8, zorder=1)
                if show_labels:
                    ax.annotate(corner.id, corner.point, fontsize=7, color="0.3")
        x0, y0, x1, y1 = m.roi
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return ax


def plot_atoms(atoms, grid: GridSpec, scene: Scene | None = None, ax=None,
               atom_ids: Sequence[int] | None = None, min_activeness: float = 0.05,
               cmap: str = "tab20"):
    """Dictionary atoms as arrows per grid cell, one colour per atom (DPGP's plotSparseCodeAtom).

    Parameters
    ----------
    atoms : (K, 3G) tensor or array
    grid : GridSpec with G cells (a model's ``grid_``: with ``frame="corner"`` its cells are
        in corner coordinates, so pass ``scene=None`` there)
    atom_ids : atoms to draw (default all)
    min_activeness : cells whose activeness is below this fraction of the atom's maximum are
        not drawn
    """
    import matplotlib.pyplot as plt

    ax = _axes(ax, figsize=(7, 7))
    plot_scene(scene, ax, show_zones=False)
    A = np.asarray(atoms.detach().cpu() if hasattr(atoms, "detach") else atoms)
    G = grid.n_cells
    centers = grid.centers()
    ids = range(A.shape[0]) if atom_ids is None else atom_ids
    colors = plt.get_cmap(cmap)
    for k in ids:
        vx, vy, act = A[k, :G], A[k, G:2 * G], A[k, 2 * G:]
        if act.max() <= 0:
            continue
        on = act >= min_activeness * act.max()
        sp = np.hypot(vx[on], vy[on])
        u = np.where(sp > 1e-9, vx[on] / np.maximum(sp, 1e-9), 0.0)
        v = np.where(sp > 1e-9, vy[on] / np.maximum(sp, 1e-9), 0.0)
        ax.quiver(centers[on, 0], centers[on, 1], u, v, color=colors(k % 20), angles="xy",
                  scale_units="xy", scale=1.0 / (0.8 * grid.cell), width=0.004,
                  label=f"atom {k}")
    if scene is None:
        ax.autoscale()
    ax.set_title("Dictionary atoms")
    return ax


def plot_prediction(pred: PredictionSet, observed_xy: np.ndarray, future_xy: np.ndarray | None = None,
                    scene: Scene | None = None, train_tracks=None, ax=None, zoom: float | None = 18.0,
                    title: str | None = None, show_std: bool = True):
    """A prediction in the paper's Fig. 4 style.

    Curbs green, training tracks grey, observed path pink, true future dashed blue, predicted
    candidates red with line width and label by weight, shaded by their 2-sigma radius.
    """
    from matplotlib.patches import Circle

    ax = _axes(ax)
    plot_scene(scene, ax, show_zones=False)
    if train_tracks is not None:
        for tr in train_tracks:
            ax.plot(tr.xy[:, 0], tr.xy[:, 1], color="0.75", lw=0.4, zorder=0)
    obs = np.asarray(observed_xy)
    ax.plot(obs[:, 0], obs[:, 1], color=OBS_COLOR, lw=2.5, label="observed", zorder=3)
    if future_xy is not None:
        fut = np.asarray(future_xy)
        ax.plot(fut[:, 0], fut[:, 1], ls="--", color=FUTURE_COLOR, lw=2, label="true future",
                zorder=3)
    for j in np.argsort(pred.weights):
        w = pred.weights[j]
        if w < 1e-3:
            continue
        path = pred.paths[j]
        if show_std:
            for h in range(0, path.shape[0], 5):
                ax.add_patch(Circle(path[h], 2 * pred.std[j, h], color=PRED_COLOR,
                                    alpha=0.04 + 0.1 * w, lw=0))
        ax.plot(path[:, 0], path[:, 1], color=PRED_COLOR, lw=0.8 + 3.0 * w, alpha=0.5 + 0.5 * w,
                zorder=4)
        ax.annotate(f"{w:.2f}", path[-1], fontsize=7, color=PRED_COLOR, zorder=5)
    if zoom is not None:
        c = obs[-1]
        ax.set_xlim(c[0] - zoom, c[0] + zoom)
        ax.set_ylim(c[1] - zoom, c[1] + zoom)
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_comparison(rows, scene: Scene | None = None, train_tracks=None, zoom: float = 15.0):
    """A grid of predictions: ``rows`` is a list of ``(observed_xy, future_xy, {name: pred})``.

    Returns the matplotlib Figure (rows = test cases, columns = methods).
    """
    import matplotlib.pyplot as plt

    names = list(rows[0][2])
    fig, axes = plt.subplots(len(rows), len(names), figsize=(3.2 * len(names), 3.2 * len(rows)),
                             squeeze=False)
    for r, (obs, fut, preds) in enumerate(rows):
        for c, name in enumerate(names):
            plot_prediction(preds[name], obs, fut, scene, train_tracks, ax=axes[r, c], zoom=zoom,
                            title=name if r == 0 else None)
            axes[r, c].set_xlabel("")
            axes[r, c].set_ylabel("")
    fig.tight_layout()
    return fig


def plot_reliability(curves: Mapping, ax=None, n_bins: int = 10, max_marker: float = 400.0):
    """Reliability diagram of the candidate weights of one or more methods.

    For each method the pooled (confidence, hit) pairs are binned with
    :func:`~bayes_casnsc.evaluation.metrics.calibration_bins` (``n_bins`` equal-width bins on
    ``[0, 1]``) and the accuracy of each non-empty bin is drawn against its mean confidence,
    with the marker area proportional to the bin's share of the method's pairs (the bin
    counts). The dashed diagonal is perfect calibration: points below it are over-confident
    bins, points above under-confident ones. The legend gives each method's expected
    calibration error (:func:`~bayes_casnsc.evaluation.metrics.expected_calibration_error`) and its
    number of pairs.

    Parameters
    ----------
    curves : mapping of str to (confidences, hits)
        Per method, ``confidences : (N,)`` in ``[0, 1]`` (the normalised weights of all its
        candidates over all test cases) and ``hits : (N,)`` bool (from
        :func:`~bayes_casnsc.evaluation.metrics.candidate_hits`).
    ax : matplotlib Axes, optional
        Drawn on; a new ``5 x 5`` inch figure when omitted.
    n_bins : int, default 10
    max_marker : float, default 400.0
        Marker area (points^2) of a bin holding all of a method's pairs.

    Returns
    -------
    ax : matplotlib Axes
        Its ``.figure`` is the figure.

    Raises
    ------
    ValueError
        On an empty ``curves`` or invalid pairs (see ``calibration_bins``).
    """
    if not isinstance(curves, Mapping) or len(curves) == 0:
        raise ValueError(
            "curves must be a non-empty mapping of method name -> (confidences, hits), "
            f"got {curves!r}"
        )
    ax = _axes(ax, figsize=(5, 5))
    ax.plot([0.0, 1.0], [0.0, 1.0], ls="--", color="0.5", lw=1, label="perfectly calibrated")
    for name, pair in curves.items():
        try:
            conf, hits = pair
        except (TypeError, ValueError):
            raise ValueError(
                f"curves[{name!r}] must be a (confidences, hits) pair, got {type(pair).__name__}"
            ) from None
        bins = calibration_bins(conf, hits, n_bins)
        ece = expected_calibration_error(conf, hits, n_bins)
        full = bins.count > 0
        share = bins.count[full] / bins.count.sum()
        (line,) = ax.plot(bins.confidence[full], bins.accuracy[full], lw=1.2,
                          label=f"{name} (ECE {ece:.3f}, n={int(bins.count.sum())})")
        ax.scatter(bins.confidence[full], bins.accuracy[full], s=10.0 + max_marker * share,
                   color=line.get_color(), alpha=0.7, edgecolors="white", zorder=3)
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(0.0, 1.0)
    ax.set_aspect("equal")
    ax.set_xlabel("confidence (candidate weight)")
    ax.set_ylabel("accuracy (fraction correct)")
    ax.set_title("Reliability diagram (marker area ~ bin count)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    return ax
