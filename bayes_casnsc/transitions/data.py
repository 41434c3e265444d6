"""Observed transitions between atoms with their context, and the supports ``S_k``.

:func:`transition_dataset` turns a segmentation into rows ``(k_n, j_n, phi_n)``,
``n = 1..N``: one row per transition between consecutive runs of a track (``phi`` at the
last sample of the source run, or ``lead_s`` seconds earlier) and one "stay" row
``j_n = k_n`` per track, on its last atom (``phi`` at its last sample). A pair ``(k, j)``
repeated within one track is counted once (its first occurrence), as the segmentation's ``T``
counts trajectories, so the row counts equal ``T[k, j]`` (``k != j``) and ``ends[k]`` exactly.

The support ``S_k`` of a source atom ``k`` is the ordered tuple of its allowed next atoms
(``k`` itself for "stay"); the model's outputs follow that order.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dictionary.segmentation import runs
from ..exceptions import DataError, ParameterError
from ..scene.scene import Scene
from ..validation import check_choice
from .context import context_feature_names, transition_context
from .counts import candidate_set

__all__ = ["TransitionData", "transition_dataset", "support_from_counts", "support_from_data",
           "check_support", "support_positions", "support_counts", "check_source"]


@dataclass(frozen=True, eq=False)
class TransitionData:
    """Observed transitions with their context.

    Attributes
    ----------
    source : (N,) int array, source atom ``k_n``
    target : (N,) int array, next atom ``j_n`` (``== k_n`` for "stay": the track ended)
    phi : (N, p) float array, context features at the transition
    feature_names : tuple of p str
    track : (N,) int array, index of the track the row comes from (``-1`` when unknown)
    """

    source: np.ndarray
    target: np.ndarray
    phi: np.ndarray
    feature_names: tuple[str, ...]
    track: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        src = np.asarray(self.source)
        tgt = np.asarray(self.target)
        phi = np.asarray(self.phi, dtype=np.float64)
        for name, a in (("source", src), ("target", tgt)):
            if a.ndim != 1:
                raise DataError(f"{name} must have shape (N,), got {a.shape}")
            if a.size and not np.issubdtype(a.dtype, np.integer):
                raise DataError(f"{name} must hold integer atom indices, got dtype {a.dtype}")
            if a.size and a.min() < 0:
                raise DataError(f"{name} holds a negative atom index: {int(a.min())}")
        n = src.shape[0]
        if tgt.shape != (n,):
            raise DataError(f"target must have shape ({n},), got {tgt.shape}")
        names = tuple(str(x) for x in self.feature_names)
        if phi.ndim != 2 or phi.shape != (n, len(names)):
            raise DataError(f"phi must have shape ({n}, {len(names)}), got {phi.shape}")
        if not np.all(np.isfinite(phi)):
            bad = np.argwhere(~np.isfinite(phi))[0]
            raise DataError(f"phi has a non-finite value {phi[tuple(bad)]} at row {bad[0]}")
        trk = np.full(n, -1, dtype=np.int64) if self.track is None else np.asarray(self.track)
        if trk.shape != (n,):
            raise DataError(f"track must have shape ({n},), got {trk.shape}")
        object.__setattr__(self, "source", src.astype(np.int64))
        object.__setattr__(self, "target", tgt.astype(np.int64))
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "feature_names", names)
        object.__setattr__(self, "track", trk.astype(np.int64))

    def __len__(self) -> int:
        return int(self.source.shape[0])

    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    def counts(self, n_atoms: int) -> tuple[np.ndarray, np.ndarray]:
        """Row counts as the segmentation's ``(transitions (K, K) off-diagonal, ends (K,))``.

        The diagonal of the returned matrix is zero (the segmentation's diagonal counts the
        tracks that use an atom, which this data does not record).
        """
        T = np.zeros((n_atoms, n_atoms), dtype=np.int64)
        stay = self.source == self.target
        np.add.at(T, (self.source[~stay], self.target[~stay]), 1)
        ends = np.bincount(self.source[stay], minlength=n_atoms).astype(np.int64)
        return T, ends


def _context_sample(t: np.ndarray, start: int, stop: int, lead_s: float) -> int:
    """Sample of the run ``[start, stop)`` at which its context is read: the last one with
    ``t <= t[stop - 1] - lead_s``, or the run's first sample."""
    t_end = t[stop - 1] - lead_s + 1e-9  # tolerate rounding of uniform times
    s = start + int(np.searchsorted(t[start:stop], t_end, side="right")) - 1
    return max(s, start)


def _track_rows(labels: np.ndarray, t: np.ndarray, lead_s: float) -> list[tuple[int, int, int]]:
    """``(source, target, context sample)`` of one track: its distinct consecutive run pairs
    (first occurrence) and the stay row of its last run."""
    rs = runs(labels)
    rows, seen = [], set()
    for (a, start, stop), (b, _, _) in zip(rs[:-1], rs[1:]):
        if (a, b) not in seen:
            seen.add((a, b))
            rows.append((a, b, _context_sample(t, start, stop, lead_s)))
    if rs:
        last, start, stop = rs[-1]
        rows.append((last, last, _context_sample(t, start, stop, lead_s)))
    return rows


def transition_dataset(tracks: Sequence[Any], labels: Sequence[np.ndarray], scene: Scene,
                       features: Any = ("signals",), lead_s: float = 0.0,
                       **context_kw: Any) -> TransitionData:
    """Rows ``(source, target, phi)`` of the transitions of a segmentation.

    Parameters
    ----------
    tracks : sequence of n Track (the resampled tracks that were segmented)
    labels : sequence of n (T_i,) int arrays, per-sample atom labels (``model.labels_`` or
        ``segmentation.labels``)
    scene : Scene
    features : context feature groups, see :func:`~.context.transition_context`
    lead_s : float, >= 0; read the context ``lead_s`` seconds before the end of the source
        run (at the run's last sample with ``t <= t_end - lead_s``, or its first sample when
        the run is shorter), e.g. the lead time between a prediction and the transition;
        ``0`` (default) reads it at the run's last sample
    **context_kw : passed to :func:`~.context.transition_context` (``curb_scale``,
        ``curb_clip``)

    Returns
    -------
    TransitionData
        One row per distinct pair of consecutive runs ``(k, j)`` of each track (its first
        occurrence; ``phi`` at the last sample of the ``k`` run) and one stay row ``(k, k)``
        for the last run of each track (``phi`` at the track's last sample). Its
        :meth:`TransitionData.counts` equal the segmentation's off-diagonal ``transitions``
        and ``ends``.
    """
    names = context_feature_names(features)
    if isinstance(lead_s, bool) or not isinstance(lead_s, (int, float)) or not (
            math.isfinite(lead_s) and lead_s >= 0):
        raise ParameterError(f"lead_s must be a finite number >= 0, got {lead_s!r}")
    if len(tracks) != len(labels):
        raise DataError(f"{len(tracks)} tracks but {len(labels)} label arrays")
    src, tgt, trk, at = [], [], [], []
    offset = 0
    for i, (tr, lab) in enumerate(zip(tracks, labels)):
        lab = np.asarray(lab)
        if lab.shape != (len(tr),):
            raise DataError(f"track {i} has {len(tr)} samples but labels of shape {lab.shape}")
        for a, b, s in _track_rows(lab, tr.t, lead_s):
            src.append(a)
            tgt.append(b)
            trk.append(i)
            at.append(offset + s)
        offset += len(tr)
    if src:
        at = np.array(at)
        xy = np.concatenate([np.asarray(tr.xy) for tr in tracks])
        t = np.concatenate([np.asarray(tr.t) for tr in tracks])
        phi, names = transition_context(xy[at], t[at], scene, features, **context_kw)
    else:
        phi = np.zeros((0, len(names)))
    return TransitionData(source=np.array(src, dtype=np.int64), target=np.array(tgt, dtype=np.int64),
                          phi=phi, feature_names=names, track=np.array(trk, dtype=np.int64))


# ---------------------------------------------------------------------------- supports
def support_from_counts(transitions: np.ndarray, ends: np.ndarray) -> dict[int, list[int]]:
    """The predictor's candidate rule from counts, ``{k: candidate_set(transitions, ends, k)}``
    for every atom ``k`` (:func:`~.counts.candidate_set`: ``[j != k with T[k, j] > 0]``, then
    ``k`` when ``ends[k] > 0`` or there is no other candidate).

    The predictor also drops pairs without a GP pattern; pass ``{k: model.candidates(k)}`` to
    use its exact candidate sets.
    """
    T, ends = np.asarray(transitions), np.asarray(ends)
    n = max(T.shape[:1] + ends.shape[:1], default=1)  # bad shapes reach candidate_set's check
    return {k: candidate_set(T, ends, k) for k in range(n)}


def support_from_data(data: TransitionData) -> dict[int, list[int]]:
    """``{k: sorted observed targets of k}`` for every source in ``data``."""
    return {int(k): sorted(int(j) for j in np.unique(data.target[data.source == k]))
            for k in np.unique(data.source)}


def check_support(support: Any) -> dict[int, tuple[int, ...]]:
    """``support`` (a non-empty mapping ``k -> next atoms``) as ``{k: tuple S_k}``."""
    if not isinstance(support, Mapping) or not support:
        raise ParameterError("support must be a non-empty dict k -> list of next atoms")
    sup: dict[int, tuple[int, ...]] = {}
    for k, js in support.items():
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise ParameterError(f"support key must be an atom index >= 0, got {k!r}")
        js = tuple(int(j) for j in js)
        if not js:
            raise ParameterError(f"support[{k}] is empty")
        if len(set(js)) != len(js) or min(js) < 0:
            raise ParameterError(f"support[{k}] must hold distinct atom indices >= 0, got {js}")
        sup[int(k)] = js
    return sup


def support_positions(data: TransitionData, support: Mapping[int, tuple[int, ...]],
                      unsupported: str = "error") -> tuple[np.ndarray, np.ndarray]:
    """Where each row's target lies in its source's support.

    Parameters
    ----------
    data : TransitionData
    support : dict k -> tuple ``S_k`` (:func:`check_support`)
    unsupported : ``"error"`` (raise on a row outside the support) or ``"drop"``

    Returns
    -------
    keep : (N,) bool array, the rows inside the support
    pos : (N,) int array, the position of ``j_n`` in ``S_{k_n}`` (0 for dropped rows)
    """
    check_choice("unsupported", unsupported, ("error", "drop"))
    keep = np.ones(len(data), dtype=bool)
    pos = np.zeros(len(data), dtype=np.int64)
    for n, (k, j) in enumerate(zip(data.source.tolist(), data.target.tolist())):
        if k in support and j in support[k]:
            pos[n] = support[k].index(j)
        elif unsupported == "drop":
            keep[n] = False
        elif k not in support:
            raise DataError(f"row {n}: source atom {k} is not in the support "
                            f"(known sources: {sorted(support)})")
        else:
            raise DataError(f"row {n}: transition {k} -> {j} is outside support[{k}] = "
                            f"{list(support[k])}; pass unsupported='drop' to ignore such rows")
    return keep, pos


def support_counts(data: TransitionData, support: Mapping[int, tuple[int, ...]],
                   keep: np.ndarray) -> dict[int, np.ndarray]:
    """``{k: (J_k,) int array n_kj over S_k}``, counting the rows ``keep``."""
    return {k: np.array([int(np.sum((data.source == k) & (data.target == j) & keep))
                         for j in js], dtype=np.int64) for k, js in support.items()}


def check_source(k: Any, support: Mapping[int, Any]) -> int:
    """``k`` as an int, checked to be a source atom of ``support``."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise ParameterError(f"source atom must be an integer, got {k!r}")
    if int(k) not in support:
        raise ParameterError(f"unknown source atom {k!r}; the model knows {sorted(support)}")
    return int(k)
