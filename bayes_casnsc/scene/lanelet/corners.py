"""Corners from curb chains: the corner point, its frame, its curbs and its compass id.

4. A chain whose two straight lines (fitted by principal axis to its straight end parts, see
   :mod:`.curbs`) meet at 45-135 degrees (``LaneletConfig.min_corner_angle_deg``) is a
   corner: the corner point is the intersection of the two lines (for the SinD maps, with
   corner radii of 5-10 m, it lies on the roadway, as in the paper's Fig. 3). The chain
   becomes three curbs ``<corner>_l``, ``<corner>_arc`` and ``<corner>_r`` (the straight
   parts run away from the corner), so that :meth:`SceneMap.curb_direction_from` gives
   ``e_l`` / ``e_r`` along the straight parts, also when the map is read back from JSON.
   ``l`` and ``r`` are ordered so that ``cross(e_l, e_r) > 0``. The block (sidewalk) must lie
   in the quadrant spanned by the two directions, i.e. the intersection centre (mean of the
   corner points) outside it; corners whose block would wrap around the bend are skipped (not
   supported), and a chain gives at most one corner (only its two end parts are examined:
   enough for the four-way SinD maps, where every block has one corner).
5. Corner ids are compass labels of the corner point around the intersection centre in the
   map frame (``+y`` = "N"): ``NE``, ``NW``, ``SW``, ``SE`` (``C0, C1, ...`` counter-clockwise
   when two corners fall in one quadrant). Curbs not in a corner keep ``curbstone_<osm id>``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.ops import substring

from ..map import Curb, SceneMap
from ._geometry import _cross, _fit_line, _intersect_lines
from .config import LaneletConfig
from .curbs import _chains, _doubles_back, _resample, _straight_end

_MIN_CHAIN_LENGTH = 4.0   # shorter chains give no corner (m)
_MIN_STRAIGHT = 2.0       # each straight end part of a corner chain is at least this long (m)


@dataclass(frozen=True)
class _ChainCorner:
    """The corner of one curb chain (all points ``(n, 2)``, vectors ``(2,)``)."""

    point: np.ndarray
    e_a: np.ndarray
    e_b: np.ndarray
    piece_a: np.ndarray   # straight part at the chain start, running away from the corner
    arc: np.ndarray
    piece_b: np.ndarray   # straight part at the chain end, running away from the corner
    chain: np.ndarray


@dataclass(frozen=True)
class _CornerSpec:
    """A corner with its id and frame ``(e_l, e_r)`` (as :class:`SceneMap` derives it)."""

    id: str
    cc: _ChainCorner
    e_l: np.ndarray
    e_r: np.ndarray
    a_is_l: bool          # whether the chain's start part is curb l


def _chain_corner(pts: np.ndarray, config: LaneletConfig) -> _ChainCorner | None:
    """The corner of the curb chain ``pts : (n, 2)``, or ``None`` when it has none."""
    line = shapely.LineString(pts)
    if line.length < _MIN_CHAIN_LENGTH:
        return None
    tol, win, ref = config.straight_tol_deg, config.heading_window, config.reference_length
    s, rp = _resample(line, config.resample_step)
    s_a = _straight_end(s, rp, tol, win, ref)
    s_b = line.length - _straight_end(s, rp[::-1].copy(), tol, win, ref)
    if s_b - s_a < 0.0 or s_a < _MIN_STRAIGHT or line.length - s_b < _MIN_STRAIGHT:
        return None
    # the last metre of a straight part may already curve a little: it goes to the bend
    s_a = max(s_a - win, 0.5 * s_a)
    s_b = min(s_b + win, s_b + 0.5 * (line.length - s_b))
    ca, ua = _fit_line(rp[s <= s_a + 1e-9])
    cb, ub = _fit_line(rp[s >= s_b - 1e-9])
    # directions away from the corner: towards the chain ends
    if ua @ (rp[0] - rp[s <= s_a + 1e-9][-1]) < 0:
        ua = -ua
    if ub @ (rp[-1] - rp[s >= s_b - 1e-9][0]) < 0:
        ub = -ub
    if abs(_cross(ua, ub)) < math.sin(math.radians(config.min_corner_angle_deg)):
        return None
    p = _intersect_lines(ca, ua, cb, ub)
    if line.distance(shapely.Point(p)) > config.max_bend:
        return None
    piece_a = np.asarray(substring(line, s_a, 0.0).coords)
    piece_b = np.asarray(substring(line, s_b, line.length).coords)
    arc = np.asarray(substring(line, s_a, s_b).coords) if s_b - s_a > 1e-6 else None
    if arc is None or len(arc) < 2:
        arc = np.array([piece_a[0], piece_b[0]])
    return _ChainCorner(p, ua, ub, piece_a, arc, piece_b, pts)


def _compass_ids(points: Sequence[np.ndarray], centre: np.ndarray) -> list[str]:
    """Compass ids of corner points ``(2,)`` around ``centre`` (see the module docstring)."""
    ang = [math.atan2(p[1] - centre[1], p[0] - centre[0]) for p in points]
    names = []
    for a in ang:
        q = int((a % (2 * math.pi)) // (math.pi / 2))
        names.append(("NE", "NW", "SW", "SE")[q])
    if len(set(names)) == len(names):
        return names
    order = np.argsort(np.mod(ang, 2 * math.pi))
    out = [""] * len(points)
    for k, i in enumerate(order):
        out[i] = f"C{k}"
    return out


def _find_corners(curbstones: Mapping[str, np.ndarray], config: LaneletConfig,
                  warnings: list[str]) -> tuple[list[tuple[list[str], _ChainCorner]], np.ndarray,
                                                list[str]]:
    """Corners of the curb chains: ``(kept [(curb ids, corner)], centre (2,), excluded ids)``.

    ``centre`` is the mean corner point (the mean curb point without corners); ``excluded``
    the curbstones that double back. Appends to ``warnings``.
    """
    excluded = sorted(k for k, v in curbstones.items()
                      if _doubles_back(v, config.doubles_back_deg))
    if excluded:
        warnings.append(f"curbstones {excluded} double back on themselves; kept as curbs but "
                        "not used to find corners")
    chainable = {k: v for k, v in curbstones.items() if k not in excluded}
    found = []
    for ids, pts, closed in _chains(chainable, config.join_tol):
        if closed:
            continue
        cc = _chain_corner(pts, config)
        if cc is not None:
            found.append((ids, cc))
    centre = (np.mean([cc.point for _, cc in found], axis=0) if found
              else np.concatenate(list(curbstones.values())).mean(axis=0))
    kept = []
    for ids, cc in found:
        # the block lies in the quadrant of (e_a, e_b): the centre must lie outside it
        d = centre - cc.point
        inside = _cross(cc.e_a, d) * _cross(cc.e_a, cc.e_b) > 0 and \
            _cross(d, cc.e_b) * _cross(cc.e_a, cc.e_b) > 0
        if inside and len(found) > 1:
            warnings.append(f"curbs {ids}: the intersection centre lies inside the corner's "
                            "quadrant (a block wrapping around the bend); corner skipped")
            continue
        kept.append((ids, cc))
    if kept:
        centre = np.mean([cc.point for _, cc in kept], axis=0)
    return kept, centre, excluded


def _corner_curbs(kept: list[tuple[list[str], _ChainCorner]], centre: np.ndarray,
                  curbstones: Mapping[str, np.ndarray]
                  ) -> tuple[list[Curb], list[_CornerSpec], dict[str, list[str]]]:
    """The map's curbs (three per corner, then the other curbstones), the corners' specs and
    ``corner id -> curbstone ids of its chain``."""
    curbs: list[Curb] = []
    named = []
    corner_curbs: dict[str, list[str]] = {}
    chained_ids: set[str] = set()
    for cid, (ids, cc) in zip(_compass_ids([cc.point for _, cc in kept], centre), kept):
        chained_ids.update(ids)
        a_is_l = _cross(cc.e_a, cc.e_b) > 0
        piece_l, piece_r = (cc.piece_a, cc.piece_b) if a_is_l else (cc.piece_b, cc.piece_a)
        arc = cc.arc if a_is_l else cc.arc[::-1]
        curbs += [Curb(f"{cid}_l", piece_l), Curb(f"{cid}_arc", arc), Curb(f"{cid}_r", piece_r)]
        named.append((cid, cc, a_is_l))
        corner_curbs[cid] = list(ids)
    for k in sorted(curbstones):
        if k not in chained_ids:
            curbs.append(Curb(f"curbstone_{k}", curbstones[k]))
    # e_l / e_r exactly as SceneMap derives them from the curbs (so a JSON round trip, which
    # stores no directions, gives the same frames): the 8 m chord along each straight part
    probe = SceneMap(curbs=curbs, roi=(0.0, 0.0, 1.0, 1.0), orientation=0.0)
    specs = [_CornerSpec(cid, cc, probe.curb_direction_from(f"{cid}_l", cc.point),
                         probe.curb_direction_from(f"{cid}_r", cc.point), a_is_l)
             for cid, cc, a_is_l in named]
    return curbs, specs, corner_curbs
