"""Layout of the synthetic four-way intersection: parameters, curbs, crosswalks, corners, scene.

Local frame (metres)
--------------------
Two roads cross at the origin: the horizontal road ``|y| < W`` and the vertical road
``|x| < W`` (``W = road_half_width``). The four blocks (quadrants) are, counter-clockwise,
``NE (+,+)``, ``NW (-,+)``, ``SW (-,-)`` and ``SE (+,-)``; block ``k`` is block ``NE`` rotated by
``k * 90`` degrees. Each block has a curb made of three polylines: ``<corner>_l`` (straight,
along ``e_l``), ``<corner>_arc`` (a quarter arc of radius ``R = corner_radius``, 8 points) and
``<corner>_r`` (straight, along ``e_r``); the straight parts end ``arm_length`` metres from the
corner point (``(W, W)`` for ``NE``). The arc is a curb of its own so that the map derives the
corner frame ``(e_l, e_r)`` exactly along the straight curbs (a curb that contains the arc
would tilt the derived frame by a few degrees). For ``NE``: ``e_l = +x`` (the curb along the
horizontal road) and ``e_r = +y``, so ``cross(e_l, e_r) > 0``. A sidewalk strip of width ``s``
runs beside every curb (so each block's sidewalk is an L shape with a square outer corner).

Four crosswalks, one per road arm, ids ``E``, ``N``, ``W``, ``S`` (crosswalk ``k`` is crosswalk
``E`` rotated by ``k * 90`` degrees). Crosswalk ``E`` is the rectangle
``x in [W + R + g, W + R + g + crosswalk_width]``, ``|y| <= W`` (``g = crosswalk_setback``):
it crosses the horizontal road just beyond the corner arcs and connects corners ``SE`` and
``NE``. In general crosswalk ``k`` connects corner ``k - 1`` and corner ``k`` (mod 4), and the
crosswalks of corner ``k`` in corner-relative order are ``(k, k + 1)`` (first the one across
the road beside curb ``l``). Signal ``P1`` governs ``N`` and ``S`` (they cross the vertical road,
pedestrians walk east-west), ``P2`` governs ``E`` and ``W``.

Each corner has a zone: the square ``[0, z] x [0, z]`` of its corner frame with
``z = max(s + 0.5, R + g + crosswalk_width + 0.8)``. It is the block's sidewalk square at the
corner, enlarged where needed so that it also reaches past the far edge of the near crosswalk:
the zone entry is the decision instant, and every route-specific motion (including the turn
onto the near crosswalk) starts inside the zone, never before it. A pedestrian arriving over a
crosswalk enters the far corner's zone as it steps onto the far curb (the crosswalk lies within
the zone's extent along that curb): that is the second decision instant.

The whole scene is built in the local frame, then rotated by ``rotation_deg`` and translated
by ``offset`` into the world frame (tracks too), so world x-y is not aligned with the curbs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from ...exceptions import ParameterError
from ...scene.map import Crosswalk, Curb, SceneMap
from ...scene.scene import Scene
from ...scene.signals import SignalTimeline
from ._checks import _instance, _number

__all__ = [
    "IntersectionGeometry", "DEFAULT_GEOMETRY", "TRANSFER_GEOMETRY",
    "CORNER_IDS", "ARM_NAMES", "CROSSWALK_IDS", "SIGNAL_IDS", "walkable_area", "build_scene",
]

CORNER_IDS = ("NE", "NW", "SW", "SE")
ARM_NAMES = ("l", "r")
CROSSWALK_IDS = ("E", "N", "W", "S")
SIGNAL_IDS = ("P1", "P2")

_ARC_POINTS = 8


@dataclass(frozen=True)
class IntersectionGeometry:
    """Geometry of the orthogonal four-way intersection (metres, degrees).

    Parameters
    ----------
    road_half_width : float
        ``W``: each road spans ``2 W`` between its curbs.
    sidewalk_width : float
        ``s``: width of the sidewalk strip beside every curb (>= 2 m).
    corner_radius : float
        ``R``: radius of the curb arc at each corner (0 gives a sharp corner; at most
        ``1.5 * s`` so the sidewalk stays walkable around the corner).
    crosswalk_width : float
        Width of each crosswalk along the road (>= 1.5 m).
    arm_length : float
        Visible sidewalk length from each corner point along each curb.
    rotation_deg : float
        Rotation of the whole scene in the world frame (counter-clockwise, degrees).
    offset : (2,) tuple
        World translation of the intersection centre.
    crosswalk_setback : float
        Gap between the end of the corner arc and the near edge of the crosswalk.
    """

    road_half_width: float = 5.0
    sidewalk_width: float = 4.0
    corner_radius: float = 1.5
    crosswalk_width: float = 3.0
    arm_length: float = 22.0
    rotation_deg: float = 23.0
    offset: tuple[float, float] = (12.0, -7.0)
    crosswalk_setback: float = 0.2

    def __post_init__(self) -> None:
        _number("road_half_width", self.road_half_width, lo=0.5)
        s = _number("sidewalk_width", self.sidewalk_width, lo=2.0)
        r = _number("corner_radius", self.corner_radius, lo=0.0, hi=1.5 * s)
        _number("crosswalk_width", self.crosswalk_width, lo=1.5)
        g = _number("crosswalk_setback", self.crosswalk_setback, lo=0.0)
        _number("rotation_deg", self.rotation_deg)
        try:
            ox, oy = self.offset
        except (TypeError, ValueError):
            raise ParameterError(f"offset must be an (x, y) pair, got {self.offset!r}") from None
        object.__setattr__(self, "offset", (_number("offset[0]", ox), _number("offset[1]", oy)))
        far_edge = r + g + float(self.crosswalk_width)
        _number("arm_length", self.arm_length, lo=max(far_edge, self.zone_size) + 5.0)
        for name in ("road_half_width", "sidewalk_width", "corner_radius", "crosswalk_width",
                     "arm_length", "rotation_deg", "crosswalk_setback"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def crosswalk_center(self) -> float:
        """Distance from a corner point, along the curb, to the crosswalk centre line."""
        return self.corner_radius + self.crosswalk_setback + 0.5 * self.crosswalk_width

    @property
    def zone_size(self) -> float:
        """Side ``z`` of the square corner zone in the corner frame."""
        far_edge = self.corner_radius + self.crosswalk_setback + self.crosswalk_width
        return max(self.sidewalk_width + 0.5, far_edge + 0.8)

    def to_world(self, xy: np.ndarray) -> np.ndarray:
        """Local ``(n, 2)`` points to world ``(n, 2)`` points (rotate, then translate)."""
        return np.asarray(xy, dtype=np.float64) @ _rotation(self.rotation_deg).T + np.asarray(
            self.offset)


DEFAULT_GEOMETRY = IntersectionGeometry()
TRANSFER_GEOMETRY = IntersectionGeometry(
    road_half_width=6.5, sidewalk_width=3.0, corner_radius=4.0, crosswalk_width=2.5,
    arm_length=22.0, rotation_deg=-35.0, offset=(-20.0, 15.0),
)


# ---------------------------------------------------------------------------- frames
def _rotation(deg: float) -> np.ndarray:
    """``(2, 2)`` counter-clockwise rotation by ``deg`` degrees."""
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _rot90(k: int) -> np.ndarray:
    """``(2, 2)`` rotation by ``k * 90`` degrees (block / crosswalk ``k`` from ``NE`` / ``E``)."""
    return np.linalg.matrix_power(np.array([[0.0, -1.0], [1.0, 0.0]]), k % 4)


def _corner_frame(corner: int, arm: int, geom: IntersectionGeometry) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """``(M, c)``: canonical coordinates of ``(corner, arm)`` to local, ``p @ M.T + c``.

    Canonical frame of corner ``k`` and arm ``a``: origin at the corner point, ``u`` along arm
    ``a`` (away from the corner), ``v`` along the other arm. ``M : (2, 2)``, ``c : (2,)``.
    """
    swap = np.eye(2) if arm == 0 else np.array([[0.0, 1.0], [1.0, 0.0]])
    rk = _rot90(corner)
    w = geom.road_half_width
    return rk @ swap, rk @ np.array([w, w])


def _sig_of(crosswalk: int) -> str:
    """Id of the signal that governs crosswalk index ``crosswalk`` (0-3 = E, N, W, S)."""
    return "P2" if crosswalk % 2 == 0 else "P1"


# ---------------------------------------------------------------------------- shapes
def _ne_arc(geom: IntersectionGeometry, n: int = _ARC_POINTS) -> np.ndarray:
    """Curb arc of block NE from ``(W + R, W)`` to ``(W, W + R)``: ``(n, 2)`` local points."""
    w, r = geom.road_half_width, geom.corner_radius
    ang = np.linspace(1.5 * np.pi, np.pi, n)
    return np.stack([w + r + r * np.cos(ang), w + r + r * np.sin(ang)], axis=1)


def _ne_block(geom: IntersectionGeometry, arm_length: float) -> np.ndarray:
    """Sidewalk polygon (L shape, rounded at the curb) of block NE: ``(m, 2)`` local points."""
    w, s, r, L = geom.road_half_width, geom.sidewalk_width, geom.corner_radius, arm_length
    pts = [(L, 0.0)]
    if r > 0:
        pts += [tuple(p - w) for p in _ne_arc(geom, 16)]
    else:
        pts.append((0.0, 0.0))
    pts += [(0.0, L), (s, L), (s, s), (L, s)]
    return np.asarray(pts) + w


def _east_crosswalk(geom: IntersectionGeometry) -> np.ndarray:
    """Polygon ``(4, 2)`` (local frame) of crosswalk ``E``."""
    w = geom.road_half_width
    x0 = w + geom.corner_radius + geom.crosswalk_setback
    x1 = x0 + geom.crosswalk_width
    return np.array([[x0, -w], [x1, -w], [x1, w], [x0, w]])


def walkable_area(geometry: IntersectionGeometry = DEFAULT_GEOMETRY, frame: str = "world",
                  arm_length: float | None = None):
    """Sidewalks and crosswalks as one shapely geometry.

    Parameters
    ----------
    geometry : IntersectionGeometry
    frame : {"world", "local"}
    arm_length : float, optional
        Sidewalk length from each corner (default ``geometry.arm_length``).

    Returns
    -------
    shapely.Polygon or MultiPolygon
    """
    _instance("geometry", geometry, IntersectionGeometry)
    if frame not in ("world", "local"):
        raise ParameterError(f"frame must be 'world' or 'local', got {frame!r}")
    L = geometry.arm_length if arm_length is None else _number("arm_length", arm_length, lo=1.0)
    block, cw = _ne_block(geometry, L), _east_crosswalk(geometry)
    parts = []
    for k in range(4):
        rk = _rot90(k)
        for poly in (block, cw):
            pts = poly @ rk.T
            if frame == "world":
                pts = geometry.to_world(pts)
            parts.append(shapely.Polygon(pts))
    return shapely.union_all(parts)


def build_scene(geometry: IntersectionGeometry = DEFAULT_GEOMETRY,
                signals: SignalTimeline | None = None, scene_id: str = "synthetic",
                info: dict | None = None) -> Scene:
    """The :class:`Scene` of the synthetic intersection (world frame).

    Parameters
    ----------
    geometry : IntersectionGeometry
    signals : SignalTimeline, optional
        Empty when omitted.
    scene_id : str
    info : dict, optional
        Stored in ``Scene.info``.
    """
    g = _instance("geometry", geometry, IntersectionGeometry)
    w, r, L, z = g.road_half_width, g.corner_radius, g.arm_length, g.zone_size
    curbs, corners, crosswalks = [], [], []
    ne_curbs = {"l": np.array([[w + r, w], [w + L, w]]),
                "arc": _ne_arc(g) if r > 0 else None,
                "r": np.array([[w, w + r], [w, w + L]])}
    zone = np.array([[w, w], [w + z, w], [w + z, w + z], [w, w + z]])
    cw_poly = _east_crosswalk(g)
    for k, cid in enumerate(CORNER_IDS):
        rk = _rot90(k)
        for part in ("l", "arc", "r"):
            if ne_curbs[part] is not None:
                curbs.append(Curb(f"{cid}_{part}", g.to_world(ne_curbs[part] @ rk.T)))
        xid = CROSSWALK_IDS[k]
        crosswalks.append(Crosswalk(xid, g.to_world(cw_poly @ rk.T),
                                    signal_id="P2" if k % 2 == 0 else "P1"))
        corners.append({
            "id": cid, "point": g.to_world(np.array([[w, w]]) @ rk.T)[0],
            "curb_l": f"{cid}_l", "curb_r": f"{cid}_r",
            "zone": g.to_world(zone @ rk.T),
            "crosswalks": (CROSSWALK_IDS[k], CROSSWALK_IDS[(k + 1) % 4]),
        })
    xmin, ymin, xmax, ymax = walkable_area(g).bounds
    roi = (xmin - 2.0, ymin - 2.0, xmax + 2.0, ymax + 2.0)
    smap = SceneMap(curbs=curbs, corners=corners, crosswalks=crosswalks, roi=roi,
                    scene_id=scene_id)
    return Scene(map=smap, signals=SignalTimeline.empty() if signals is None else signals,
                 scene_id=scene_id, info=info or {})
