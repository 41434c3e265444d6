"""Training data of the GP motion patterns, from a segmentation (Habibi et al., Sec. III-B).

A run of atom ``i`` gives the samples of the unitary pattern ``(i, i)``; a run of ``i``
followed by a run of ``j`` gives the samples of both runs to the transition pattern
``(i, j)``. Only moving samples (speed at least ``min_speed``) carry a heading and enter.

With the constant-velocity prior mean (``heading_prior=True``) the targets are the residuals
``u_t - R_t h_t`` from the heading ``h_t`` a prediction made at sample ``t`` would start
from (:func:`~bayes_casnsc.kinematics.causal_heading`), in the same velocity frame ``R_t``:
the GP then models how a pattern departs from keeping on, and reverts to keeping on (zero
residual) away from its data.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..dictionary.segmentation import runs
from ..features import FeatureSet, to_velocity_frame
from ..kinematics import causal_heading, unit_velocity
from ..scene.scene import Scene

__all__ = ["pattern_data", "velocity_targets"]


def velocity_targets(xy: np.ndarray, u: np.ndarray, R: np.ndarray | None,
                     heading_prior: bool) -> np.ndarray:
    """The GP targets of a track's samples: unit velocities in the velocity frame, or with
    ``heading_prior`` their residuals ``R_t (u_t - h_t)`` from the causal heading ``h_t``.

    The one implementation of the rule, for the training data, the observations and the
    references.

    Parameters
    ----------
    xy, u : (..., T, 2) positions and unit velocities of uniformly sampled tracks
    R : (N, 2, 2) velocity frames of the ``N = prod(...) T`` samples, or None (world frame)
    heading_prior : subtract the causal heading

    Returns
    -------
    (N, 2) array
    """
    U = to_velocity_frame(R, np.asarray(u).reshape(-1, 2))
    if heading_prior:
        U = U - to_velocity_frame(R, causal_heading(xy).reshape(-1, 2))
    return U


def pattern_data(tracks: Sequence, labels: Sequence[np.ndarray], feature_set: FeatureSet,
                 scene: Scene | None, dt: float, min_speed: float, heading_prior: bool = False
                 ) -> dict[tuple[int, int], tuple[np.ndarray, np.ndarray]]:
    """Training samples ``(X (n, d), U (n, 2))`` per pattern key ``(i, j)``.

    Parameters
    ----------
    tracks : sequence of Track, uniformly sampled at ``dt``
    labels : the atom label of every sample of each track, ``(T_i,)`` each
    feature_set : the GP input features ``X`` and the velocity frames of ``U``
    scene : Scene or None (feature sets that need none)
    dt : sampling step (s); min_speed : m/s
    heading_prior : targets are residuals from the causal heading (see the module docstring)

    Returns
    -------
    dict ``(i, j) -> (X, U)``, ``U`` the unit velocities (or their residuals) in the feature
    set's velocity frame
    """
    data: dict[tuple[int, int], list[tuple[np.ndarray, np.ndarray]]] = {}
    for tr, lab in zip(tracks, labels):
        u, _, moving = unit_velocity(tr.xy, dt, min_speed)
        u = velocity_targets(tr.xy, u, feature_set.rotations(tr.xy, scene), heading_prior)
        X = feature_set(tr.xy, tr.t, scene)  # (T, d)
        rs = runs(lab)
        for r, (atom, a, b) in enumerate(rs):
            m = moving[a:b]
            data.setdefault((atom, atom), []).append((X[a:b][m], u[a:b][m]))
            if r + 1 < len(rs):
                nxt, _, c = rs[r + 1]
                m2 = moving[a:c]
                data.setdefault((atom, nxt), []).append((X[a:c][m2], u[a:c][m2]))
    return {k: (np.concatenate([x for x, _ in v]), np.concatenate([y for _, y in v]))
            for k, v in data.items()}
