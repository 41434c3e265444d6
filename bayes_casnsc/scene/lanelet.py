"""Scene maps from lanelet2 OSM files (the SinD maps and similar HD maps).

:func:`load_lanelet_map` reads an OSM file with the ``lanelet2`` package (the optional
``maps`` extra) and turns its line strings into a :class:`~bayes_casnsc.scene.map.SceneMap`
that follows the conventions of :mod:`bayes_casnsc.scene.map` (and of the synthetic
intersection in :mod:`bayes_casnsc.data.synthetic`). The geometric part is plain
numpy/shapely and is exposed as :func:`scene_map_from_lines`, so it can be used (and tested)
without lanelet2.

Projection
----------
``lanelet2.io.load(path, LocalCartesianProjector(Origin(0, 0)))``: for the SinD maps the
projected metres coincide with the tracks' ground frame. Other maps may need another origin
(``origin=(lat, lon)``).

Curbs and corners
-----------------
1. Curbs are the ``curbstone`` line strings. A curbstone that doubles back on itself (a vertex
   turning by more than 150 degrees, as two spurs at the ends of the Changchun map do) is kept
   as a curb but takes no part in corner finding.
2. Curbstones that meet end to end (end points within ``join_tol``, exactly two ends at the
   node) are chained into one polyline per block; a closed chain (a traffic island) gives no
   corner.
3. Each chain is cut into a straight part at each end and the bend between them: starting at
   an end, the straight part grows inwards while the heading of the chain (resampled every
   0.5 m, headings over 1 m) stays within ``straight_tol_deg`` (5 deg) of the heading of its
   last 5 m; its last metre (which may already curve) is given to the bend. A line is fitted
   (principal axis) to each straight part.
4. A chain whose two straight lines meet at 45-135 degrees is a corner: the corner point is
   the intersection of the two lines (for the SinD maps, with corner radii of 5-10 m, it lies
   on the roadway, as in the paper's Fig. 3). The chain becomes three curbs ``<corner>_l``,
   ``<corner>_arc`` and ``<corner>_r`` (the straight parts run away from the corner), so
   that :meth:`SceneMap.curb_direction_from` gives ``e_l`` / ``e_r`` along the straight
   parts, also when the map is read back from JSON. ``l`` and ``r`` are ordered so that
   ``cross(e_l, e_r) > 0``. The block (sidewalk) must lie in the quadrant spanned by the two
   directions, i.e. the intersection centre (mean of the corner points) outside it; corners
   whose block would wrap around the bend are skipped (not supported), and a chain gives at
   most one corner (only its two end parts are examined: enough for the four-way SinD maps,
   where every block has one corner).
5. Corner ids are compass labels of the corner point around the intersection centre in the
   map frame (``+y`` = "N"): ``NE``, ``NW``, ``SW``, ``SE`` (``C0, C1, ...`` counter-clockwise
   when two corners fall in one quadrant). Curbs not in a corner keep ``curbstone_<osm id>``.

Crosswalks
----------
In order of preference (``crosswalk_source="auto"`` takes the first that gives any):

* ``lanelets``: lanelets with ``subtype=crosswalk``, polygon = left bound + reversed right
  bound, id ``lanelet_<id>``;
* ``zebras``: pairs of ``zebra`` line strings (the SinD Chongqing map draws each crosswalk
  as its two borders): nearly parallel (< 15 deg), 1-12 m apart, overlapping along their
  direction; polygon = the two chords clipped to their common extent, id
  ``zebra_<id1>_<id2>`` (ids in increasing order);
* ``stop_lines``: a map without crosswalks (SinD Changchun) gets a band on the intersection
  side of every ``stop_line``: from ``crosswalk_offset`` to ``crosswalk_offset +
  crosswalk_width`` metres beyond the line (defaults 1 and 6 m, chosen to cover the painted
  crosswalks of the Changchun aerial picture and the crossing tracks), spanning the road
  between the nearest curbs on either side; id ``stop_<id>``.

Each corner gets the nearest crosswalk (polygon distance to the corner point, at most
``max_crosswalk_distance``) that crosses the road beside curb ``l`` (its centroid has
``c_l < 0 < c_r``) and the nearest beside curb ``r`` (``c_r < 0 < c_l``), in that order.

Corner zones
------------
As in the synthetic scene, the zone is the square ``[0, z] x [0, z]`` of curb distances
``(c_l, c_r)``, with ``z = max(sidewalk_width + 0.5, far_l + zone_margin, far_r +
zone_margin)`` (``far_l``: largest ``c_r`` of the crosswalk beside curb ``l``, i.e. the far
edge of that crosswalk measured along curb ``l``; ``far_r`` likewise; at most ``max_zone``),
so the zone reaches past both crosswalks' far edges. Because the real corners are rounded
with radii of several metres, the square is clipped to the sidewalk side of the curb chain:
the zone lies on the sidewalk only (``c_l, c_r > 0`` inside), and a pedestrian arriving over
a crosswalk enters it on stepping onto the curb. With the defaults ``z`` is 8-10 m on the
SinD maps (crosswalks 5-6 m wide).

Region of interest
------------------
Unless ``roi`` is given: the bounding box of the crosswalks and corner zones grown by
``roi_margin`` (20 m), clipped to the curbs' bounding box: the area where the tracks of a
recording are. The SinD loader widens it to cover all its tracks.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.ops import substring

from .map import Corner, Crosswalk, Curb, SceneMap

__all__ = [
    "LaneletImport", "load_lanelet_map", "import_lanelet_map", "read_lanelet_lines",
    "scene_map_from_lines", "with_association", "crosswalk_arm_labels",
]

_INSTALL_HINT = "pip install 'bayes_casnsc[maps]'"
_CROSSWALK_SOURCES = ("auto", "lanelets", "zebras", "stop_lines")
_STEP = 0.5          # resampling step of curb chains (m)
_HEADING_WIN = 1.0   # headings are measured over this length (m)
_REF_LEN = 5.0       # the reference heading of a straight part is taken over its last 5 m
_BIG = 1000.0        # extent of the half-planes used to clip zones (m)


@dataclass(frozen=True)
class LaneletImport:
    """A map read from lanelet2 plus where each part came from.

    Attributes
    ----------
    map : SceneMap
    info : dict
        Provenance: ``source`` (the OSM path), ``crosswalk_source``, ``corner_curbs``
        (corner id -> the OSM curbstone ids of its chain), ``crosswalk_arms`` (crosswalk
        id -> compass arm ``N/E/S/W``), ``zone_size`` (corner id -> ``z``), ``excluded_curbs``
        (curbstones left out of corner finding), ``warnings`` (list of str).
    """

    map: SceneMap
    info: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------- reading
def read_lanelet_lines(osm_path: str | os.PathLike,
                       origin: tuple[float, float] = (0.0, 0.0)) -> dict[str, dict[str, np.ndarray]]:
    """The line strings and crosswalk lanelets of a lanelet2 OSM file, projected to metres.

    Parameters
    ----------
    osm_path : path of the ``.osm`` file
    origin : (lat, lon) of the ``LocalCartesianProjector`` (``(0, 0)`` for SinD)

    Returns
    -------
    dict with keys ``curbstone``, ``zebra``, ``stop_line`` (osm id -> ``(n, 2)`` points) and
    ``crosswalk`` (lanelet id -> ``(m, 2)`` polygon).

    Raises
    ------
    ImportError
        When lanelet2 is not installed (``pip install 'bayes_casnsc[maps]'``).
    FileNotFoundError, ValueError
        When the file is missing or not a lanelet2 OSM map.
    """
    try:
        import lanelet2
        from lanelet2.projection import LocalCartesianProjector
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            f"reading lanelet2 maps needs the lanelet2 package: {_INSTALL_HINT}"
        ) from exc
    path = Path(osm_path)
    if not path.is_file():
        raise FileNotFoundError(f"lanelet2 map not found: {path}")
    projector = LocalCartesianProjector(lanelet2.io.Origin(float(origin[0]), float(origin[1])))
    try:
        lmap = lanelet2.io.load(str(path), projector)
    except RuntimeError as exc:
        raise ValueError(f"{path}: not a readable lanelet2 OSM map ({exc})") from None
    out: dict[str, dict[str, np.ndarray]] = {"curbstone": {}, "zebra": {}, "stop_line": {},
                                             "crosswalk": {}}
    for ls in lmap.lineStringLayer:
        kind = ls.attributes["type"] if "type" in ls.attributes else None
        if kind in ("curbstone", "zebra", "stop_line"):
            pts = np.array([[p.x, p.y] for p in ls], dtype=np.float64)
            if len(pts) >= 2:
                out[kind][str(ls.id)] = pts
    for ll in lmap.laneletLayer:
        sub = ll.attributes["subtype"] if "subtype" in ll.attributes else None
        if sub == "crosswalk":
            left = np.array([[p.x, p.y] for p in ll.leftBound])
            right = np.array([[p.x, p.y] for p in ll.rightBound])
            out["crosswalk"][str(ll.id)] = np.vstack([left, right[::-1]])
    return out


def import_lanelet_map(osm_path: str | os.PathLike, scene_id: str | None = None,
                       association: Mapping[str, str] | None = None, *,
                       origin: tuple[float, float] = (0.0, 0.0), **options: Any) -> LaneletImport:
    """Read a lanelet2 OSM map into a :class:`SceneMap`, with provenance.

    Parameters
    ----------
    osm_path : path of the ``.osm`` file
    scene_id : str, optional (default: the file's stem)
    association : mapping crosswalk id -> signal id, optional
        Sets each crosswalk's ``signal_id`` (unknown crosswalk ids are an error).
    origin : (lat, lon) of the projection origin
    **options
        Passed to :func:`scene_map_from_lines` (``sidewalk_width``, ``zone_margin``,
        ``straight_tol_deg``, ``crosswalk_source``, ``crosswalk_offset``, ``crosswalk_width``,
        ``roi``, ``roi_margin``, ...).

    Returns
    -------
    LaneletImport
    """
    lines = read_lanelet_lines(osm_path, origin)
    if not lines["curbstone"]:
        raise ValueError(
            f"{osm_path}: the map has no 'curbstone' line strings; corners and curb "
            "distances need curbs"
        )
    sid = Path(osm_path).stem if scene_id is None else str(scene_id)
    imp = scene_map_from_lines(
        lines["curbstone"], zebras=lines["zebra"], stop_lines=lines["stop_line"],
        crosswalk_polygons=lines["crosswalk"], scene_id=sid, association=association, **options,
    )
    imp.info["source"] = str(osm_path)
    return imp


def load_lanelet_map(osm_path: str | os.PathLike, scene_id: str | None = None,
                     association: Mapping[str, str] | None = None, **options: Any) -> SceneMap:
    """Read a lanelet2 OSM map into a :class:`SceneMap` (see the module docstring).

    Parameters
    ----------
    osm_path : path of the ``.osm`` file
    scene_id : str, optional (default: the file's stem)
    association : mapping crosswalk id -> signal id, optional
    **options : see :func:`import_lanelet_map` and :func:`scene_map_from_lines`

    Raises
    ------
    ImportError
        When lanelet2 is missing: ``pip install 'bayes_casnsc[maps]'``.
    FileNotFoundError
        When the file does not exist.
    ValueError
        When the file is not a lanelet2 map or has no curbstones.
    """
    return import_lanelet_map(osm_path, scene_id, association, **options).map


# ---------------------------------------------------------------------------- geometry helpers
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.clip(_unit(a) @ _unit(b), -1.0, 1.0))
    return math.degrees(math.acos(c))


def _doubles_back(pts: np.ndarray, max_turn_deg: float = 150.0) -> bool:
    d = np.diff(pts, axis=0)
    d = d[np.linalg.norm(d, axis=1) > 1e-9]
    for a, b in zip(d[:-1], d[1:]):
        if _angle_deg(a, b) > max_turn_deg:
            return True
    return False


def _chains(curbs: Mapping[str, np.ndarray], join_tol: float) -> list[tuple[list[str], np.ndarray, bool]]:
    """Chain curbs that meet end to end: ``[(ids, points (n, 2), closed)]``."""
    ids = list(curbs)
    ends = {(i, e): curbs[i][0 if e == 0 else -1] for i in ids for e in (0, 1)}
    partner: dict[tuple[str, int], tuple[str, int]] = {}
    keys = list(ends)
    for a in range(len(keys)):
        near = [b for b in range(len(keys)) if b != a and keys[b][0] != keys[a][0]
                and np.linalg.norm(ends[keys[a]] - ends[keys[b]]) <= join_tol]
        if len(near) == 1:
            partner[keys[a]] = keys[near[0]]
    # keep only mutual partnerships
    partner = {k: v for k, v in partner.items() if partner.get(v) == k}
    used: set[str] = set()
    out = []
    for start in ids:
        if start in used:
            continue
        # walk back to the chain's first curb
        cur, e_in = start, 0
        seen = {start}
        closed = False
        while (cur, e_in) in partner:
            prev, pe = partner[(cur, e_in)]
            if prev in seen:
                closed = True
                break
            seen.add(prev)
            cur, e_in = prev, 1 - pe
        # now walk forward from (cur, entering end e_in)
        chain_ids, pts = [], []
        c, e = cur, e_in
        while True:
            p = curbs[c] if e == 0 else curbs[c][::-1]
            chain_ids.append(c)
            used.add(c)
            pts.append(p if not pts else p[1:])
            nxt = partner.get((c, 1 - e))
            if nxt is None or nxt[0] in used:
                closed = closed or (nxt is not None and nxt[0] == cur)
                break
            c, e = nxt
        out.append((chain_ids, np.vstack(pts), closed))
    return out


def _resample(line: shapely.LineString, step: float) -> tuple[np.ndarray, np.ndarray]:
    n = max(2, int(math.ceil(line.length / step)) + 1)
    s = np.linspace(0.0, line.length, n)
    pts = np.array([line.interpolate(v).coords[0] for v in s])
    return s, pts


def _straight_end(s: np.ndarray, pts: np.ndarray, tol_deg: float) -> float:
    """Arc length at which the straight part starting at ``s = 0`` ends."""
    total = s[-1]
    k_ref = int(np.searchsorted(s, min(_REF_LEN, 0.3 * total)))
    k_ref = max(k_ref, 1)
    ref = pts[k_ref] - pts[0]
    w = max(1, int(round(_HEADING_WIN / max(s[1] - s[0], 1e-9))))
    k = 0
    while k + w < len(pts):
        if _angle_deg(pts[k + w] - pts[k], ref) > tol_deg:
            break
        k += 1
    return float(s[min(k + w - 1, len(s) - 1)] if k > 0 else s[min(w, len(s) - 1)])


def _fit_line(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    return c, vt[0]


def _intersect_lines(p: np.ndarray, u: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    A = np.array([[u[0], -v[0]], [u[1], -v[1]]])
    a, _ = np.linalg.solve(A, q - p)
    return p + a * u


@dataclass(frozen=True)
class _ChainCorner:
    point: np.ndarray
    e_a: np.ndarray
    e_b: np.ndarray
    piece_a: np.ndarray   # straight part at the chain start, running away from the corner
    arc: np.ndarray
    piece_b: np.ndarray   # straight part at the chain end, running away from the corner
    chain: np.ndarray


def _chain_corner(pts: np.ndarray, tol_deg: float, max_bend: float) -> _ChainCorner | None:
    line = shapely.LineString(pts)
    if line.length < 4.0:
        return None
    s, rp = _resample(line, _STEP)
    s_a = _straight_end(s, rp, tol_deg)
    s_b = line.length - _straight_end(s, rp[::-1].copy(), tol_deg)
    if s_b - s_a < 0.0 or s_a < 2.0 or line.length - s_b < 2.0:
        return None
    # the last metre of a straight part may already curve a little: it goes to the bend
    s_a = max(s_a - _HEADING_WIN, 0.5 * s_a)
    s_b = min(s_b + _HEADING_WIN, s_b + 0.5 * (line.length - s_b))
    ca, ua = _fit_line(rp[s <= s_a + 1e-9])
    cb, ub = _fit_line(rp[s >= s_b - 1e-9])
    # directions away from the corner: towards the chain ends
    if ua @ (rp[0] - rp[s <= s_a + 1e-9][-1]) < 0:
        ua = -ua
    if ub @ (rp[-1] - rp[s >= s_b - 1e-9][0]) < 0:
        ub = -ub
    if abs(_cross(ua, ub)) < math.sin(math.radians(45.0)):
        return None
    p = _intersect_lines(ca, ua, cb, ub)
    if line.distance(shapely.Point(p)) > max_bend:
        return None
    piece_a = np.asarray(substring(line, s_a, 0.0).coords)
    piece_b = np.asarray(substring(line, s_b, line.length).coords)
    arc = np.asarray(substring(line, s_a, s_b).coords) if s_b - s_a > 1e-6 else None
    if arc is None or len(arc) < 2:
        arc = np.array([piece_a[0], piece_b[0]])
    return _ChainCorner(p, ua, ub, piece_a, arc, piece_b, pts)


def _compass_ids(points: Sequence[np.ndarray], centre: np.ndarray) -> list[str]:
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


def _arm_label(vec: np.ndarray) -> str:
    a = math.degrees(math.atan2(vec[1], vec[0])) % 360.0
    return ("E", "N", "W", "S")[int(((a + 45.0) % 360.0) // 90.0)]


# ---------------------------------------------------------------------------- crosswalks
def _chord(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return pts[0], pts[-1]


def _zebra_crosswalks(zebras: Mapping[str, np.ndarray]) -> tuple[list[Crosswalk], list[str]]:
    ids = sorted(zebras, key=lambda k: (len(k), k))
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
            if min(ang, 180.0 - ang) > 15.0:
                continue
            dist = abs((0.5 * (b0 + b1) - a0) @ na)
            if not 1.0 <= dist <= 12.0:
                continue
            sa = sorted([0.0, float(da @ ua)])
            sb = sorted([float((b0 - a0) @ ua), float((b1 - a0) @ ua)])
            lo, hi = max(sa[0], sb[0]), min(sa[1], sb[1])
            if hi - lo < 1.0:
                continue
            cands.append((dist, ids[i], ids[j], lo, hi))
    cands.sort()
    used: set[str] = set()
    out = []
    for _dist, i, j, lo, hi in cands:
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


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _stop_line_crosswalks(stop_lines: Mapping[str, np.ndarray], curb_lines: Sequence[np.ndarray],
                          centre: np.ndarray, offset: float, width: float,
                          warnings: list[str]) -> list[Crosswalk]:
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
            base = mid + o * n
            hits = curbs.intersection(shapely.LineString([base - 60.0 * d, base + 60.0 * d]))
            pts_hit = np.array([g.coords[0] for g in getattr(hits, "geoms", [hits])
                                if not g.is_empty and g.geom_type == "Point"]).reshape(-1, 2)
            s = (pts_hit - base) @ d if len(pts_hit) else np.array([])
            neg, pos = s[s < 0], s[s > 0]
            if neg.size == 0 or pos.size == 0:
                quad = None
                break
            quad.append((base + neg.max() * d, base + pos.min() * d))
        if quad is None:
            warnings.append(f"stop line {sid}: no curb on both sides of the band beyond it; "
                            "no crosswalk derived")
            continue
        (a0, a1), (b0, b1) = quad
        out.append(Crosswalk(f"stop_{sid}", np.array([a0, a1, b1, b0])))
    return out


# ---------------------------------------------------------------------------- the map
def _distance_matrix(el: np.ndarray, er: np.ndarray) -> np.ndarray:
    """``(2, 2)``, rows the unit normals ``(n_l, n_r)`` of a corner frame (as in :class:`Corner`):
    ``N @ (x - point)`` gives ``(c_l, c_r)``."""
    return np.array([[-el[1], el[0]], [er[1], -er[0]]])


def _zone_polygon(point, el, er, z, block: shapely.Polygon) -> np.ndarray | None:
    N = _distance_matrix(el, er)
    Ninv = np.linalg.inv(N)
    sq = np.array([[0.0, 0.0], [z, 0.0], [z, z], [0.0, z]])  # (c_l, c_r) corners
    world = point + sq @ Ninv.T
    zone = shapely.Polygon(world).intersection(block)
    if zone.is_empty:
        return None
    if zone.geom_type != "Polygon":
        polys = [g for g in getattr(zone, "geoms", []) if g.geom_type == "Polygon"]
        if not polys:
            return None
        zone = max(polys, key=lambda g: g.area)
    if zone.area < 1.0:
        return None
    zone = shapely.Polygon(zone.exterior).simplify(1e-6)
    coords = np.asarray(zone.exterior.coords)[:-1]
    return coords if len(coords) >= 3 else None


def _block_polygon(cc: _ChainCorner, el: np.ndarray, er: np.ndarray, a_is_l: bool) -> shapely.Polygon:
    """The sidewalk side of a corner's curb chain (a large polygon)."""
    far_l = cc.piece_a[-1] if a_is_l else cc.piece_b[-1]
    far_r = cc.piece_b[-1] if a_is_l else cc.piece_a[-1]
    chain = cc.chain if a_is_l else cc.chain[::-1]  # from the far l end to the far r end
    ring = np.vstack([chain, far_r + _BIG * er, cc.point + _BIG * (el + er), far_l + _BIG * el])
    poly = shapely.Polygon(ring)
    if not poly.is_valid:
        fixed = shapely.make_valid(poly)
        polys = [g for g in getattr(fixed, "geoms", [fixed]) if g.geom_type == "Polygon"]
        poly = max(polys, key=lambda g: g.area)
    return poly


def scene_map_from_lines(
    curbstones: Mapping[str, np.ndarray],
    zebras: Mapping[str, np.ndarray] | None = None,
    stop_lines: Mapping[str, np.ndarray] | None = None,
    crosswalk_polygons: Mapping[str, np.ndarray] | None = None,
    *,
    scene_id: str = "",
    association: Mapping[str, str] | None = None,
    crosswalk_source: str = "auto",
    join_tol: float = 0.5,
    straight_tol_deg: float = 5.0,
    max_bend: float = 30.0,
    sidewalk_width: float = 4.0,
    zone_margin: float = 0.8,
    max_zone: float = 15.0,
    crosswalk_offset: float = 1.0,
    crosswalk_width: float = 6.0,
    max_crosswalk_distance: float = 20.0,
    roi: Sequence[float] | None = None,
    roi_margin: float = 20.0,
) -> LaneletImport:
    """Build a :class:`SceneMap` from map line strings (the procedure of the module docstring).

    Parameters
    ----------
    curbstones : mapping id -> ``(n, 2)`` curb polylines (metres)
    zebras : mapping id -> ``(n, 2)`` crosswalk border lines, optional
    stop_lines : mapping id -> ``(n, 2)`` stop lines, optional
    crosswalk_polygons : mapping id -> ``(m, 2)`` crosswalk polygons (crosswalk lanelets)
    scene_id : str
    association : mapping crosswalk id -> signal id, optional
    crosswalk_source : ``auto`` | ``lanelets`` | ``zebras`` | ``stop_lines``
    join_tol : end-point distance (m) under which curbstones are chained
    straight_tol_deg : heading tolerance of a curb's straight part (degrees)
    max_bend : the corner point lies at most this far (m) from its curb chain
    sidewalk_width : assumed sidewalk width (m); the zone is at least ``sidewalk_width + 0.5``
    zone_margin : the zone reaches this far (m) past the far edge of each crosswalk
    max_zone : largest zone side (m)
    crosswalk_offset, crosswalk_width : band beyond each stop line (m), for ``stop_lines``
    max_crosswalk_distance : a corner's crosswalks lie at most this far (m) from its point
    roi : (xmin, ymin, xmax, ymax), optional
    roi_margin : growth (m) of the default roi around the crosswalks and zones

    Returns
    -------
    LaneletImport
    """
    if crosswalk_source not in _CROSSWALK_SOURCES:
        raise ValueError(
            f"crosswalk_source must be one of {_CROSSWALK_SOURCES}, got {crosswalk_source!r}")
    for name, v in (("join_tol", join_tol), ("straight_tol_deg", straight_tol_deg),
                    ("max_bend", max_bend), ("sidewalk_width", sidewalk_width),
                    ("max_zone", max_zone), ("crosswalk_width", crosswalk_width),
                    ("max_crosswalk_distance", max_crosswalk_distance)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number, got {v!r}")
    zebras = dict(zebras or {})
    stop_lines = dict(stop_lines or {})
    crosswalk_polygons = dict(crosswalk_polygons or {})
    curbstones = {str(k): np.asarray(v, dtype=np.float64) for k, v in curbstones.items()}
    if not curbstones:
        raise ValueError("a map needs at least one curbstone line string")
    warnings: list[str] = []

    # --- corners from curb chains
    excluded = sorted(k for k, v in curbstones.items() if _doubles_back(v))
    if excluded:
        warnings.append(f"curbstones {excluded} double back on themselves; kept as curbs but "
                        "not used to find corners")
    chainable = {k: v for k, v in curbstones.items() if k not in excluded}
    found = []
    chained_ids: set[str] = set()
    for ids, pts, closed in _chains(chainable, join_tol):
        if closed:
            continue
        cc = _chain_corner(pts, straight_tol_deg, max_bend)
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
    corner_ids = _compass_ids([cc.point for _, cc in kept], centre)

    curbs: list[Curb] = []
    corner_specs = []
    corner_curbs: dict[str, list[str]] = {}
    for cid, (ids, cc) in zip(corner_ids, kept):
        chained_ids.update(ids)
        a_is_l = _cross(cc.e_a, cc.e_b) > 0
        el, er = (cc.e_a, cc.e_b) if a_is_l else (cc.e_b, cc.e_a)
        piece_l, piece_r = (cc.piece_a, cc.piece_b) if a_is_l else (cc.piece_b, cc.piece_a)
        arc = cc.arc if a_is_l else cc.arc[::-1]
        curbs += [Curb(f"{cid}_l", piece_l), Curb(f"{cid}_arc", arc), Curb(f"{cid}_r", piece_r)]
        corner_specs.append((cid, cc, el, er, a_is_l))
        corner_curbs[cid] = list(ids)
    for k in sorted(curbstones):
        if k not in chained_ids:
            curbs.append(Curb(f"curbstone_{k}", curbstones[k]))
    # e_l / e_r exactly as SceneMap derives them from the curbs (so a JSON round trip, which
    # stores no directions, gives the same frames): the 8 m chord along each straight part
    probe = SceneMap(curbs=curbs, roi=(0.0, 0.0, 1.0, 1.0), orientation=0.0)
    corner_specs = [
        (cid, cc, probe.curb_direction_from(f"{cid}_l", cc.point),
         probe.curb_direction_from(f"{cid}_r", cc.point), a_is_l)
        for cid, cc, _, _, a_is_l in corner_specs
    ]

    # --- crosswalks
    crosswalks: list[Crosswalk] = []
    source = None
    unpaired: list[str] = []
    for src in ("lanelets", "zebras", "stop_lines"):
        if crosswalk_source not in ("auto", src):
            continue
        if src == "lanelets":
            cws = [Crosswalk(f"lanelet_{k}", v) for k, v in sorted(crosswalk_polygons.items())]
        elif src == "zebras":
            cws, unpaired = _zebra_crosswalks(zebras)
        else:
            cws = _stop_line_crosswalks(stop_lines, list(curbstones.values()), centre,
                                        float(crosswalk_offset), float(crosswalk_width), warnings)
        if cws:
            crosswalks, source = cws, src
            break
    if unpaired and source == "zebras":
        warnings.append(f"zebra lines {unpaired} have no partner; not used")
    if not crosswalks:
        warnings.append("no crosswalks found (no crosswalk lanelets, zebra pairs or stop lines)")

    # --- attach crosswalks and zones
    corners: list[Corner] = []
    zone_size: dict[str, float] = {}
    for cid, cc, el, er, a_is_l in corner_specs:
        N = _distance_matrix(el, er)
        best: dict[str, tuple[float, Crosswalk]] = {}
        for cw in crosswalks:
            c = N @ (np.asarray(cw.shape.centroid.coords[0]) - cc.point)  # (c_l, c_r)
            side = "l" if c[0] < 0 < c[1] else ("r" if c[1] < 0 < c[0] else None)
            if side is None:
                continue
            dist = cw.shape.distance(shapely.Point(cc.point))
            if dist <= max_crosswalk_distance and (side not in best or dist < best[side][0]):
                best[side] = (dist, cw)
        cw_ids = tuple(best[s][1].id for s in ("l", "r") if s in best)
        if len(cw_ids) < 2:
            warnings.append(f"corner {cid}: found {len(cw_ids)} crosswalk(s) instead of 2")
        z = float(sidewalk_width) + 0.5
        for s, col in (("l", 1), ("r", 0)):
            if s in best:
                far = float(np.max((best[s][1].polygon - cc.point) @ N[col]))
                z = max(z, far + float(zone_margin))
        z = min(z, float(max_zone))
        zone_size[cid] = z
        zone = _zone_polygon(cc.point, el, er, z, _block_polygon(cc, el, er, a_is_l))
        if zone is None:
            warnings.append(f"corner {cid}: the zone square does not reach the sidewalk")
        corners.append(Corner(cid, cc.point, f"{cid}_l", f"{cid}_r", el, er, zone=zone,
                              crosswalks=cw_ids))

    # --- roi
    if roi is None:
        geoms = [cw.polygon for cw in crosswalks] + [c.zone for c in corners if c.zone is not None]
        geoms += [c.point[None] for c in corners]
        allc = np.concatenate([c.points for c in curbs])
        cx0, cy0 = allc.min(axis=0)
        cx1, cy1 = allc.max(axis=0)
        if geoms:
            g = np.concatenate(geoms)
            x0, y0 = g.min(axis=0) - roi_margin
            x1, y1 = g.max(axis=0) + roi_margin
            roi = (max(x0, cx0), max(y0, cy0), min(x1, cx1), min(y1, cy1))
        else:
            roi = (cx0, cy0, cx1, cy1)
    smap = SceneMap(curbs=curbs, corners=corners, crosswalks=crosswalks, roi=roi,
                    scene_id=scene_id)
    if association is not None:
        smap = with_association(smap, association)
    info = {
        "crosswalk_source": source,
        "corner_curbs": corner_curbs,
        "crosswalk_arms": crosswalk_arm_labels(smap),
        "zone_size": zone_size,
        "excluded_curbs": excluded,
        "warnings": warnings,
    }
    return LaneletImport(smap, info)


def with_association(scene_map: SceneMap, association: Mapping[str, str | None]) -> SceneMap:
    """A copy of ``scene_map`` whose crosswalks take their signal ids from ``association``.

    Crosswalks missing from ``association`` keep no signal (``None``).

    Raises
    ------
    TypeError
        When ``association`` is not a mapping.
    ValueError
        When it names crosswalks the map lacks.
    """
    if not isinstance(association, Mapping):
        raise TypeError(
            f"association must be a mapping crosswalk id -> signal id, got {type(association).__name__}")
    unknown = sorted(set(map(str, association)) - set(scene_map.crosswalks))
    if unknown:
        raise ValueError(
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
