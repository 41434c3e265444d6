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

With the motion patterns' scores (:data:`PATTERN_FEATURES`, given by the predictor: how well
and how near its patterns explain the window, :mod:`bayes_casnsc.casnsc.novelty`) last:

``pattern_ll``
    the best unitary pattern's log likelihood per observed sample (floored at
    :data:`MIN_PATTERN_LL`);
``pattern_support``
    how close the window ends to that pattern's data, in ``[-1, 0]`` (0: on it).

With the patterns' agreement (:data:`AGREEMENT_FEATURE`, given by the predictor) last:

``pattern_agreement``
    the share of the pattern candidates' weight whose end point lies within 40 degrees of
    keeping on (seen from the last observed position; :func:`pattern_agreement`): near 1
    where the patterns walk on, lower where they turn. It tells the categorical what the
    patterns' transition model and GP likelihood expect, which the window's motion and the
    corner's context do not: entering a corner, a pedestrian who will turn looks like one who
    will walk on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..kinematics import START_SAMPLES, chord_velocity
from ..scene.scene import Scene
from ..transitions import context_feature_names, transition_context

__all__ = ["KINEMATIC_FEATURES", "PATTERN_FEATURES", "AGREEMENT_FEATURE", "MIN_PATTERN_LL",
           "window_features", "feature_names", "pattern_agreement", "AGREEMENT_ANGLE_DEG"]

KINEMATIC_FEATURES = ("speed", "accel", "turn")
#: The signed turn (``signed=True``), after the kinematic features.
SIGNED_TURN = "turn_signed"
#: The motion patterns' scores of a window (columns after the context).
PATTERN_FEATURES = ("pattern_ll", "pattern_support")
#: Floor of ``pattern_ll`` (a window no pattern scores has ``-inf``).
MIN_PATTERN_LL = -20.0
#: The patterns' agreement with keeping on (the last column, when given).
AGREEMENT_FEATURE = "pattern_agreement"
#: The angle within which a pattern candidate agrees with keeping on: the accuracy's 40 deg.
AGREEMENT_ANGLE_DEG = 40.0

_MIN_CHORD = 0.01


def feature_names(context: Sequence[str] = (), patterns: bool = False,
                  signed: bool = False, agreement: bool = False) -> tuple[str, ...]:
    """The column names of :func:`window_features` with the context groups ``context`` (the
    patterns' scores when ``patterns``, the signed turn when ``signed``, the patterns'
    agreement when ``agreement``)."""
    return (KINEMATIC_FEATURES + ((SIGNED_TURN,) if signed else ())
            + (context_feature_names(context) if context else ())
            + (PATTERN_FEATURES if patterns else ())
            + ((AGREEMENT_FEATURE,) if agreement else ()))


def pattern_agreement(xy: np.ndarray, ends: np.ndarray, weights: np.ndarray, dt: float,
                      max_angle_deg: float = AGREEMENT_ANGLE_DEG) -> np.ndarray:
    r"""The share of the pattern candidates' weight that agrees with keeping on:

    .. math:: a = \frac{\sum_j w_j\, [\angle(e_j - p_0, v) < \theta]}{\sum_j w_j}

    with ``p_0`` the last observed position, ``v`` the constant-velocity model's velocity
    (:func:`~bayes_casnsc.kinematics.chord_velocity`) and ``theta`` = ``max_angle_deg``;
    ``1`` where there is nothing to compare (no pattern weight, or no motion to keep).

    Parameters
    ----------
    xy : (P, n, 2) observed positions, uniform step ``dt``
    ends : (P, J, 2) the pattern candidates' end points (padding anywhere)
    weights : (P, J) their weights (``0`` for padding; need not sum to 1)

    Returns
    -------
    (P,) array in ``[0, 1]``
    """
    xy = np.asarray(xy, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    v = chord_velocity(xy, dt)  # (P, 2)
    d = np.asarray(ends, dtype=np.float64) - xy[:, -1, None, :]  # (P, J, 2)
    nv, nd = np.linalg.norm(v, axis=-1), np.linalg.norm(d, axis=-1)  # (P,), (P, J)
    cos = np.einsum("pjk,pk->pj", d, v) / np.maximum(nd * nv[:, None], 1e-12)
    agree = (nd > 1e-9) & (cos > np.cos(np.radians(max_angle_deg)))
    total = w.sum(1)
    share = (w * agree).sum(1) / np.maximum(total, 1e-300)
    return np.where((total > 0) & (nv > 1e-9), np.clip(share, 0.0, 1.0), 1.0)


def window_features(xy: np.ndarray, t_now: np.ndarray, dt: float, scene: Scene | None = None,
                    context: Sequence[str] = (), pattern_scores: np.ndarray | None = None,
                    signed: bool = False, agreement: np.ndarray | None = None) -> np.ndarray:
    """The features of ``P`` observation windows.

    Parameters
    ----------
    xy : (P, n, 2) observed positions, uniform step ``dt``, ``n >= 2``
    t_now : (P,) prediction times (the signals are read then)
    dt : float
    scene : Scene, needed when ``context`` names groups
    context : transition context groups (``("signals", "curbs")``), or ``()``
    pattern_scores : (P, 2) array of ``(pattern_ll, pattern_support)``, or None
    signed : bool, add ``turn_signed``
    agreement : (P,) array of :func:`pattern_agreement`, or None

    Returns
    -------
    (P, p) float array, columns :func:`feature_names` ``(context, pattern_scores is not
    None, signed, agreement is not None)``
    """
    xy = np.asarray(xy, dtype=np.float64)
    P, n = xy.shape[:2]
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
    if pattern_scores is not None:
        sc = np.asarray(pattern_scores, dtype=np.float64).reshape(P, len(PATTERN_FEATURES))
        ll = np.nan_to_num(sc[:, 0], nan=MIN_PATTERN_LL, neginf=MIN_PATTERN_LL)
        cols.append(np.stack([np.maximum(ll, MIN_PATTERN_LL), sc[:, 1]], axis=1))
    if agreement is not None:
        cols.append(np.asarray(agreement, dtype=np.float64).reshape(P, 1))
    return np.concatenate(cols, axis=1)
