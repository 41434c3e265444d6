"""Crosswalks of a lanelet2 map, their compass arms and their signal association.

In order of preference (``LaneletConfig.crosswalk_source="auto"`` takes the first that gives
any; see :func:`_map_crosswalks`):

* ``lanelets``: lanelets with ``subtype=crosswalk``, polygon = left bound + reversed right
  bound, id ``lanelet_<id>``;
* ``zebras``: pairs of ``zebra`` line strings (the SinD Chongqing map draws each crosswalk
  as its two borders): nearly parallel (< ``zebra_max_angle_deg`` = 15 deg),
  ``zebra_min_gap``-``zebra_max_gap`` (1-12 m) apart, overlapping along their direction by
  at least ``zebra_min_overlap`` (1 m); polygon = the two chords clipped to their common
  extent, id ``zebra_<id1>_<id2>`` (ids in increasing order);
* ``stop_lines``: a map without crosswalks (SinD Changchun) gets a band on the intersection
  side of every ``stop_line``: from ``crosswalk_offset`` to ``crosswalk_offset +
  crosswalk_width`` metres beyond the line (defaults 1 and 6 m, chosen to cover the painted
  crosswalks of the Changchun aerial picture and the crossing tracks), spanning the road
  between the nearest curbs on either side; id ``stop_<id>``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import shapely

from ...exceptions import ParameterError
from ..map import Crosswalk, SceneMap
from ._geometry import _angle_deg, _unit
from .config import LaneletConfig

__all__ = ["with_association", "crosswalk_arm_labels"]

_STOP_LINE_REACH = 60.0   # curbs are looked for this far (m) along a stop line on both sides


def _chord(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last point ``(2,)`` of a polyline ``(n, 2)``."""
    return pts[0], pts[-1]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# ---------------------------------------------------------------------------- zebras
def _zebra_candidates(zebras: Mapping[str, np.ndarray], ids: Sequence[str],
                      config: LaneletConfig) -> list[tuple[float, str, str, float, float]]:
    """Zebra pairs that may border one crosswalk, nearest first:
    ``[(distance, id_i, id_j, lo, hi)]`` with ``[lo, hi]`` their common extent along ``i``."""
    cands = []
    for i in range(len(ids)):
        a0, a1 = _chord(zebras[ids[i]])
        da = a1 - a0
        if np.linalg.norm(da) < 1e-6:
            continue
        ua = _unit(da)
        na = np.array([-ua[1], ua[0]])
        for j in range(i + 1, len(ids)):
            b0, b1 = _chord(zebras[ids[j]])
            db = b1 - b0
            if np.linalg.norm(db) < 1e-6:
                continue
            ang = _angle_deg(da, db)
            if min(ang, 180.0 - ang) > config.zebra_max_angle_deg:
                continue
            dist = abs((0.5 * (b0 + b1) - a0) @ na)
            if not config.zebra_min_gap <= dist <= config.zebra_max_gap:
                continue
            sa = sorted([0.0, float(da @ ua)])
            sb = sorted([float((b0 - a0) @ ua), float((b1 - a0) @ ua)])
            lo, hi = max(sa[0], sb[0]), min(sa[1], sb[1])
            if hi - lo < config.zebra_min_overlap:
                continue
            cands.append((dist, ids[i], ids[j], lo, hi))
    cands.sort()
    return cands


def _zebra_crosswalks(zebras: Mapping[str, np.ndarray],
                      config: LaneletConfig) -> tuple[list[Crosswalk], list[str]]:
    """Crosswalks from pairs of zebra lines (nearest pairs first, each line used once), and
    the ids of the lines left without a partner."""
    ids = sorted(zebras, key=lambda k: (len(k), k))
    used: set[str] = set()
    out = []
    for _dist, i, j, lo, hi in _zebra_candidates(zebras, ids, config):
        if i in used or j in used:
            continue
        used.update((i, j))
        a0, a1 = _chord(zebras[i])
        b0, b1 = _chord(zebras[j])
        ua = _unit(a1 - a0)

        def at(p0, p1, s, ua=ua, a0=a0):
            # the point of chord p0-p1 whose coordinate along ua (from a0) is s
            t = (s - (p0 - a0) @ ua) / ((p1 - p0) @ ua)
            return p0 + t * (p1 - p0)

        poly = np.array([at(a0, a1, lo), at(a0, a1, hi), at(b0, b1, hi), at(b0, b1, lo)])
        pair = sorted((i, j), key=lambda k: (float(k) if _is_number(k) else math.inf, k))
        out.append(Crosswalk(f"zebra_{pair[0]}_{pair[1]}", poly))
    unpaired = [k for k in ids if k not in used]
    return sorted(out, key=lambda c: c.id), unpaired


# ---------------------------------------------------------------------------- stop lines
def _stop_line_crosswalks(stop_lines: Mapping[str, np.ndarray], curb_lines: Sequence[np.ndarray],
                          centre: np.ndarray, offset: float, width: float,
                          warnings: list[str]) -> list[Crosswalk]:
    """A band ``[offset, offset + width]`` metres beyond each stop line (towards ``centre``),
    between the nearest curbs on either side. Appends to ``warnings``."""
    curbs = shapely.MultiLineString([shapely.LineString(c) for c in curb_lines])
    out = []
    for sid, pts in sorted(stop_lines.items()):
        p0, p1 = _chord(pts)
        if np.linalg.norm(p1 - p0) < 1e-6:
            continue
        d = _unit(p1 - p0)
        mid = 0.5 * (p0 + p1)
        n = np.array([-d[1], d[0]])
        if n @ (centre - mid) < 0:
            n = -n
        quad = []
        for o in (offset, offset + width):
            ends = _curb_span(curbs, mid + o * n, d)
            if ends is None:
                quad = None
                break
            quad.append(ends)
        if quad is None:
            warnings.append(f"stop line {sid}: no curb on both sides of the band beyond it; "
                            "no crosswalk derived")
            continue
        (a0, a1), (b0, b1) = quad
        out.append(Crosswalk(f"stop_{sid}", np.array([a0, a1, b1, b0])))
    return out


def _curb_span(curbs: shapely.MultiLineString, base: np.ndarray,
               d: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The nearest curb crossings ``(2,)`` on either side of ``base`` along ``+-d``, or
    ``None`` when one side has none."""
    reach = _STOP_LINE_REACH * d
    hits = curbs.intersection(shapely.LineString([base - reach, base + reach]))
    pts_hit = np.array([g.coords[0] for g in getattr(hits, "geoms", [hits])
                        if not g.is_empty and g.geom_type == "Point"]).reshape(-1, 2)
    s = (pts_hit - base) @ d if len(pts_hit) else np.array([])
    neg, pos = s[s < 0], s[s > 0]
    if neg.size == 0 or pos.size == 0:
        return None
    return base + neg.max() * d, base + pos.min() * d


# ---------------------------------------------------------------------------- selection
def _map_crosswalks(config: LaneletConfig, crosswalk_polygons: Mapping[str, np.ndarray],
                    zebras: Mapping[str, np.ndarray], stop_lines: Mapping[str, np.ndarray],
                    curb_lines: Sequence[np.ndarray], centre: np.ndarray,
                    warnings: list[str]) -> tuple[list[Crosswalk], str | None]:
    """The crosswalks of the first source (in preference order) that gives any, and the name
    of that source (``None`` when none does). Appends to ``warnings``."""
    crosswalks: list[Crosswalk] = []
    source = None
    unpaired: list[str] = []
    for src in ("lanelets", "zebras", "stop_lines"):
        if config.crosswalk_source not in ("auto", src):
            continue
        if src == "lanelets":
            cws = [Crosswalk(f"lanelet_{k}", v) for k, v in sorted(crosswalk_polygons.items())]
        elif src == "zebras":
            cws, unpaired = _zebra_crosswalks(zebras, config)
        else:
            cws = _stop_line_crosswalks(stop_lines, curb_lines, centre,
                                        float(config.crosswalk_offset),
                                        float(config.crosswalk_width), warnings)
        if cws:
            crosswalks, source = cws, src
            break
    if unpaired and source == "zebras":
        warnings.append(f"zebra lines {unpaired} have no partner; not used")
    if not crosswalks:
        warnings.append("no crosswalks found (no crosswalk lanelets, zebra pairs or stop lines)")
    return crosswalks, source


# ---------------------------------------------------------------------------- arms, signals
def _arm_label(vec: np.ndarray) -> str:
    """Compass arm ``E/N/W/S`` of the direction ``vec : (2,)``."""
    a = math.degrees(math.atan2(vec[1], vec[0])) % 360.0
    return ("E", "N", "W", "S")[int(((a + 45.0) % 360.0) // 90.0)]


def with_association(scene_map: SceneMap, association: Mapping[str, str | None]) -> SceneMap:
    """A copy of ``scene_map`` whose crosswalks take their signal ids from ``association``.

    Crosswalks missing from ``association`` keep no signal (``None``).

    Raises
    ------
    ParameterError
        When ``association`` is not a mapping (a ``TypeError``) or names crosswalks the map
        lacks (a ``ValueError``).
    """
    if not isinstance(association, Mapping):
        raise ParameterError(
            f"association must be a mapping crosswalk id -> signal id, got {type(association).__name__}")
    unknown = sorted(set(map(str, association)) - set(scene_map.crosswalks))
    if unknown:
        raise ParameterError(
            f"association names crosswalk(s) {unknown} that map {scene_map.scene_id!r} lacks "
            f"(known: {sorted(scene_map.crosswalks)})"
        )
    assoc = {str(k): (None if v is None else str(v)) for k, v in association.items()}
    crosswalks = [Crosswalk(cw.id, cw.polygon, assoc.get(cw.id)) for cw in scene_map.crosswalks.values()]
    return SceneMap(curbs=list(scene_map.curbs.values()), corners=scene_map.corner_list(),
                    crosswalks=crosswalks, roi=scene_map.roi, orientation=scene_map.orientation,
                    scene_id=scene_map.scene_id)


def crosswalk_arm_labels(scene_map: SceneMap) -> dict[str, str]:
    """Compass arm (``N``/``E``/``S``/``W``, map frame, ``+y`` = N) of each crosswalk: the
    direction from the intersection centre (mean corner point) to the crosswalk's centroid."""
    if scene_map.corners:
        centre = np.mean([c.point for c in scene_map.corner_list()], axis=0)
    elif scene_map.crosswalks:
        centre = np.mean([cw.polygon.mean(0) for cw in scene_map.crosswalks.values()], axis=0)
    else:
        return {}
    return {cw.id: _arm_label(np.asarray(cw.shape.centroid.coords[0]) - centre)
            for cw in scene_map.crosswalks.values()}
