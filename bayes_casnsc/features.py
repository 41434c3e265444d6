"""Transition features and the registry of named feature sets.

A feature set maps positions ``xy : (n, 2)``, signal-query times ``t : (n,)`` and a
:class:`~bayes_casnsc.scene.Scene` to transition features ``X : (n, d)``, the inputs of the
GP motion patterns (Habibi et al., Sec. IV). The dictionary never uses them: it is always
learned on the grid encoding.

Training features use each sample's own time. At prediction time the predictor passes the
prediction time ``t_now`` for every rollout step: the signal state is the one observed when
the prediction is made, while position-dependent features are recomputed at each new
position.

Built in (Habibi et al., Sec. IV-B):

============  ====================  ===============================================
name          features              meaning
============  ====================  ===============================================
``asnsc``     ``(x, y)``            position in the scene frame (ASNSC)
``casnsc1``   ``(x, y, tr)``        position and pedestrian traffic light
``casnsc2``   ``(x', y', tr)``      position in the curb-aligned frame (from the centre)
``casnsc3``   ``(c_l, c_r, tr)``    signed distances to the nearest corner's curbs
============  ====================  ===============================================

Traffic-light encoding
----------------------
``tr`` describes the two crosswalks of the nearest corner, in corner-relative order
(``l`` first, see :class:`~bayes_casnsc.scene.map.Corner`): with ``g = 0`` red, ``0.5``
yellow or unknown, ``1`` green, ``tr = 2 g_l + g_r - 1.5``. It is a two-bit code on one axis:
complementary phases (the paper's case, ``T2 = not T1``) map to ``+-0.5``, as a single
dimension suffices there; phases that switch together (an exclusive pedestrian phase, as in
SinD Chongqing) map to ``+-1.5``, so "all green" and "all red" stay apart. A corner with a
single crosswalk uses ``g_r = g_l``; one with none, or a crosswalk without a signal id, uses
``0.5`` (unknown). A crosswalk naming a signal that the timeline lacks is an error.

Velocity frames
---------------
``casnsc2`` and ``casnsc3`` also express the GP targets (unit velocities) in a scene-relative
frame: the curb-aligned frame for ``casnsc2``, the nearest corner's frame (``e_l`` and its
left normal) for ``casnsc3``; rollouts rotate the predicted velocity back to the world. With
world-frame velocities, position-free features could not carry a model to a rotated scene
(the paper's GPs map to world ``v_x, v_y``; measured on the synthetic transfer geometry, that
fails on straight walks). ``asnsc`` and ``casnsc1`` use world velocities.

Register your own with :func:`register_feature_set`, e.g.::

    def speed_limit_zone(xy, t, scene):
        return np.c_[xy, my_zone_value(xy)]

    register_feature_set(FeatureSet("my_set", ("x", "y", "zone"), speed_limit_zone,
                                    needs_scene=True))
    CASNSC(feature_set="my_set").fit(tracks, scene)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .scene.scene import Scene

__all__ = [
    "FeatureSet", "register_feature_set", "get_feature_set", "available_feature_sets",
    "corner_signal_levels", "traffic_light_feature", "curb_distance_features",
    "curbside_orientation_features",
]

FeatureFn = Callable[[np.ndarray, np.ndarray, "Scene | None"], np.ndarray]


@dataclass(frozen=True)
class FeatureSet:
    """A named transition-feature map.

    Attributes
    ----------
    name : str
    dims : tuple of str, the feature names (``d = len(dims)``)
    fn : callable ``(xy (n, 2), t (n,), scene) -> (n, d)``
    needs_scene : bool, whether ``fn`` reads the scene (map or signals)
    description : str
    frame : callable ``(xy (n, 2), scene) -> (n, 2, 2)``, optional
        Rotation matrices ``R`` (rows: the local frame's axes in world coordinates) in which
        the GP motion patterns of this feature set express velocities, ``v_local = R v``.
        ``None`` means the world frame. Scene-relative features with a scene-relative
        velocity frame make the whole model invariant to rigid motions of the scene.
    batch : callable ``(scene, t_now (P,), dtype, device) -> program``, optional
        The same features as torch code for the batched rollout
        (:mod:`bayes_casnsc.rollout`): ``program(xy (M, 2) tensor, ped (M,) long tensor)``
        returns ``X (M, d)`` and ``R (M, 2, 2)`` (or None), evaluated with the signals at
        each row's pedestrian's prediction time ``t_now[ped]``. Without it the rollout
        calls ``fn`` and ``frame`` on all rows at once (numpy, slower).
    """

    name: str
    dims: tuple[str, ...]
    fn: FeatureFn
    needs_scene: bool = False
    description: str = ""
    frame: Callable[[np.ndarray, Scene | None], np.ndarray] | None = None
    batch: Callable[..., Callable] | None = None

    def rotations(self, xy: np.ndarray, scene: Scene | None = None) -> np.ndarray | None:
        """The velocity frames ``(n, 2, 2)`` at ``xy : (n, 2)``, or None for the world frame."""
        if self.frame is None:
            return None
        return np.asarray(self.frame(np.asarray(xy, dtype=np.float64).reshape(-1, 2), scene))

    @property
    def dim(self) -> int:
        return len(self.dims)

    def __call__(self, xy: np.ndarray, t: np.ndarray, scene: Scene | None = None) -> np.ndarray:
        """Features ``(n, d)`` of positions ``xy : (n, 2)`` at times ``t : (n,)``."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        t = np.broadcast_to(np.asarray(t, dtype=np.float64), (xy.shape[0],))
        if self.needs_scene and scene is None:
            raise ValueError(f"feature set {self.name!r} needs a scene (map and signals); got None")
        X = np.asarray(self.fn(xy, t, scene), dtype=np.float64)
        if X.shape != (xy.shape[0], self.dim):
            raise ValueError(
                f"feature set {self.name!r} returned shape {X.shape}, expected {(xy.shape[0], self.dim)}"
            )
        if not np.all(np.isfinite(X)):
            raise ValueError(f"feature set {self.name!r} produced NaN/inf features")
        return X


_REGISTRY: dict[str, FeatureSet] = {}


def register_feature_set(fs: FeatureSet, overwrite: bool = False) -> FeatureSet:
    """Add a feature set to the registry so ``CASNSC(feature_set=fs.name)`` can use it.

    Raises ``ValueError`` if the name is taken and ``overwrite`` is false.
    """
    if not isinstance(fs, FeatureSet):
        raise TypeError(f"register_feature_set takes a FeatureSet, got {type(fs).__name__}")
    if fs.name in _REGISTRY and not overwrite:
        raise ValueError(f"feature set {fs.name!r} is already registered (pass overwrite=True)")
    _REGISTRY[fs.name] = fs
    return fs


def get_feature_set(name: str | FeatureSet) -> FeatureSet:
    """Look up a feature set by name (or pass one through)."""
    if isinstance(name, FeatureSet):
        return name
    if not isinstance(name, str):
        raise TypeError(f"feature_set must be a name or a FeatureSet, got {type(name).__name__}")
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown feature set {name!r}; available: {available_feature_sets()}"
        ) from None


def available_feature_sets() -> list[str]:
    return sorted(_REGISTRY)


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


def _corner_frame(xy: np.ndarray, scene: Scene) -> np.ndarray:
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


# ---------------------------------------------------------------------- batched programs
# Torch versions of the built-in feature sets for the batched rollout. Position-dependent
# parts use per-corner tables; the signal part is constant during a rollout (signals are read
# at the prediction time), so it is a table ``tr (P, C)`` per pedestrian and corner.


def _torch_tables(scene: Scene, t_now: np.ndarray, name: str, dtype, device) -> dict:
    import torch

    scene = _need_corners(scene, name)
    corners = scene.map.corner_list()
    P, C = t_now.shape[0], len(corners)
    tr = np.empty((P, C))
    for ci in range(C):
        tr[:, ci] = traffic_light_feature(corner_signal_levels(scene, np.full(P, ci), t_now))
    pts = np.stack([c.point for c in corners])  # (C, 2)
    normals = np.stack([np.stack(c.normals) for c in corners])  # (C, 2, 2): rows n_l, n_r
    ang = np.array([np.arctan2(c.e_l[1], c.e_l[0]) for c in corners])
    rot = _rotation_rows(ang)  # (C, 2, 2)
    t = {k: torch.as_tensor(v, dtype=dtype, device=device)
         for k, v in (("tr", tr), ("pts", pts), ("normals", normals), ("rot", rot))}
    t["pts_sq"] = (t["pts"] ** 2).sum(-1)  # (C,)
    return t


def _nearest(tab: dict, xy):
    """Nearest corner of each row, as in :meth:`SceneMap.nearest_corner`: ``(M,)``."""
    d2 = tab["pts_sq"][None, :] - 2.0 * xy @ tab["pts"].T  # (M, C), |xy|^2 is common
    return d2.argmin(-1)


def _batch_asnsc(scene, t_now, dtype, device):
    return lambda xy, ped: (xy, None)


def _batch_casnsc1(scene, t_now, dtype, device):
    import torch

    tab = _torch_tables(scene, t_now, "casnsc1", dtype, device)

    def program(xy, ped):
        ci = _nearest(tab, xy)
        return torch.cat([xy, tab["tr"][ped, ci][:, None]], -1), None

    return program


def _batch_casnsc2(scene, t_now, dtype, device):
    import torch

    tab = _torch_tables(scene, t_now, "casnsc2", dtype, device)
    centre = tab["pts"].mean(0)
    R = torch.as_tensor(_rotation_rows(np.array([scene.map.orientation]))[0], dtype=dtype,
                        device=device)  # (2, 2)

    def program(xy, ped):
        ci = _nearest(tab, xy)
        X = torch.cat([(xy - centre) @ R.T, tab["tr"][ped, ci][:, None]], -1)
        return X, R.expand(xy.shape[0], 2, 2)

    return program


def _batch_casnsc3(scene, t_now, dtype, device):
    import torch

    tab = _torch_tables(scene, t_now, "casnsc3", dtype, device)
    P, C = tab["tr"].shape
    # one product gives, for every corner, [c_l, c_r, tr, |xy - p|^2 - |xy|^2]:
    # Y = xy W + bias[ped] with W (2, 4C) and bias (P, 4C)
    nrm, pts = tab["normals"], tab["pts"]  # (C, 2, 2), (C, 2)
    W = torch.zeros(2, C, 4, dtype=dtype, device=device)
    W[:, :, 0], W[:, :, 1], W[:, :, 3] = nrm[:, 0].T, nrm[:, 1].T, -2.0 * pts.T
    bias = torch.zeros(P, C, 4, dtype=dtype, device=device)
    bias[:, :, :2] = -(nrm @ pts[:, :, None])[:, :, 0]
    bias[:, :, 2] = tab["tr"]
    bias[:, :, 3] = tab["pts_sq"]
    W, bias = W.reshape(2, 4 * C), bias.reshape(P, 4 * C)
    single = P == 1

    def program(xy, ped):
        Y = (xy @ W + (bias if single else bias[ped])).view(-1, C, 4)  # (M, C, 4)
        ci = Y[:, :, 3].argmin(-1)  # nearest corner, as SceneMap.nearest_corner
        X = Y[torch.arange(Y.shape[0], device=Y.device), ci, :3]  # (M, 3): c_l, c_r, tr
        return X, tab["rot"][ci]

    return program


register_feature_set(FeatureSet("asnsc", ("x", "y"), _position, needs_scene=False,
                                description="position in the scene frame (ASNSC)",
                                batch=_batch_asnsc))
register_feature_set(FeatureSet("casnsc1", ("x", "y", "tr"), _casnsc1, needs_scene=True,
                                description="position and pedestrian traffic light (CASNSC-1)",
                                batch=_batch_casnsc1))
register_feature_set(FeatureSet("casnsc2", ("x'", "y'", "tr"), _casnsc2, needs_scene=True,
                                description="curbside orientation and traffic light (CASNSC-2)",
                                frame=_curb_aligned_frame, batch=_batch_casnsc2))
register_feature_set(FeatureSet("casnsc3", ("c_l", "c_r", "tr"), _casnsc3, needs_scene=True,
                                description="relative distance to curbside and traffic light "
                                            "(CASNSC-3)", frame=_corner_frame,
                                batch=_batch_casnsc3))
