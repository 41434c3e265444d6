"""Context features ``phi(c)`` of a transition: signal states and curb distances.

A transition is read at a position and a time. Its context is made of named feature groups
(:data:`CONTEXT_FEATURES`), each a few columns about the nearest corner of the scene map: the
green levels of its two crosswalks and the signed distances to its two curb lines.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import DataError
from ..features import corner_signal_levels, curb_distance_features
from ..scene.scene import Scene
from ..validation import check_instance, check_names, check_number

__all__ = ["CONTEXT_FEATURES", "context_feature_names", "transition_context", "check_phi"]

#: Named context feature groups and the names of their columns.
CONTEXT_FEATURES: dict[str, tuple[str, ...]] = {
    "signals": ("sig_l", "sig_r"),
    "curbs": ("curb_l", "curb_r"),
}


def _features_tuple(features: Any) -> tuple[str, ...]:
    """``features`` (a group name or a sequence of names) as a checked tuple of group names."""
    return check_names("context features", features, CONTEXT_FEATURES, allow_empty=False)


def context_feature_names(features: Any = ("signals",)) -> tuple[str, ...]:
    """Column names of :func:`transition_context` for ``features``."""
    return tuple(n for f in _features_tuple(features) for n in CONTEXT_FEATURES[f])


def transition_context(xy: np.ndarray, t: np.ndarray, scene: Scene,
                       features: Any = ("signals",), curb_scale: float = 5.0,
                       curb_clip: float = 2.0) -> tuple[np.ndarray, tuple[str, ...]]:
    """Context features ``phi(c)`` of transitions at positions ``xy`` and times ``t``.

    Parameters
    ----------
    xy : (n, 2) array, positions in the scene frame (metres)
    t : (n,) array, signal-query times (seconds); a scalar is broadcast
    scene : Scene, with corners (and signals for ``"signals"``)
    features : sequence of str, groups in order:

        ``"signals"``
            ``(sig_l, sig_r)``: the green levels ``g`` of the nearest corner's two crosswalks
            (corner-relative order, :func:`~bayes_casnsc.features.corner_signal_levels`) as
            ``2 g - 1``: ``-1`` red, ``0`` yellow or unknown, ``+1`` green;
        ``"curbs"``
            ``(curb_l, curb_r)``: the signed distances ``(c_l, c_r)`` to the nearest corner's
            curb lines divided by ``curb_scale`` and clipped to ``[-curb_clip, curb_clip]``.
    curb_scale : float, metres per unit of the curb features
    curb_clip : float

    Returns
    -------
    phi : (n, p) float array
    names : tuple of p str
    """
    feats = _features_tuple(features)
    check_instance("scene", scene, Scene)
    if not scene.map.corners:
        raise DataError(f"transition context needs a scene map with corners; scene "
                        f"{scene.scene_id!r} has none")
    check_number("curb_scale", curb_scale)
    check_number("curb_clip", curb_clip)
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    t = np.broadcast_to(np.asarray(t, dtype=np.float64), (xy.shape[0],))
    if not (np.all(np.isfinite(xy)) and np.all(np.isfinite(t))):
        raise DataError("xy and t must be finite")
    ci = scene.map.nearest_corner(xy) if xy.shape[0] else np.zeros(0, dtype=np.int64)
    cols = []
    for f in feats:
        if f == "signals":
            cols.append(2.0 * corner_signal_levels(scene, ci, t) - 1.0)
        else:  # "curbs"
            c = curb_distance_features(xy, scene) if xy.shape[0] else np.zeros((0, 2))
            cols.append(np.clip(c / curb_scale, -curb_clip, curb_clip))
    return np.concatenate(cols, axis=1), context_feature_names(feats)


def check_phi(phi: Any, feature_names: tuple[str, ...]) -> np.ndarray:
    """``phi`` as a finite ``(m, p)`` float array for the ``p`` features ``feature_names``
    (one context ``(p,)`` becomes ``(1, p)``)."""
    p = len(feature_names)
    phi = np.asarray(phi, dtype=np.float64)
    if phi.ndim == 1:
        phi = phi[None, :]
    if phi.ndim != 2 or phi.shape[1] != p:
        raise DataError(f"phi must have shape (m, {p}) for features {feature_names}, "
                        f"got {phi.shape}")
    if not np.all(np.isfinite(phi)):
        bad = np.argwhere(~np.isfinite(phi))[0]
        raise DataError(f"phi has a non-finite value {phi[tuple(bad)]} at "
                        f"{tuple(int(i) for i in bad)}")
    return phi
