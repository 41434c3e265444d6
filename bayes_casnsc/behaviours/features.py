"""Features of an observation window that condition the behaviour categorical.

Kinematic features (:data:`KINEMATIC_FEATURES`, no scene needed), from the observed
positions ``o_1..o_n`` (uniform step ``dt``) and the chords ``c_first = o_m - o_1`` and
``c_last = o_n - o_{n-m+1}`` over ``m`` samples (0.5 s at 10 Hz):

``speed``
    ``|c_last| / ((m - 1) dt)``, the constant-velocity model's speed (m/s);
``accel``
    ``(|c_last| - |c_first|) / ((m - 1) dt (t_n - t_m))``: the change of chord speed over the
    observation (m/s^2; negative when slowing down);
``turn``
    the angle between ``c_first`` and ``c_last`` (radians, in ``[0, pi]``; 0 when either
    chord is shorter than 1 cm);
``turn_signed`` (with ``signed=True``, for the turn behaviours)
    the same angle with its sense, positive counter-clockwise (left), in ``(-pi, pi]``.

With a scene, the transition context groups (:func:`~bayes_casnsc.transitions.
transition_context`: the nearest corner's signal levels and curb distances) at the last
observed position and ``t_now`` follow.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..kinematics import START_SAMPLES, chord_velocity
from ..scene.scene import Scene
from ..transitions import context_feature_names, transition_context

__all__ = ["KINEMATIC_FEATURES", "window_features", "feature_names"]

KINEMATIC_FEATURES = ("speed", "accel", "turn")
#: The signed turn (``signed=True``), after the kinematic features.
SIGNED_TURN = "turn_signed"

_MIN_CHORD = 0.01


def feature_names(context: Sequence[str] = (), signed: bool = False) -> tuple[str, ...]:
    """The column names of :func:`window_features` with the context groups ``context`` (the
    signed turn when ``signed``)."""
    return (KINEMATIC_FEATURES + ((SIGNED_TURN,) if signed else ())
            + (context_feature_names(context) if context else ()))


def window_features(xy: np.ndarray, t_now: np.ndarray, dt: float, scene: Scene | None = None,
                    context: Sequence[str] = (), signed: bool = False) -> np.ndarray:
    """The features of ``P`` observation windows.

    Parameters
    ----------
    xy : (P, n, 2) observed positions, uniform step ``dt``, ``n >= 2``
    t_now : (P,) prediction times (the signals are read then)
    dt : float
    scene : Scene, needed when ``context`` names groups
    context : transition context groups (``("signals", "curbs")``), or ``()``
    signed : bool, add ``turn_signed``

    Returns
    -------
    (P, p) float array, columns :func:`feature_names` ``(context, signed)``
    """
    xy = np.asarray(xy, dtype=np.float64)
    n = xy.shape[1]
    m = min(n, START_SAMPLES)
    v_last = chord_velocity(xy, dt, m)  # (P, 2)
    v_first = chord_velocity(xy[:, :m], dt, m)  # (P, 2)
    s_last = np.linalg.norm(v_last, axis=-1)
    s_first = np.linalg.norm(v_first, axis=-1)
    span = max((n - m) * dt, dt)
    accel = (s_last - s_first) / span
    ok = (s_last * (m - 1) * dt > _MIN_CHORD) & (s_first * (m - 1) * dt > _MIN_CHORD)
    cos = np.sum(v_last * v_first, -1) / np.maximum(s_last * s_first, 1e-12)
    turn = np.where(ok, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)
    cols = [np.stack([s_last, accel, turn], axis=1)]
    if signed:
        cross = v_first[:, 0] * v_last[:, 1] - v_first[:, 1] * v_last[:, 0]
        cols.append(np.where(ok, np.sign(cross) * turn, 0.0)[:, None])
    if context:
        phi, _ = transition_context(xy[:, -1], np.asarray(t_now, dtype=np.float64), scene,
                                    tuple(context))
        cols.append(phi)
    return np.concatenate(cols, axis=1)
