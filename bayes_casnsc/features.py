"""Transition features and the registry of named feature sets.

A feature set maps positions ``xy : (n, 2)``, signal-query times ``t : (n,)`` and a
:class:`~bayes_casnsc.scene.Scene` to transition features ``X : (n, d)``, the inputs of the
GP motion patterns (Habibi et al., Sec. IV). The dictionary never uses them: it is always
learned on the grid encoding.

Training features use each sample's own time. At prediction time the predictor passes the
prediction time ``t_now`` for every rollout step: the signal state is the one observed when
the prediction is made, while position-dependent features are recomputed at each new
position.

Built in: ``asnsc`` = ``(x, y)``. Register your own with :func:`register_feature_set`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .scene.scene import Scene

__all__ = ["FeatureSet", "register_feature_set", "get_feature_set", "available_feature_sets"]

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
    """

    name: str
    dims: tuple[str, ...]
    fn: FeatureFn
    needs_scene: bool = False
    description: str = ""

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


register_feature_set(FeatureSet("asnsc", ("x", "y"), _position, needs_scene=False,
                                description="position in the scene frame (ASNSC)"))
