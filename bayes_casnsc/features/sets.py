"""The built-in transition features as numpy functions (Habibi et al., Sec. IV-B).

See :mod:`bayes_casnsc.features` for the table of sets, the traffic-light encoding and the
velocity frames.
"""

from __future__ import annotations

import numpy as np

from ..scene.scene import Scene

__all__ = ["corner_signal_levels", "traffic_light_feature", "curb_distance_features", "corner_frame",
           "curbside_orientation_features"]


def _position(xy: np.ndarray, t: np.ndarray, scene: Scene | None) -> np.ndarray:
    return xy


_LEVEL = np.array([0.0, 1.0, 0.5, 0.5])  # indexed by SignalState: red, green, yellow, unknown


def _need_corners(scene: Scene | None, name: str) -> Scene:
    if scene is None:
        raise ValueError(f"feature set {name!r} needs a scene; got None")
    if not scene.map.corners:
        raise ValueError(
            f"feature set {name!r} needs a scene map with corners; scene "
            f"{scene.scene_id!r} has none"
        )
    return scene


def corner_signal_levels(scene: Scene, corner_index: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Green levels ``(n, 2)`` of the two crosswalks of each sample's corner at times ``t``.

    ``corner_index : (n,)`` indexes ``scene.map.corner_list()``; ``t : (n,)`` seconds.
    """
    corners = scene.map.corner_list()
    out = np.full((corner_index.shape[0], 2), 0.5)
    for ci, corner in enumerate(corners):
        sel = corner_index == ci
        if not sel.any():
            continue
        sids = []
        for cw_id in corner.crosswalks[:2]:
            sid = scene.map.crosswalks[cw_id].signal_id
            if sid is not None and sid not in scene.signals:
                raise ValueError(
                    f"crosswalk {cw_id!r} names signal {sid!r}, which the scene's timeline "
                    f"lacks (known: {scene.signals.signal_ids})"
                )
            sids.append(sid)
        if len(sids) == 1:
            sids = sids * 2
        for k, sid in enumerate(sids):
            if sid is not None:
                out[sel, k] = _LEVEL[scene.signals.state(sid, t[sel])]
    return out


def traffic_light_feature(levels: np.ndarray) -> np.ndarray:
    """``tr = 2 g_l + g_r - 1.5`` from green levels ``(n, 2)``: ``(n,)``."""
    return 2.0 * levels[:, 0] + levels[:, 1] - 1.5


def _tr(xy: np.ndarray, t: np.ndarray, scene: Scene, name: str) -> np.ndarray:
    scene = _need_corners(scene, name)
    ci = scene.map.nearest_corner(xy)
    return traffic_light_feature(corner_signal_levels(scene, ci, t))


def _casnsc1(xy, t, scene):
    return np.c_[xy, _tr(xy, t, scene, "casnsc1")]


def _rotated(xy: np.ndarray, theta: float) -> np.ndarray:
    """Coordinates of ``xy : (n, 2)`` in a frame rotated by ``theta``: ``(n, 2)``."""
    c, s = np.cos(theta), np.sin(theta)
    return np.c_[c * xy[:, 0] + s * xy[:, 1], -s * xy[:, 0] + c * xy[:, 1]]


def curbside_orientation_features(xy: np.ndarray, scene: Scene) -> np.ndarray:
    """``(x', y')``: position relative to the intersection centre (the mean of the corner
    points), in the frame rotated by the scene's curb orientation angle: ``(n, 2)``.

    Measuring from the centre makes ``(x', y')`` invariant to translations of the whole scene;
    rotations leave it unchanged up to the 90-degree ambiguity of the dominant curb direction
    (the angle is reduced to ``[-45, 45)`` degrees).
    """
    scene = _need_corners(scene, "casnsc2")
    centre = np.mean([c.point for c in scene.map.corner_list()], axis=0)
    return _rotated(xy - centre, scene.map.orientation)


def _rotation_rows(angle: np.ndarray) -> np.ndarray:
    """``(n, 2, 2)`` matrices whose rows are ``(cos a, sin a)`` and ``(-sin a, cos a)``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)


def _curb_aligned_frame(xy: np.ndarray, scene: Scene) -> np.ndarray:
    return _rotation_rows(np.full(xy.shape[0], _need_corners(scene, "casnsc2").map.orientation))


def corner_frame(xy: np.ndarray, scene: Scene) -> np.ndarray:
    """Orthonormal frame of each point's nearest corner: ``e_l`` and its left normal."""
    scene = _need_corners(scene, "casnsc3")
    corners = scene.map.corner_list()
    ci = scene.map.nearest_corner(xy)
    ang = np.array([np.arctan2(c.e_l[1], c.e_l[0]) for c in corners])[ci]
    return _rotation_rows(ang)


def _casnsc2(xy, t, scene):
    return np.c_[curbside_orientation_features(xy, scene), _tr(xy, t, scene, "casnsc2")]


def curb_distance_features(xy: np.ndarray, scene: Scene) -> np.ndarray:
    """``(c_l, c_r)`` of each point relative to its nearest corner: ``(n, 2)``."""
    scene = _need_corners(scene, "casnsc3")
    corners = scene.map.corner_list()
    ci = scene.map.nearest_corner(xy)
    out = np.empty((xy.shape[0], 2))
    for k, corner in enumerate(corners):
        sel = ci == k
        if sel.any():
            out[sel] = corner.curb_distances(xy[sel])
    return out


def _casnsc3(xy, t, scene):
    return np.c_[curb_distance_features(xy, scene), _tr(xy, t, scene, "casnsc3")]
