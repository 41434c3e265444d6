r"""Intent classes (``straight``, ``left``, ``right``, ``stop``) and the scores of intent
probabilities.

The rule (the one place it is written)
--------------------------------------
A future is classified from the observation before it and its own positions only. With
``o`` the observed positions (uniform step ``dt``), :math:`p_0 = o_{end}` the last observed
one and :math:`f_1, \dots, f_H` the future (:math:`f_0 = p_0`):

.. math::

    \bar v &= \frac{1}{H\,dt} \sum_{h=1}^{H} \lVert f_h - f_{h-1} \rVert
        \qquad \text{(path length over duration)} \\
    \alpha &= \operatorname{atan2}\bigl(c \times d,\ c \cdot d\bigr) \in (-180^\circ, 180^\circ],
        \qquad c = p_0 - o_{start},\quad d = f_H - p_0 \\
    \text{class} &= \begin{cases}
        \texttt{stop} & \bar v < 0.3 \text{ m/s} \ (\text{:data:`STOP\_SPEED`}) \\
        \texttt{left} & \alpha > 30^\circ \ (\text{:data:`TURN\_DEG`}) \\
        \texttt{right} & \alpha < -30^\circ \\
        \texttt{straight} & \text{otherwise.}
    \end{cases}

* **Speed.** Path length over duration, which with a uniform step is the same number as the
  mean of the step speeds :math:`\lVert f_h - f_{h-1}\rVert / dt` over the ``H`` steps; the
  first step starts at :math:`p_0`. It is the speed of
  :func:`~bayes_casnsc.evaluation.protocols.future_mean_speed` (the ``stopping`` stratum's).
* **Chords.** The observed chord :math:`c` is the whole observation's displacement by
  default (``chord_s=None``), as the strata read it, so that no method's own heading estimate
  (the constant-velocity model's last 0.5 s) is right on a class by construction; with
  ``chord_s`` it is the displacement over the last ``round(chord_s / dt)`` steps
  (:func:`~bayes_casnsc.kinematics.chord_velocity`). The future chord is :math:`d`.
* **Sign.** ``left`` is counter-clockwise in the scene's x-y frame (:math:`c \times d =
  c_x d_y - c_y d_x > 0`). A chord shorter than 1e-9 m gives :math:`\alpha = 0`
  (``straight``, unless ``stop``); an exact reversal (:math:`c \times d = 0`,
  :math:`c \cdot d < 0`) has :math:`\alpha = +180^\circ` (``left``).
* **Strata.** With the defaults, ``stop`` is exactly the ``stopping`` stratum of
  :func:`~bayes_casnsc.evaluation.protocols.case_stratum`, ``left`` or ``right`` the
  ``turning`` one and ``straight`` the ``straight`` one (the same thresholds, strict ``<``
  and ``>``).
* **Candidates.** A candidate's class is the same rule applied to its mean path
  (``paths[j]`` in place of ``f``, the same observation); a method's intent probabilities are
  its normalised weights summed per class (:func:`intent_probabilities`).

Scores (per case unless said; lower is better except the log score)
------------------------------------------------------------------
:func:`intent_log_score`
    :math:`\log \max(p_y, \text{floor})`, floor 1e-3: higher is better.
:func:`intent_brier`
    Multi-class Brier score :math:`\sum_k (p_k - [k = y])^2 \in [0, 2]`.
:func:`intent_ece`, :func:`intent_reliability`
    Top-class expected calibration error and reliability bins, pooled over cases (the
    bins of :func:`~bayes_casnsc.evaluation.metrics.calibration_bins`).

Inputs follow :mod:`bayes_casnsc.evaluation.metrics`: any leading case dimensions ``...``,
array-likes or torch tensors, float64 inside, and a ``ValueError`` subclass naming the
argument on bad input.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import DataError, ParameterError
from ..kinematics import chord_velocity
from ..validation import check_number
from .metrics import (
    _ZERO_NORM,
    CalibrationBins,
    _check_batch,
    _check_points,
    _normalised_weights,
    _scalar,
    _to_numpy,
    calibration_bins,
    expected_calibration_error,
)
from .protocols import STOP_SPEED

__all__ = ["INTENTS", "TURN_DEG", "INTENT_FLOOR", "intent_class", "intent_probabilities",
           "intent_log_score", "intent_brier", "intent_ece", "intent_reliability"]

#: The intent classes, in the order of the class indices and of the probability columns.
INTENTS = ("straight", "left", "right", "stop")

#: A future chord more than this many degrees from the observed chord is a turn
#: (the ``turning`` stratum's default ``turn_deg``).
TURN_DEG = 30.0

#: Probability floor of :func:`intent_log_score`: a set with no weight on the true class
#: scores ``log(1e-3)``.
INTENT_FLOOR = 1e-3

_STRAIGHT, _LEFT, _RIGHT, _STOP = range(4)

#: Tolerance of the check that probabilities sum to 1 (float32 inputs pass).
_SUM_TOL = 1e-5


def intent_class(observed_xy: Any, future_xy: Any, dt: float, *, chord_s: float | None = None,
                 turn_deg: float = TURN_DEG, stop_speed: float = STOP_SPEED) -> Any:
    r"""The intent class of a future (true or predicted) after an observation.

    The rule of the module docstring: ``stop`` when the future's mean speed (path length
    over ``H dt``, from the last observed position) is under ``stop_speed``, else ``left``
    / ``right`` when the signed angle from the observed chord to the future chord exceeds
    ``turn_deg`` (left = counter-clockwise), else ``straight``.

    Parameters
    ----------
    observed_xy : (..., n, 2) array-like
        Observed positions, uniform step ``dt``, ``n >= 2``.
    future_xy : (..., [J, ...], H, 2) array-like
        Future positions after the last observed one, ``H >= 1``: the true future ``(..., H,
        2)``, or candidates' mean paths ``(..., J, H, 2)`` (every dimension between the
        observation's leading ones and ``(H, 2)`` is a candidate dimension).
    dt : float
        Sampling step (s), > 0.
    chord_s : float or None, default None
        Length (s) of the observed chord: None for the whole observation (the strata's),
        else the last ``round(chord_s / dt)`` steps (at least one).
    turn_deg : float, default 30.0
        In ``[0, 180]``.
    stop_speed : float, default 0.3
        m/s, >= 0.

    Returns
    -------
    cls : int or (..., [J, ...]) int64 array
        Indices into :data:`INTENTS`.
    """
    obs = _to_numpy(observed_xy, "observed_xy")
    fut = _to_numpy(future_xy, "future_xy")
    _check_points(obs, "observed_xy", "..., n, 2")
    _check_points(fut, "future_xy", "..., H, 2")
    if obs.shape[-2] < 2:
        raise DataError(f"observed_xy needs at least 2 positions for a chord, got {obs.shape}")
    lead = obs.shape[:-2]
    if fut.ndim < obs.ndim or fut.shape[:len(lead)] != lead:
        raise DataError(f"future_xy has shape {fut.shape}, expected {lead} + ([J, ...], H, 2) "
                        f"to match observed_xy {obs.shape}")
    check_number("dt", dt)
    check_number("turn_deg", turn_deg, strict=False, hi=180.0)
    check_number("stop_speed", stop_speed, strict=False)
    if chord_s is None:
        n_last = obs.shape[-2]
    else:
        check_number("chord_s", chord_s)
        n_last = int(round(float(chord_s) / float(dt))) + 1
        if n_last < 2:
            raise ParameterError(f"chord_s = {chord_s!r} is under half a step (dt = {dt!r}); "
                                 "the chord needs at least one step")
    chord_len_s = (min(n_last, obs.shape[-2]) - 1) * float(dt)  # the chord's duration

    extra = (1,) * (fut.ndim - obs.ndim)  # candidate dimensions
    p0 = obs[..., -1, :].reshape(lead + extra + (1, 2))
    chord = chord_velocity(obs, float(dt), n_last).reshape(lead + extra + (2,))
    steps = np.diff(np.concatenate([np.broadcast_to(p0, fut.shape[:-2] + (1, 2)), fut], -2),
                    axis=-2)
    speed = np.linalg.norm(steps, axis=-1).sum(-1) / (fut.shape[-2] * float(dt))
    disp = fut[..., -1, :] - p0[..., 0, :]
    cross = chord[..., 0] * disp[..., 1] - chord[..., 1] * disp[..., 0]
    dot = np.sum(chord * disp, axis=-1)
    alpha = np.degrees(np.arctan2(cross + 0.0, dot))  # + 0.0: -0 cross -> +180 on a reversal
    short = ((np.linalg.norm(chord, axis=-1) * chord_len_s < _ZERO_NORM)
             | (np.linalg.norm(disp, axis=-1) < _ZERO_NORM))
    alpha = np.where(short, 0.0, alpha)
    cls = np.where(speed < stop_speed, _STOP,
                   np.where(alpha > turn_deg, _LEFT,
                            np.where(alpha < -turn_deg, _RIGHT, _STRAIGHT))).astype(np.int64)
    return int(cls) if cls.ndim == 0 else cls


def intent_probabilities(observed_xy: Any, paths: Any, weights: Any, dt: float,
                         **rule: Any) -> np.ndarray:
    r"""A predicted set's intent probabilities: its weights summed per candidate class.

    .. math::

        P(k) = \sum_{j} w_j\, [\mathrm{class}(\mathrm{paths}_j) = k],
        \qquad w_j = \mathrm{weights}_j / \textstyle\sum_i \mathrm{weights}_i ,

    with each candidate's mean path classified by :func:`intent_class` after the same
    observation. A weight of 0 marks a padded or absent candidate: it adds nothing (its
    coordinates must still be finite, as in :mod:`~bayes_casnsc.evaluation.metrics`). The
    result does not depend on the candidates' order nor on the weights' scale.

    Parameters
    ----------
    observed_xy : (..., n, 2) array-like
    paths : (..., J, H, 2) array-like
        Candidate mean paths after the last observed position.
    weights : (..., J) array-like
        Non-negative, positive sum per case (normalised here).
    dt : float
    **rule
        ``chord_s``, ``turn_deg``, ``stop_speed`` of :func:`intent_class`.

    Returns
    -------
    proba : (..., 4) float array
        Columns in the order of :data:`INTENTS`, each row summing to 1.
    """
    obs = _to_numpy(observed_xy, "observed_xy")
    p = _to_numpy(paths, "paths")
    w = _to_numpy(weights, "weights")
    _check_points(p, "paths", "..., J, H, 2")
    _check_batch(p, "paths", obs.shape[:-2] + p.shape[-3:],
                 f"observed_xy {obs.shape} as (..., J, H, 2)")
    _check_batch(w, "weights", p.shape[:-2], f"paths {p.shape} as (..., J)")
    w = _normalised_weights(w)
    cls = intent_class(obs, p, dt, **rule)  # (..., J)
    onehot = cls[..., None] == np.arange(len(INTENTS))  # (..., J, 4)
    # a class holding every candidate sums the normalised weights to 1 within rounding,
    # which can land a few ulps above it: clipped, so that the scores' [0, 1] check holds
    return np.clip(np.sum(w[..., None] * onehot, axis=-2), 0.0, 1.0)


def _check_proba(proba: Any) -> np.ndarray:
    """``proba : (..., 4)`` in [0, 1] with rows summing to 1 (within :data:`_SUM_TOL`)."""
    p = _to_numpy(proba, "proba")
    if p.ndim < 1 or p.shape[-1] != len(INTENTS):
        raise DataError(f"proba must have shape (..., {len(INTENTS)}) (columns {INTENTS}), "
                        f"got {p.shape}")
    if np.any((p < 0) | (p > 1)):
        bad = tuple(int(i) for i in np.argwhere((p < 0) | (p > 1))[0])
        raise DataError(f"proba must lie in [0, 1]; proba[{bad}] = {p[bad]!r}")
    total = p.sum(-1)
    if np.any(np.abs(total - 1.0) > _SUM_TOL):
        bad = tuple(int(i) for i in np.argwhere(np.abs(total - 1.0) > _SUM_TOL)[0])
        raise DataError(f"proba rows must sum to 1; case {bad} sums to {float(total[bad])!r}")
    return p


def _check_truth(truth: Any, batch: tuple) -> np.ndarray:
    """``truth : (...)`` class indices in [0, 4) or class names of :data:`INTENTS`."""
    t = np.asarray(truth)
    if t.dtype.kind in "US":
        names = np.asarray(INTENTS)
        unknown = ~np.isin(t, names)
        if unknown.any():
            bad = t[unknown].ravel()[0]
            raise DataError(f"truth must name one of {INTENTS}, got {bad!r}")
        t = np.argmax(t[..., None] == names, axis=-1)
    elif t.dtype.kind not in "iu" and not (
            t.dtype.kind == "f" and np.all(np.isfinite(t)) and np.all(t == np.round(t))):
        raise DataError(f"truth must hold class indices or names, got dtype {t.dtype}")
    t = t.astype(np.int64)
    if t.shape != batch:
        raise DataError(f"truth has shape {t.shape}, expected {batch} to match proba")
    if np.any((t < 0) | (t >= len(INTENTS))):
        bad = tuple(int(i) for i in np.argwhere((t < 0) | (t >= len(INTENTS)))[0])
        raise DataError(f"truth must be in [0, {len(INTENTS)}); truth[{bad}] = {int(t[bad])}")
    return t


def intent_log_score(proba: Any, truth: Any, floor: float = INTENT_FLOOR) -> Any:
    r"""Log score of intent probabilities: the floored log probability of the true class.

    .. math::

        \mathrm{LS} = \log \max\bigl(p_y,\ \text{floor}\bigr) \in [\log \text{floor},\ 0],

    each probability floored first (no renormalisation), so that a set with no weight on
    the truth scores :math:`\log 10^{-3} \approx -6.91` rather than :math:`-\infty`. Higher
    is better; average it over cases for ``intent_log_score``.

    Parameters
    ----------
    proba : (..., 4) array-like
        Probabilities in the order of :data:`INTENTS`, rows summing to 1.
    truth : (...) int or str array-like
        True class indices into :data:`INTENTS` (or the class names).
    floor : float, default 1e-3
        In ``(0, 1]``.

    Returns
    -------
    score : (...) float
    """
    p = _check_proba(proba)
    t = _check_truth(truth, p.shape[:-1])
    check_number("floor", floor, hi=1.0)
    p_true = np.take_along_axis(p, t[..., None], axis=-1)[..., 0]
    return _scalar(np.log(np.maximum(p_true, float(floor))))


def intent_brier(proba: Any, truth: Any) -> Any:
    r"""Multi-class Brier score of intent probabilities (Brier 1950).

    .. math::

        \mathrm{BS} = \sum_{k=1}^{4} \bigl(p_k - [k = y]\bigr)^2 \in [0, 2],

    0 with all the probability on the true class, 2 with all of it on one wrong class.
    Lower is better.

    Parameters
    ----------
    proba : (..., 4) array-like
    truth : (...) int or str array-like

    Returns
    -------
    brier : (...) float
    """
    p = _check_proba(proba)
    t = _check_truth(truth, p.shape[:-1])
    onehot = t[..., None] == np.arange(len(INTENTS))
    return _scalar(np.sum((p - onehot) ** 2, axis=-1))


def _top_class(proba: Any, truth: Any) -> tuple[np.ndarray, np.ndarray]:
    """Top-class (confidence, hit) pairs: ``max_k p_k`` and ``[argmax_k p_k = y]`` (first
    class on ties)."""
    p = _check_proba(proba)
    t = _check_truth(truth, p.shape[:-1])
    return np.clip(p.max(-1), 0.0, 1.0), np.argmax(p, axis=-1) == t


def intent_ece(proba: Any, truth: Any, n_bins: int = 10) -> float:
    r"""Top-class expected calibration error of intent probabilities, pooled over cases.

    Each case gives one pair: its top probability :math:`c = \max_k p_k` and whether that
    class is the true one (the first class on ties); the ECE of the pairs is
    :func:`~bayes_casnsc.evaluation.metrics.expected_calibration_error` (equal-width bins on
    [0, 1]),

    .. math::

        \mathrm{ECE} = \sum_{b:\ n_b > 0} \frac{n_b}{N}\,
        \bigl|\mathrm{acc}_b - \mathrm{conf}_b\bigr| .

    A method that always says one class with probability 1 has ECE = 1 - its accuracy.

    Parameters
    ----------
    proba : (..., 4) array-like
    truth : (...) int or str array-like
    n_bins : int, default 10

    Returns
    -------
    ece : float
    """
    return expected_calibration_error(*_top_class(proba, truth), n_bins)


def intent_reliability(proba: Any, truth: Any, n_bins: int = 10) -> CalibrationBins:
    """Reliability-diagram bins of the top-class pairs of :func:`intent_ece` (the same
    parameters).

    Returns
    -------
    CalibrationBins
        ``(confidence, accuracy, count)``, each ``(n_bins,)``, of
        :func:`~bayes_casnsc.evaluation.metrics.calibration_bins`; edges
        ``numpy.linspace(0, 1, n_bins + 1)``.
    """
    return calibration_bins(*_top_class(proba, truth), n_bins)
