"""Which first-decision route a (predicted or true) future path takes, purely geometrically.

:func:`classify_first_route` maps a path into the canonical frame of the track's start corner
and approach arm and decides by where the path first leaves the corner's block, or, when it
stays in the block, by the nearest nominal route centre line (:func:`_route_templates`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely

from ...exceptions import DataError
from ..tracks import Track
from ._checks import _instance, _number
from .behaviour import ROUTES
from .geometry import (
    ARM_NAMES,
    CORNER_IDS,
    DEFAULT_GEOMETRY,
    IntersectionGeometry,
    _corner_frame,
    _rotation,
)
from .paths import _SETBACK, _shift_start

__all__ = ["classify_first_route"]


def _route_templates(d: float, geom: IntersectionGeometry) -> list:
    """Nominal centre lines of the three first routes (canonical frame, lane ``v = d``).

    One shapely geometry per route of :data:`ROUTES`, each starting at the far end of the
    approach arm: ``cross_straight`` is the union of the lane shift onto the crosswalk
    centre line (as the simulator draws it, without fillets) and of keeping the lane (a
    pedestrian's crossing line lies anywhere within the crosswalk), ``cross_turn`` turns at the
    crosswalk centre line ``u = m``, ``walk_on`` at the lane ``u = d``; the crossing routes
    run on across the road and an arm length beyond.
    """
    w, L, m = geom.road_half_width, geom.arm_length, geom.crosswalk_center
    far = -2.0 * w - L
    x1 = _shift_start(d, m, geom)
    straight = shapely.MultiLineString([[(L, d), (x1, d), (_SETBACK, m), (far, m)],
                                        [(L, d), (far, d)]])
    turn = shapely.LineString([(L, d), (m, d), (m, far)])
    walk_on = shapely.LineString([(L, d), (d, d), (d, L)])
    return [straight, turn, walk_on]


def classify_first_route(path: Any, track: Track,
                         geometry: IntersectionGeometry = DEFAULT_GEOMETRY) -> str | list[str]:
    r"""Which first-decision route (:data:`ROUTES`) a future path starting at the decision takes.

    Classifies a (predicted or true) future path of ``track`` that starts at the track's
    first decision instant ``track.info["decision_time"]`` into the route names used in
    ``track.info["choice_probs"]``, purely geometrically. The predicted probability of a
    route is then the sum of the weights of the candidates classified into it, to be
    compared with the simulator's true ``choice_probs``.

    The path is mapped into the canonical frame of the track's start corner and approach arm
    (``info["start_corner"]``, ``info["start_arm"]``): origin at the corner point, ``u``
    along the approach arm (away from the corner; the pedestrian approaches heading ``-u``),
    ``v`` along the corner's other arm. The road ahead is ``u < 0`` (its crosswalk is the
    one ``cross_straight`` takes), the road beside the approach curb is ``v < 0``
    (``cross_turn``) and the other sidewalk arm runs along ``+v`` (``walk_on``). Let
    :math:`q_0` be the track's position at the decision sample (the sample nearest
    ``decision_time``), :math:`d` its ``v`` coordinate (the approach lane) and
    :math:`q_1, \dots, q_H` the path, all in this frame.

    1. *Traversal*: the first point :math:`q_h` (``h >= 0``) that leaves the start corner's
       block decides: ``u < 0`` (onto the road ahead) gives ``cross_straight``, ``v < 0``
       (onto the road beside) gives ``cross_turn``, and ``v > z`` (on the other arm beyond
       the corner zone, ``z = geometry.zone_size``) gives ``walk_on``. A point beyond both
       curb lines goes to the deeper one (``cross_straight`` iff ``u <= v``). This makes
       the class independent of what the path does after it has left the block (the
       second decision of a long horizon).
    2. *Nearest route*, when the path stays in the block (slow walkers, pedestrians waiting
       for green at the curb, paths still in the corner zone): the route :math:`r`
       minimising the directed Hausdorff distance
       :math:`\max_{h = 0..H} \operatorname{dist}(q_h, C_r)` to its nominal centre line
       :math:`C_r` on lane :math:`d`: ``cross_straight`` shifts to the crosswalk centre
       line ``v = m`` (``m = geometry.crosswalk_center``) as the simulator does, or keeps
       the lane, and goes on along ``-u``; ``cross_turn`` turns at ``u = m`` onto ``-v``;
       ``walk_on`` turns at ``u = d`` onto ``+v``. Ties (a path that stands still at the
       decision position) go to the first route in :data:`ROUTES` order.

    Every finite path gets one of the three names. The classification is only as good as
    the path is informative: with the default geometry and behaviour the true 5 s futures
    of simulated tracks get their true route in 99.8 % of the cases (10 000 tracks; the
    errors are slow ``cross_straight`` pedestrians still on the approach lane), but with
    :data:`TRANSFER_GEOMETRY` (narrow sidewalks, wide corner arcs) the crossing line of
    ``cross_straight`` lies up the other arm, so for about 3 s after the decision
    ``cross_straight`` and ``walk_on`` follow the same line, and only about 90 % of the 5 s
    futures (98 % of the 8 s futures) are classified correctly.

    Parameters
    ----------
    path : (H, 2) or (J, H, 2) array-like
        Future positions (world frame, metres) from the step after the decision on, one path
        or ``J`` candidate paths; ``H >= 1``, finite.
    track : Track
        A simulated track (its ``info`` needs ``start_corner``, ``start_arm`` and
        ``decision_time``; the decision instant must lie within the track).
    geometry : IntersectionGeometry, default DEFAULT_GEOMETRY
        The geometry the track was simulated with.

    Returns
    -------
    route : str or list of str
        One of :data:`ROUTES` for a single ``(H, 2)`` path, a list of ``J`` of them for
        ``(J, H, 2)``.

    Raises
    ------
    ParameterError
        On a bad geometry or a ``track`` that is not a :class:`Track`.
    DataError
        On a path of the wrong shape, empty or with NaN/inf, or a track without the
        simulator's ``info`` (both are ``ValueError``).
    """
    _instance("geometry", geometry, IntersectionGeometry)
    corner, arm, t_dec = _decision_of(track)
    paths, single = _as_paths(path)
    # world = (p @ M.T + c) @ R.T + offset with M, R orthogonal, so p = ((world - offset) @ R - c) @ M
    M, c = _corner_frame(corner, arm, geometry)
    rw = _rotation(geometry.rotation_deg)
    offset = np.asarray(geometry.offset)
    q0 = ((track.xy[int(np.argmin(np.abs(track.t - t_dec)))] - offset) @ rw - c) @ M  # (2,)
    q = ((paths - offset) @ rw - c) @ M
    q = np.concatenate([np.broadcast_to(q0, (q.shape[0], 1, 2)), q], axis=1)  # (J, H + 1, 2)
    out = [ROUTES[int(i)] for i in _classify_canonical(q, float(q0[1]), geometry)]
    return out[0] if single else out


def _decision_of(track: Track) -> tuple[int, int, float]:
    """``(start corner index, start arm index, decision time)`` of a simulated track."""
    _instance("track", track, Track)
    info = track.info
    missing = [k for k in ("start_corner", "start_arm", "decision_time") if k not in info]
    if missing:
        raise DataError(
            f"track {track.track_id!r}: info lacks {missing}; expected a track of "
            "simulate_intersection")
    if info["start_corner"] not in CORNER_IDS or info["start_arm"] not in ARM_NAMES:
        raise DataError(
            f"track {track.track_id!r}: bad start corner/arm {info['start_corner']!r}/"
            f"{info['start_arm']!r}; expected one of {CORNER_IDS} / {ARM_NAMES}")
    t_dec = _number("decision_time", info["decision_time"])
    if not (track.t[0] - 1e-6 <= t_dec <= track.t[-1] + 1e-6):
        raise DataError(
            f"track {track.track_id!r}: decision_time {t_dec} lies outside the track "
            f"[{track.t[0]}, {track.t[-1]}] s")
    return CORNER_IDS.index(info["start_corner"]), ARM_NAMES.index(info["start_arm"]), t_dec


def _as_paths(path: Any) -> tuple[np.ndarray, bool]:
    """``(paths (J, H, 2) float64, whether path was a single (H, 2) path)``."""
    if hasattr(path, "detach") and hasattr(path, "cpu"):  # torch.Tensor (no torch import)
        path = path.detach().cpu().double().numpy()
    try:
        arr = np.asarray(path, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(
            f"path must be a numeric (H, 2) or (J, H, 2) array, got {type(path).__name__}"
        ) from None
    if arr.ndim not in (2, 3) or arr.shape[-1] != 2 or 0 in arr.shape:
        raise DataError(
            f"path must have shape (H, 2) or (J, H, 2) with H, J >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise DataError(f"path contains NaN or inf (first at index {bad}, shape {arr.shape})")
    single = arr.ndim == 2
    return (arr[None] if single else arr), single


def _classify_canonical(q: np.ndarray, d: float, geometry: IntersectionGeometry) -> np.ndarray:
    """Route index ``(J,)`` into :data:`ROUTES` of canonical-frame paths ``q : (J, H + 1, 2)``
    whose first point is the decision position, on approach lane ``v = d`` (traversal, else
    nearest route)."""
    u, v = q[..., 0], q[..., 1]
    z = geometry.zone_size
    left = (u < 0.0) | (v < 0.0) | (v > z)  # (J, H + 1)
    first = np.argmax(left, axis=1)
    rows = np.arange(q.shape[0])
    uf, vf = u[rows, first], v[rows, first]
    by_traversal = np.where(
        (uf < 0.0) & ((vf >= 0.0) | (uf <= vf)), 0, np.where(vf < 0.0, 1, 2))
    pts = shapely.points(q.reshape(-1, 2))
    dist = np.stack([shapely.distance(pts, tpl).reshape(q.shape[:2]).max(axis=1)
                     for tpl in _route_templates(d, geometry)], axis=1)  # (J, 3)
    return np.where(left.any(axis=1), by_traversal, np.argmin(dist, axis=1))
