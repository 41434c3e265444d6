"""The feature-set registry: named maps from positions and times to GP inputs.

A :class:`FeatureSet` maps positions ``xy : (n, 2)``, signal-query times ``t : (n,)`` and a
:class:`~bayes_casnsc.scene.Scene` to transition features ``X : (n, d)``, and optionally gives
the velocity frame in which its GP patterns express velocities and a torch program of the
same features for the batched path. The built-in sets are registered by
:mod:`bayes_casnsc.features`; register your own with :func:`register_feature_set`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError
from ..scene.scene import Scene

__all__ = ["FeatureSet", "register_feature_set", "get_feature_set", "available_feature_sets",
           "to_velocity_frame"]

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
    poolable : bool, whether ``fn`` and ``frame`` read no scene element but each point's
        nearest corner (its curbs, its crosswalks' signals) and the point itself: then in a
        disjoint union of scenes every point has the features it has in its own scene, and
        the scenes of several intersections can be pooled in one fit
        (:func:`~bayes_casnsc.data.pooling.pool_scenes`). A set that reads the whole map
        (an intersection centre, a global orientation) is not
    method : str, the row name of CASNSC with this feature set in result tables
        (``"CASNSC-3"``); default: the set's name
    batch : callable ``(scene, t_now (P,), dtype, device) -> program``, optional
        The same features as torch code for the batched rollout
        (:mod:`bayes_casnsc.casnsc.rollout`): ``program(xy (M, 2) tensor, ped (M,) long tensor)``
        returns ``X (M, d)`` and ``R (M, 2, 2)`` (or None), evaluated with the signals at
        each row's pedestrian's prediction time ``t_now[ped]``. A program whose attribute
        ``arrays`` is true also takes numpy arrays (and returns them), so that a CPU rollout
        of few rows may run on numpy (:func:`~bayes_casnsc.casnsc.rollout.uses_numpy`; the
        built-in programs are written so, :mod:`bayes_casnsc.arrays`). Without ``batch`` the
        rollout calls ``fn`` and ``frame`` on all rows at once (numpy, slower).
    """

    name: str
    dims: tuple[str, ...]
    fn: FeatureFn
    needs_scene: bool = False
    description: str = ""
    frame: Callable[[np.ndarray, Scene | None], np.ndarray] | None = None
    batch: Callable[..., Callable] | None = None
    method: str = ""
    poolable: bool = False

    @property
    def method_name(self) -> str:
        """Row name in result tables: ``method``, or the set's name when it is empty."""
        return self.method or self.name

    def rotations(self, xy: np.ndarray, scene: Scene | None = None) -> np.ndarray | None:
        """The velocity frames ``(n, 2, 2)`` at ``xy : (n, 2)``, or None for the world frame."""
        if self.frame is None:
            return None
        return np.asarray(self.frame(np.asarray(xy, dtype=np.float64).reshape(-1, 2), scene))

    def batch_program(self, scene: Scene | None, t_now: np.ndarray, dtype, device) -> Callable:
        """The torch program of the batched rollout: :attr:`batch`, or (without one) this
        set's numpy functions applied to all rows at once.

        ``program(xy (M, 2) tensor, ped (M,) long tensor) -> (X (M, d), R (M, 2, 2) | None)``,
        the signals read at ``t_now[ped]``.
        """
        if self.batch is not None:
            return self.batch(scene, t_now, dtype, device)
        import torch

        def program(xy, ped):
            p = xy.detach().cpu().double().numpy()
            X = self(p, t_now[ped.cpu().numpy()], scene)
            R = self.rotations(p, scene)
            return (torch.as_tensor(X, dtype=dtype, device=device),
                    None if R is None else torch.as_tensor(R, dtype=dtype, device=device))

        return program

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
        raise ParameterError(f"register_feature_set takes a FeatureSet, got {type(fs).__name__}")
    if fs.name in _REGISTRY and not overwrite:
        raise ValueError(f"feature set {fs.name!r} is already registered (pass overwrite=True)")
    _REGISTRY[fs.name] = fs
    return fs


def get_feature_set(name: str | FeatureSet) -> FeatureSet:
    """Look up a feature set by name (or pass one through)."""
    if isinstance(name, FeatureSet):
        return name
    if not isinstance(name, str):
        raise ParameterError(f"feature_set must be a name or a FeatureSet, got {type(name).__name__}")
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ParameterError(
            f"unknown feature set {name!r}; available: {available_feature_sets()}"
        ) from None


def available_feature_sets() -> list[str]:
    return sorted(_REGISTRY)


def to_velocity_frame(R: np.ndarray | None, u: np.ndarray) -> np.ndarray:
    """Velocities ``u : (n, 2)`` in the frames ``R : (n, 2, 2)`` (``v_local = R v``);
    unchanged when ``R`` is None (the world frame)."""
    return u if R is None else np.einsum("nij,nj->ni", R, u)
