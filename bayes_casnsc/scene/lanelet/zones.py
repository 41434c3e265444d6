"""Each corner's two crosswalks and its zone.

Each corner gets the nearest crosswalk (polygon distance to the corner point, at most
``LaneletConfig.max_crosswalk_distance``) that crosses the road beside curb ``l`` (its
centroid has ``c_l < 0 < c_r``) and the nearest beside curb ``r`` (``c_r < 0 < c_l``), in
that order.

As in the synthetic scene, the zone is the square ``[0, z] x [0, z]`` of curb distances
``(c_l, c_r)``, with ``z = max(sidewalk_width + 0.5, far_l + zone_margin, far_r +
zone_margin)`` (``far_l``: largest ``c_r`` of the crosswalk beside curb ``l``, i.e. the far
edge of that crosswalk measured along curb ``l``; ``far_r`` likewise; at most ``max_zone``),
so the zone reaches past both crosswalks' far edges. Because the real corners are rounded
with radii of several metres, the square is clipped to the sidewalk side of the curb chain:
the zone lies on the sidewalk only (``c_l, c_r > 0`` inside), and a pedestrian arriving over
a crosswalk enters it on stepping onto the curb. With the defaults ``z`` is 8-10 m on the
SinD maps (crosswalks 5-6 m wide).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely

from ..map import Corner, Crosswalk
from .config import LaneletConfig
from .corners import _ChainCorner, _CornerSpec

_BIG = 1000.0        # extent of the half-planes used to clip zones (m)
_MIN_ZONE_AREA = 1.0  # a smaller clipped zone counts as missing (m^2)


def _distance_matrix(el: np.ndarray, er: np.ndarray) -> np.ndarray:
    """``(2, 2)``, rows the unit normals ``(n_l, n_r)`` of a corner frame (as in :class:`Corner`):
    ``N @ (x - point)`` gives ``(c_l, c_r)``."""
    return np.array([[-el[1], el[0]], [er[1], -er[0]]])


def _zone_polygon(point, el, er, z, block: shapely.Polygon) -> np.ndarray | None:
    """The square of side ``z`` in the corner frame clipped to ``block``: ``(m, 2)`` or
    ``None`` when (almost) nothing is left."""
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
    if zone.area < _MIN_ZONE_AREA:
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


def _nearest_crosswalks(spec: _CornerSpec, crosswalks: Sequence[Crosswalk],
                        max_distance: float) -> dict[str, tuple[float, Crosswalk]]:
    """``"l"`` / ``"r"`` -> (distance, crosswalk) of the nearest crosswalk beside each curb."""
    N = _distance_matrix(spec.e_l, spec.e_r)
    point = spec.cc.point
    best: dict[str, tuple[float, Crosswalk]] = {}
    for cw in crosswalks:
        c = N @ (np.asarray(cw.shape.centroid.coords[0]) - point)  # (c_l, c_r)
        side = "l" if c[0] < 0 < c[1] else ("r" if c[1] < 0 < c[0] else None)
        if side is None:
            continue
        dist = cw.shape.distance(shapely.Point(point))
        if dist <= max_distance and (side not in best or dist < best[side][0]):
            best[side] = (dist, cw)
    return best


def _zone_side(spec: _CornerSpec, best: dict[str, tuple[float, Crosswalk]],
               config: LaneletConfig) -> float:
    """Side ``z`` (m) of the corner's zone square (see the module docstring)."""
    N = _distance_matrix(spec.e_l, spec.e_r)
    z = float(config.sidewalk_width) + 0.5
    for s, col in (("l", 1), ("r", 0)):
        if s in best:
            far = float(np.max((best[s][1].polygon - spec.cc.point) @ N[col]))
            z = max(z, far + float(config.zone_margin))
    return min(z, float(config.max_zone))


def _attach_corners(specs: Sequence[_CornerSpec], crosswalks: Sequence[Crosswalk],
                    config: LaneletConfig,
                    warnings: list[str]) -> tuple[list[Corner], dict[str, float]]:
    """The map's corners with their crosswalks and zones, and ``corner id -> z``. Appends to
    ``warnings``."""
    corners: list[Corner] = []
    zone_size: dict[str, float] = {}
    for spec in specs:
        cid, cc, el, er = spec.id, spec.cc, spec.e_l, spec.e_r
        best = _nearest_crosswalks(spec, crosswalks, config.max_crosswalk_distance)
        cw_ids = tuple(best[s][1].id for s in ("l", "r") if s in best)
        if len(cw_ids) < 2:
            warnings.append(f"corner {cid}: found {len(cw_ids)} crosswalk(s) instead of 2")
        z = _zone_side(spec, best, config)
        zone_size[cid] = z
        zone = _zone_polygon(cc.point, el, er, z, _block_polygon(cc, el, er, spec.a_is_l))
        if zone is None:
            warnings.append(f"corner {cid}: the zone square does not reach the sidewalk")
        corners.append(Corner(cid, cc.point, f"{cid}_l", f"{cid}_r", el, er, zone=zone,
                              crosswalks=cw_ids))
    return corners, zone_size
