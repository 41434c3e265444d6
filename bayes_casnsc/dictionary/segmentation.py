"""Segmentation of training trajectories into dictionary atoms and transition counts.

Each moving sample of trajectory ``i`` in cell ``c`` with unit velocity ``u`` gets the atom

.. math:: \\ell = \\arg\\max_k \\; s_{ik} \\, (a_k(c) + \\beta\\, v_k(c) \\cdot u),

the atom whose code-weighted activeness explains the cell best, with the agreement of the
atom's velocity with the sample's heading (weight ``beta``) separating atoms that share a cell
in opposite directions. Samples that are not moving or lie outside the grid take the label of
the nearest labelled sample. Runs shorter than ``min_length`` samples are merged into a
neighbouring run (the one whose atom scores higher on the short run), repeatedly, shortest
first.

Transition counts (Chen et al. 2016, Sec. III-B; Habibi et al., Sec. II-B):
``T[i, j]`` (i != j) is the number of trajectories in which a run of atom ``i`` is directly
followed by a run of atom ``j``; ``T[i, i]`` is the number of trajectories that use atom ``i``.
``ends[i]`` counts trajectories whose last run is atom ``i`` (used as the prior weight of
"stay on the current atom").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..data.tracks import Track
from .grid import GridSpec, grid_samples

__all__ = ["Segmentation", "segment_tracks", "runs", "purity"]


def runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal constant runs ``(label, start, stop)`` (stop exclusive) of a 1-D label array."""
    labels = np.asarray(labels)
    if labels.size == 0:
        return []
    cut = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    starts = np.r_[0, cut]
    stops = np.r_[cut, labels.size]
    return [(int(labels[a]), int(a), int(b)) for a, b in zip(starts, stops)]


@dataclass(frozen=True, eq=False)
class Segmentation:
    """Per-sample atom labels of the training tracks and the transition counts.

    Attributes
    ----------
    labels : list of (T_i,) int arrays
    transitions : (K, K) int array, ``T``
    ends : (K,) int array
    """

    labels: list
    transitions: np.ndarray
    ends: np.ndarray

    def sequences(self) -> list[list[int]]:
        """Atom sequence (run labels in order) of each track."""
        return [[r[0] for r in runs(lab)] for lab in self.labels]


def _fill_unlabelled(lab: np.ndarray) -> np.ndarray:
    """Replace ``-1`` entries by the nearest labelled entry (ties: the earlier one)."""
    ok = np.flatnonzero(lab >= 0)
    if ok.size == 0:
        return lab
    idx = np.arange(lab.size)
    pos = np.clip(np.searchsorted(ok, idx), 1, max(ok.size - 1, 1))
    if ok.size == 1:
        return np.full_like(lab, lab[ok[0]])
    left, right = ok[pos - 1], ok[pos]
    nearest = np.where(np.abs(idx - left) <= np.abs(right - idx), left, right)
    return lab[nearest]


def _merge_short_runs(lab: np.ndarray, scores: np.ndarray, min_length: int) -> np.ndarray:
    lab = lab.copy()
    while True:
        rs = runs(lab)
        if len(rs) <= 1:
            return lab
        lengths = [b - a for _, a, b in rs]
        k = int(np.argmin(lengths))
        if lengths[k] >= min_length:
            return lab
        _, a, b = rs[k]
        options = []
        if k > 0:
            options.append(rs[k - 1][0])
        if k < len(rs) - 1:
            options.append(rs[k + 1][0])
        best = max(options, key=lambda atom: scores[a:b, atom].sum())
        lab[a:b] = best


def segment_tracks(
    tracks: Sequence[Track],
    atoms: torch.Tensor,
    codes: torch.Tensor,
    grid: GridSpec,
    dt: float,
    min_length: int = 10,
    velocity_weight: float = 1.0,
    min_speed: float = 0.2,
    frame=None,
) -> Segmentation:
    """Label each sample of each track with an atom and count transitions.

    Parameters
    ----------
    tracks : sequence of n Track (uniform ``dt``)
    atoms : (K, 3G) tensor of ASNSC atoms on ``grid`` (G cells)
    codes : (n, K) tensor of the tracks' nonnegative codes
    grid : GridSpec
    dt : float
    min_length : int, shortest run kept (samples)
    velocity_weight : float, ``beta`` above
    min_speed : float, m/s
    frame : optional, the grid's frame (:func:`~bayes_casnsc.dictionary.grid.grid_samples`)

    Returns
    -------
    Segmentation
    """
    K = atoms.shape[0]
    G = grid.n_cells
    if atoms.shape[1] != 3 * G:
        raise ValueError(f"atoms have {atoms.shape[1]} columns, grid needs 3*{G}")
    if codes.shape != (len(tracks), K):
        raise ValueError(f"codes must have shape ({len(tracks)}, {K}), got {tuple(codes.shape)}")
    A = atoms.detach().cpu().double().numpy()
    vx, vy, act = A[:, :G], A[:, G:2 * G], A[:, 2 * G:]  # (K, G) each
    S = codes.detach().cpu().double().numpy()
    labels = []
    T = np.zeros((K, K), dtype=np.int64)
    ends = np.zeros(K, dtype=np.int64)
    for i, tr in enumerate(tracks):
        u, moving, cells = grid_samples(tr, grid, dt, min_speed, frame)
        ok = moving & (cells >= 0)
        c = np.where(ok, cells, 0)
        score = S[i][None, :] * (
            act[:, c].T + velocity_weight * (vx[:, c].T * u[:, :1] + vy[:, c].T * u[:, 1:])
        )  # (T, K)
        lab = np.where(ok, np.argmax(score, axis=1), -1)
        if not (lab >= 0).any():
            # no moving sample on the grid: the atom with the largest code explains the track
            lab = np.full(len(tr), int(np.argmax(S[i])), dtype=np.int64)
        lab = _fill_unlabelled(lab)
        lab = _merge_short_runs(lab, np.where(ok[:, None], score, 0.0), min_length)
        labels.append(lab)
        seq = [r[0] for r in runs(lab)]
        for a in set(seq):
            T[a, a] += 1
        for a, b in set(zip(seq[:-1], seq[1:])):
            T[a, b] += 1
        ends[seq[-1]] += 1
    return Segmentation(labels=labels, transitions=T, ends=ends)


def purity(pred_labels: Sequence[np.ndarray], true_labels: Sequence[np.ndarray],
           mask: Sequence[np.ndarray] | None = None) -> float:
    """Cluster purity of predicted atom labels against ground-truth segment labels.

    ``purity = (1 / N) sum_k max_s |{samples with atom k and true segment s}|`` over all
    (masked) samples.
    """
    p = np.concatenate([np.asarray(x) for x in pred_labels])
    t = np.concatenate([np.asarray(x) for x in true_labels])
    if p.shape != t.shape:
        raise ValueError(f"label arrays differ in total length: {p.shape} vs {t.shape}")
    if mask is not None:
        m = np.concatenate([np.asarray(x, dtype=bool) for x in mask])
        p, t = p[m], t[m]
    if p.size == 0:
        raise ValueError("no samples to compute purity on")
    total = 0
    for k in np.unique(p):
        _, counts = np.unique(t[p == k], return_counts=True)
        total += counts.max()
    return float(total / p.size)
