"""Scene maps: curbs, corners (with their local frames and zones) and crosswalks.

The constructor takes plain geometry (arrays of metres in the scene frame), so the same
:class:`SceneMap` comes from the JSON scene file, the synthetic simulator or a lanelet2 map.

Conventions
-----------
A :class:`Corner` is where two curbs ``l`` and ``r`` meet. Its frame has the origin at the
corner point and unit axes ``e_l`` / ``e_r`` running along the two curbs away from the
corner, ordered so that ``cross(e_l, e_r) > 0`` (a right-handed frame, preserved by rigid
motions). The corner's block (the sidewalk side) lies in the quadrant spanned by ``e_l`` and
``e_r``. The signed distance to curb ``l`` is measured along the unit normal of ``l`` that
points into the block, so points on the sidewalk have ``c_l > 0`` and ``c_r > 0``, points on
the roadway beside curb ``l`` have ``c_l < 0`` (the paper's Fig. 3).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

__all__ = ["Curb", "Crosswalk", "Corner", "SceneMap"]

_MIN_CORNER_SIN = np.sin(np.deg2rad(15.0))


def _points(value: Any, name: str, min_points: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: points must be numeric (n, 2), got {type(value).__name__}") from exc
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name}: points must have shape (n, 2), got {arr.shape}")
    if arr.shape[0] < min_points:
        raise ValueError(f"{name}: needs at least {min_points} points, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: points contain NaN or inf")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Curb:
    """A curb line: ``points : (n, 2)`` metres, a polyline with ``n >= 2``."""

    id: str
    points: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", str(self.id))
        object.__setattr__(self, "points", _points(self.points, f"curb {self.id!r}", 2))
        object.__setattr__(self, "line", shapely.LineString(self.points))


@dataclass(frozen=True, eq=False)
class Crosswalk:
    """A crosswalk: ``polygon : (m, 2)`` metres (m >= 3) and the id of the governing signal."""

    id: str
    polygon: np.ndarray
    signal_id: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", str(self.id))
        object.__setattr__(self, "signal_id", None if self.signal_id is None else str(self.signal_id))
        object.__setattr__(self, "polygon", _points(self.polygon, f"crosswalk {self.id!r}", 3))
        poly = shapely.Polygon(self.polygon)
        if not poly.is_valid or poly.area <= 0:
            raise ValueError(f"crosswalk {self.id!r}: polygon is degenerate or self-intersecting")
        object.__setattr__(self, "shape", poly)

    def crossing_axis(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(centre (2,), direction (2,), length)``: the centre and the unit direction and
        length of the long side (across the road) of the polygon's minimum rotated rectangle;
        the crossing's centre line runs from ``centre - length/2 direction`` to ``centre +
        length/2 direction``."""
        box = self.shape.minimum_rotated_rectangle
        rect = np.asarray(box.exterior.coords)[:3]
        long = max([rect[1] - rect[0], rect[2] - rect[1]], key=np.linalg.norm)
        n = float(np.linalg.norm(long))
        return np.asarray(box.centroid.coords[0]), long / n, n


@dataclass(frozen=True, eq=False)
class Corner:
    """An intersection corner.

    Parameters
    ----------
    id : str
    point : (2,) array
        The corner point (where the straight parts of the two curbs would meet).
    curb_l, curb_r : str
        Ids of the two curbs that meet here (see the module's conventions).
    e_l, e_r : (2,) arrays
        Unit directions of the curbs away from the corner; the map computes them from the
        curb geometry when it builds the corner.
    zone : (m, 2) array, optional
        The corner zone on the sidewalk (the ``decision`` protocol's trigger).
    crosswalks : tuple of str
        Crosswalk ids at this corner in corner-relative order: first the one that crosses
        the road beside curb ``l``, then the one beside curb ``r``.
    """

    id: str
    point: np.ndarray
    curb_l: str
    curb_r: str
    e_l: np.ndarray
    e_r: np.ndarray
    zone: np.ndarray | None = None
    crosswalks: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", str(self.id))
        p = np.asarray(self.point, dtype=np.float64)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ValueError(f"corner {self.id!r}: point must be a finite (2,) array, got {p}")
        el = np.asarray(self.e_l, dtype=np.float64)
        er = np.asarray(self.e_r, dtype=np.float64)
        el, er = el / np.linalg.norm(el), er / np.linalg.norm(er)
        s = el[0] * er[1] - el[1] * er[0]
        if abs(s) < _MIN_CORNER_SIN:
            raise ValueError(
                f"corner {self.id!r}: curbs {self.curb_l!r} and {self.curb_r!r} are (nearly) "
                f"parallel (angle {np.degrees(np.arcsin(min(1.0, abs(s)))):.1f} deg); "
                "a corner needs two curbs that meet at an angle"
            )
        if s < 0:
            raise ValueError(
                f"corner {self.id!r}: cross(e_l, e_r) < 0; swap curb_l and curb_r so that the "
                "corner frame is right-handed"
            )
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "e_l", el)
        object.__setattr__(self, "e_r", er)
        object.__setattr__(self, "curb_l", str(self.curb_l))
        object.__setattr__(self, "curb_r", str(self.curb_r))
        object.__setattr__(self, "crosswalks", tuple(str(c) for c in self.crosswalks))
        if self.zone is not None:
            z = _points(self.zone, f"corner {self.id!r} zone", 3)
            shape = shapely.Polygon(z)
            if not shape.is_valid or shape.area <= 0:
                raise ValueError(f"corner {self.id!r}: its zone is not a simple polygon of "
                                 f"positive area ({shapely.is_valid_reason(shape)}); check "
                                 "the order of its points")
            object.__setattr__(self, "zone", z)
            object.__setattr__(self, "zone_shape", shape)
        else:
            object.__setattr__(self, "zone_shape", None)

    @property
    def normals(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit normals ``(n_l, n_r)`` of the two curbs pointing into the block."""
        el, er = self.e_l, self.e_r
        n_l = np.array([-el[1], el[0]])  # left normal of e_l: towards e_r since cross > 0
        n_r = np.array([er[1], -er[0]])  # right normal of e_r: towards e_l
        return n_l, n_r

    def curb_distances(self, xy: np.ndarray) -> np.ndarray:
        """Signed distances ``(c_l, c_r)`` of ``xy : (n, 2)`` to the two curb lines: ``(n, 2)``."""
        n_l, n_r = self.normals
        d = np.asarray(xy, dtype=np.float64) - self.point  # (n, 2)
        return np.stack([d @ n_l, d @ n_r], axis=-1)


def _by_id(items, cls, what: str) -> dict:
    """``{item.id: item}`` with a TypeError for other types and a ValueError for repeated ids."""
    out = {}
    for item in items:
        if not isinstance(item, cls):
            raise TypeError(f"{what}s must be {cls.__name__} objects, got {type(item).__name__}")
        if item.id in out:
            raise ValueError(f"duplicate {what} id {item.id!r}")
        out[item.id] = item
    return out


class SceneMap:
    """The static geometry of one intersection.

    Parameters
    ----------
    curbs : sequence of Curb
    corners : sequence of Corner or of mappings ``{id, point, curb_l, curb_r, zone?,
        crosswalks?}`` (``e_l`` / ``e_r`` are then derived from the curb geometry)
    crosswalks : sequence of Crosswalk
    roi : (xmin, ymin, xmax, ymax), optional
        Region of interest for the grid; defaults to the curbs' bounding box.
    orientation : float, optional
        Curb orientation angle in radians, in ``[-pi/4, pi/4)``; estimated from the curbs
        (length-weighted circular mean of ``4 * segment angle``) when omitted.
    scene_id : str
    """

    def __init__(
        self,
        curbs: Sequence[Curb] = (),
        corners: Sequence[Corner | Mapping[str, Any]] = (),
        crosswalks: Sequence[Crosswalk] = (),
        roi: Sequence[float] | None = None,
        orientation: float | None = None,
        scene_id: str = "",
    ):
        self.scene_id = str(scene_id)
        self.curbs: dict[str, Curb] = _by_id(curbs, Curb, "curb")
        self.crosswalks: dict[str, Crosswalk] = _by_id(crosswalks, Crosswalk, "crosswalk")
        self.corners: dict[str, Corner] = {}
        for c in corners:
            corner = c if isinstance(c, Corner) else self._corner_from_spec(c)
            for cid in (corner.curb_l, corner.curb_r):
                if cid not in self.curbs:
                    raise ValueError(f"corner {corner.id!r} names unknown curb {cid!r}")
            for cw in corner.crosswalks:
                if cw not in self.crosswalks:
                    raise ValueError(f"corner {corner.id!r} names unknown crosswalk {cw!r}")
            if corner.id in self.corners:
                raise ValueError(f"duplicate corner id {corner.id!r}")
            self.corners[corner.id] = corner
        if roi is None:
            if not self.curbs:
                raise ValueError("a SceneMap without curbs needs an explicit roi")
            allpts = np.concatenate([c.points for c in self.curbs.values()])
            roi = (*allpts.min(axis=0), *allpts.max(axis=0))
        roi = tuple(float(v) for v in roi)
        if len(roi) != 4 or not (roi[0] < roi[2] and roi[1] < roi[3]):
            raise ValueError(f"roi must be (xmin, ymin, xmax, ymax) with xmin<xmax, ymin<ymax; got {roi}")
        self.roi = roi
        if orientation is None:
            orientation = self.estimate_orientation() if self.curbs else 0.0
        self.orientation = float(orientation)

    # ------------------------------------------------------------------ construction helpers
    def _corner_from_spec(self, spec: Mapping[str, Any]) -> Corner:
        for key in ("id", "point", "curb_l", "curb_r"):
            if key not in spec:
                raise ValueError(f"corner spec needs {key!r}, got keys {sorted(spec)}")
        point = np.asarray(spec["point"], dtype=np.float64)
        dirs = []
        for key in ("curb_l", "curb_r"):
            cid = str(spec[key])
            if cid not in self.curbs:
                raise ValueError(f"corner {spec['id']!r} names unknown curb {cid!r}")
            dirs.append(self.curb_direction_from(cid, point))
        return Corner(
            id=spec["id"], point=point, curb_l=spec["curb_l"], curb_r=spec["curb_r"],
            e_l=dirs[0], e_r=dirs[1], zone=spec.get("zone"),
            crosswalks=tuple(spec.get("crosswalks", ())),
        )

    def curb_direction_from(self, curb_id: str, point: np.ndarray, reach: float = 8.0) -> np.ndarray:
        """Unit direction ``(2,)`` of a curb's straight part running away from ``point``.

        Takes the chord from the curb's vertex nearest ``point`` to the curb point ``reach``
        metres further along the curb, in the direction that leads away from ``point``.
        """
        line = self.curbs[curb_id].line
        s0 = line.project(shapely.Point(point))
        ends = [max(0.0, s0 - reach), min(line.length, s0 + reach)]
        far = [np.array(line.interpolate(s).coords[0]) for s in ends]
        dists = [np.linalg.norm(f - point) for f in far]
        target = far[int(np.argmax(dists))]
        near = np.array(line.interpolate(s0).coords[0])
        v = target - near
        if np.linalg.norm(v) < 1e-6:
            raise ValueError(f"curb {curb_id!r} is too short to give a direction at {point}")
        return v / np.linalg.norm(v)

    def estimate_orientation(self) -> float:
        """Dominant curb direction modulo 90 degrees, in radians in ``[-pi/4, pi/4)``."""
        num = 0.0 + 0.0j
        for c in self.curbs.values():
            d = np.diff(c.points, axis=0)
            ln = np.linalg.norm(d, axis=1)
            ang = np.arctan2(d[:, 1], d[:, 0])
            num += np.sum(ln * np.exp(4j * ang))
        if abs(num) < 1e-9:
            return 0.0
        theta = np.angle(num) / 4.0
        return float((theta + np.pi / 4) % (np.pi / 2) - np.pi / 4)

    # ------------------------------------------------------------------ queries
    def corner_list(self) -> list[Corner]:
        return list(self.corners.values())

    def nearest_corner(self, xy: np.ndarray) -> np.ndarray:
        """Index (into :meth:`corner_list`) of the nearest corner point: ``(n,)`` ints."""
        if not self.corners:
            raise ValueError(f"scene {self.scene_id!r} has no corners")
        pts = np.stack([c.point for c in self.corners.values()])  # (C, 2)
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        d2 = ((xy[:, None, :] - pts[None]) ** 2).sum(-1)  # (n, C)
        return np.argmin(d2, axis=1)

    def corner_zone_index(self, xy: np.ndarray) -> np.ndarray:
        """Index of the corner whose zone contains each point, ``-1`` for none: ``(n,)``."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.full(xy.shape[0], -1, dtype=np.int64)
        zones = [c.zone_shape for c in self.corners.values()]
        if all(z is None for z in zones):
            raise ValueError(f"scene {self.scene_id!r} has no corner zones")
        for k, z in enumerate(zones):
            if z is None:
                continue
            inside = shapely.contains_xy(z, xy[:, 0], xy[:, 1])
            out[(out < 0) & inside] = k
        return out

    def crosswalk_index(self, xy: np.ndarray) -> np.ndarray:
        """Index (into ``crosswalks``) of the crosswalk containing each point, ``-1`` for none."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.full(xy.shape[0], -1, dtype=np.int64)
        for k, cw in enumerate(self.crosswalks.values()):
            inside = shapely.contains_xy(cw.shape, xy[:, 0], xy[:, 1])
            out[(out < 0) & inside] = k
        return out

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict:
        return {
            "scene_id": self.scene_id,
            "roi": list(self.roi),
            "orientation_deg": float(np.degrees(self.orientation)),
            "curbs": [{"id": c.id, "points": c.points.tolist()} for c in self.curbs.values()],
            "crosswalks": [
                {"id": cw.id, "polygon": cw.polygon.tolist(), "signal": cw.signal_id}
                for cw in self.crosswalks.values()
            ],
            "corners": [
                {
                    "id": c.id, "point": c.point.tolist(), "curb_l": c.curb_l, "curb_r": c.curb_r,
                    "zone": None if c.zone is None else c.zone.tolist(),
                    "crosswalks": list(c.crosswalks),
                }
                for c in self.corners.values()
            ],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SceneMap:
        """The map of a scene JSON document's ``"map"`` object (schema in
        :mod:`bayes_casnsc.data.io`); a ``ValueError`` or ``TypeError`` naming the element
        and field that do not follow it."""
        if not isinstance(d, Mapping):
            raise TypeError(f"scene map must be a JSON object, got {type(d).__name__}")
        curbs = [Curb(c["id"], c["points"]) for c in _json_objects(d, "curbs", ("id", "points"))]
        crosswalks = [Crosswalk(c["id"], c["polygon"], c.get("signal"))
                      for c in _json_objects(d, "crosswalks", ("id", "polygon"))]
        corners = [{k: v for k, v in c.items() if v is not None}
                   for c in _json_objects(d, "corners", ("id", "point", "curb_l", "curb_r"))]
        for k, c in enumerate(corners):
            c["point"] = _json_numbers(c["point"], f"scene map JSON: corners[{k}] point", 2)
            cws = c.get("crosswalks", ())
            if not isinstance(cws, (list, tuple)) or isinstance(cws, str):
                raise ValueError(f"scene map JSON: corners[{k}] crosswalks must be a list of "
                                 f"crosswalk ids, got {type(cws).__name__}")
        roi = d.get("roi")
        if roi is not None:
            roi = _json_numbers(roi, "scene map JSON: roi [xmin, ymin, xmax, ymax]", 4)
        orientation = d.get("orientation_deg")
        if orientation is not None:
            orientation = np.radians(float(_json_numbers(
                orientation, "scene map JSON: orientation_deg", 0)))
        return cls(
            curbs=curbs,
            corners=corners,
            crosswalks=crosswalks,
            roi=roi,
            orientation=orientation,
            scene_id=d.get("scene_id", ""),
        )


def _json_objects(d: Mapping[str, Any], key: str, fields: tuple[str, ...]) -> list[Mapping]:
    """``d[key]`` (default ``[]``) as a list of JSON objects that have ``fields``."""
    items = d.get(key, [])
    if not isinstance(items, list):
        raise ValueError(f"scene map JSON: {key!r} must be a list of objects, got "
                         f"{type(items).__name__}")
    for k, item in enumerate(items):
        if not isinstance(item, Mapping):
            raise ValueError(f"scene map JSON: {key}[{k}] must be an object with the fields "
                             f"{list(fields)}, got {type(item).__name__} {_short(item)}")
        lacking = [f for f in fields if f not in item]
        if lacking:
            raise ValueError(f"scene map JSON: {key}[{k}] lacks the field(s) {lacking}")
    return items


def _json_numbers(value: Any, what: str, n: int) -> np.ndarray:
    """``value`` as ``n`` finite numbers, ``(n,)``; ``n=0``: one number, ``()``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != ((n,) if n else ()) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be {f'{n} finite numbers' if n else 'a finite number'}"
                         f", got {_short(value)}")
    return arr


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."

