r"""The intent recalibration of a prediction set, fitted on held-out training windows.

A set's intent probabilities are its weights summed per class of its candidates' mean paths
(:func:`~bayes_casnsc.evaluation.intent.intent_probabilities`: ``straight``, ``left``,
``right``, ``stop``). The correction maps a set's class probabilities ``p`` to

.. math::

    q_k = \frac{m_k \exp(a \log p_k + b_k)}{\sum_l m_l \exp(a \log p_l + b_l)},
    \qquad m_k = [p_k > 0], \quad b_{\texttt{straight}} = 0,

a temperature ``1 / a`` on the class log probabilities and an offset per class: vector
scaling (Guo, Pleiss, Sun & Weinberger, "On calibration of modern neural networks", ICML
2017, sec. 4.2) on the classes a set holds. Each candidate ``j`` of class ``c_j`` has its
weight scaled by :math:`q_{c_j} / p_{c_j}`, so within a class the candidates keep their
relative weights, the set's intent probabilities become ``q``, and a class with no candidate
gains none: the probabilities a user reads off the set stay those of its candidates.

The parameters are the maximum a posteriori of the held-out windows' likelihood
:math:`\sum_n \log q_{n, y_n}` (``y_n`` the true class of
:func:`~bayes_casnsc.evaluation.intent.intent_class`; a window whose true class has no
candidate adds a constant and is left out) under the priors :math:`\log a \sim N(0, 1)` and
:math:`b_k \sim N(0, 2^2)` (:data:`LOG_SLOPE_SD`, :data:`BIAS_SD`), which keep the
identity where the windows say little. The windows are the estimator's held-out training
windows, each predicted by models that did not see its track
(:func:`~.heldout.held_out_intent`); the test folds are never read.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.optimize import minimize

from ..evaluation.intent import INTENTS, intent_brier, intent_ece, intent_log_score
from ..exceptions import DataError

__all__ = ["IntentCalibration", "fit_intent_calibration", "candidate_ratio", "LOG_SLOPE_SD", "BIAS_SD",
           "MIN_WINDOWS"]

#: Prior standard deviation of ``log a``.
LOG_SLOPE_SD = 1.0
#: Prior standard deviation of each class offset ``b_k``.
BIAS_SD = 2.0
#: Fewer held-out windows than this fit no correction (the identity is kept).
MIN_WINDOWS = 20


def _log_present(p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``log p`` where ``p > 0`` (0 elsewhere) and the presence mask ``m = [p > 0]``."""
    present = p > 0
    return torch.log(torch.where(present, p, torch.ones_like(p))), present


def _calibrated(logp: torch.Tensor, present: torch.Tensor, slope, bias) -> torch.Tensor:
    """``q (..., 4)`` of the module docstring from ``log p`` and the presence mask."""
    eta = torch.where(present, slope * logp + bias, torch.full_like(logp, -torch.inf))
    return torch.softmax(eta, -1)


@dataclass(frozen=True)
class IntentCalibration:
    """The fitted correction ``(a, b)`` and the held-out figures before and after it.

    Attributes
    ----------
    slope : float, ``a`` (1: no temperature)
    bias : tuple of 4 floats, ``b_k`` in the order of
        :data:`~bayes_casnsc.evaluation.intent.INTENTS` (``b_straight = 0``)
    scores : dict ``"none"`` / ``"fitted"`` -> ``{"log_score", "brier", "ece", "n_windows"}``
        of the held-out windows without and with the correction (the windows it was fitted
        on: an in-sample figure of four parameters); empty when nothing was fitted
    """

    slope: float = 1.0
    bias: tuple = (0.0, 0.0, 0.0, 0.0)
    scores: dict = field(default_factory=dict)

    @property
    def is_identity(self) -> bool:
        """Whether the correction leaves every set as it is."""
        return self.slope == 1.0 and all(b == 0.0 for b in self.bias)

    def class_proba(self, proba) -> np.ndarray:
        """``q (..., 4)`` of class probabilities ``proba (..., 4)`` (rows summing to 1)."""
        p = torch.as_tensor(np.asarray(proba, dtype=np.float64))
        return _calibrated(*_log_present(p), self.slope,
                           torch.tensor(self.bias, dtype=torch.float64)).numpy()

    def to_state(self) -> dict:
        return {"slope": self.slope, "bias": list(self.bias),
                "scores": {k: dict(v) for k, v in self.scores.items()}}

    @classmethod
    def from_state(cls, state: Mapping) -> IntentCalibration:
        return cls(float(state["slope"]), tuple(float(b) for b in state["bias"]),
                   {str(k): dict(v) for k, v in state.get("scores", {}).items()})


def candidate_ratio(weights: torch.Tensor, classes: torch.Tensor,
                    calibration: IntentCalibration) -> torch.Tensor:
    r"""Each candidate's factor :math:`q_{c_j} / p_{c_j}` (the new weights are
    ``weights * ratio``, rows summing to 1).

    Parameters
    ----------
    weights : (P, J) tensor, each row normalised (0 on padding)
    classes : (P, J) long tensor, each candidate's class index into
        :data:`~bayes_casnsc.evaluation.intent.INTENTS`
    calibration : IntentCalibration

    Returns
    -------
    (P, J) tensor (0 for a candidate whose class has no weight)
    """
    onehot = torch.nn.functional.one_hot(classes, len(INTENTS)).to(weights.dtype)  # (P, J, 4)
    p = torch.einsum("pj,pjk->pk", weights, onehot)  # (P, 4)
    logp, present = _log_present(p)
    q = _calibrated(logp, present, calibration.slope,
                    torch.tensor(calibration.bias, dtype=weights.dtype, device=weights.device))
    ratio = torch.where(present, q * torch.exp(-logp), torch.zeros_like(p))  # (P, 4)
    return torch.gather(ratio, 1, classes)


def _figures(proba: np.ndarray, truth: np.ndarray) -> dict:
    return {"log_score": float(np.mean(intent_log_score(proba, truth))),
            "brier": float(np.mean(intent_brier(proba, truth))),
            "ece": float(intent_ece(proba, truth)), "n_windows": int(len(truth))}


def fit_intent_calibration(proba, truth) -> IntentCalibration:
    """The maximum a posteriori correction of the module docstring.

    Parameters
    ----------
    proba : (N, 4) array, the held-out sets' class probabilities (rows summing to 1)
    truth : (N,) int array, the true classes

    Returns
    -------
    IntentCalibration (the identity, with no scores, below :data:`MIN_WINDOWS` windows)
    """
    p = np.asarray(proba, dtype=np.float64)
    y = np.asarray(truth, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != len(INTENTS) or y.shape != (len(p),):
        raise DataError(f"proba (N, {len(INTENTS)}) and truth (N,) expected, got {p.shape} "
                        f"and {y.shape}")
    if len(p) < MIN_WINDOWS:
        return IntentCalibration()
    P = torch.as_tensor(p)
    logp, present = _log_present(P)
    use = present[torch.arange(len(y)), torch.as_tensor(y)]
    logp, present, Y = logp[use], present[use], torch.as_tensor(y)[use]

    def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
        t = torch.tensor(theta, dtype=torch.float64, requires_grad=True)
        bias = torch.cat([torch.zeros(1, dtype=torch.float64), t[1:]])
        q = _calibrated(logp, present, torch.exp(t[0]), bias)
        nll = -torch.log(q[torch.arange(len(Y)), Y]).sum()
        prior = 0.5 * (t[0] / LOG_SLOPE_SD) ** 2 + 0.5 * (t[1:] ** 2).sum() / BIAS_SD ** 2
        loss = nll + prior
        loss.backward()
        return float(loss.detach()), t.grad.numpy().copy()

    res = minimize(objective, np.zeros(len(INTENTS)), jac=True, method="L-BFGS-B")
    theta = res.x
    cal = IntentCalibration(float(np.exp(theta[0])), (0.0,) + tuple(float(b) for b in theta[1:]))
    return IntentCalibration(cal.slope, cal.bias, {"none": _figures(p, y),
                                                   "fitted": _figures(cal.class_proba(p), y)})
