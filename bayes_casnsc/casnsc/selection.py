r"""B-CASNSC's GP prior mean chosen on held-out training tracks (``prior_mean="auto"``).

The constant-velocity prior mean helps where the motion patterns are thin (each a memorised
track: away from its data a pattern then keeps the pedestrian's own heading), and it can
hurt where the patterns are well supported: there the heading the patterns learned,
turns included, is worth more than the heading the pedestrian had. Which holds for a data
set is measured on its training tracks, not assumed. For each prior mean, the inner models
of :func:`~.tempering.inner_split` fitted with it (untempered, without behaviours) predict
the held-out cases (:func:`~.tempering.validation_cases`) with the tempering
:func:`~.tempering.fit_tempering` fits on the same pairs. Each case ``n`` gets the accuracy
:math:`a_{m,n}` (:func:`~bayes_casnsc.evaluation.metrics.classification_accuracy`) and the
mixture NLL :math:`\ell_{m,n}` (:func:`~bayes_casnsc.evaluation.metrics.mixture_nll`) under
prior mean ``m``. The rule is the one-standard-error rule (Hastie, Tibshirani & Friedman,
*The Elements of Statistical Learning*, 2nd ed., sec. 7.10) with the mixture NLL as the
second criterion:

.. math::

    m^\star_a = \arg\max_m \bar a_m, \qquad
    S = \{\, m : \bar a_{m^\star_a} - \bar a_m \le \mathrm{se}_n(a_{m^\star_a, n} - a_{m, n})
    \,\}, \qquad m^\star = \arg\min_{m \in S} \bar\ell_m,

with the standard error of the paired per-case differences, over the cases every prior mean
scored; ties go to the earlier option (the project's default first). Without held-out cases
the first option is kept.

``rollout_speed="auto"`` chooses the speed the pattern candidates are rolled out at
(:data:`ROLLOUT_SPEED_OPTIONS`) and ``speed_spread="auto"`` the speed error added to their
std (:data:`SPEED_SPREAD_OPTIONS`), jointly, by the same rule on the same inner models: both
change their predictions only, so each speed predicts the held-out cases once
(:func:`with_rollout`, :func:`~.tempering.held_out_cases`), the observed spread is added to
those predictions' std (:func:`~.tempering.with_observed_spread`), and each ``(speed,
spread)`` pair is tempered and scored on them (with the prior mean each pair would choose,
:func:`scores_from_cases`); no model is fitted again. The pairs are labelled
``"speed/spread"`` (:func:`rollout_label`).

The behaviours are not chosen this way: scoring them needs a behaviour categorical
cross-fitted inside the held-out tracks, which made a fit five times slower, and on every
data set measured their held-out NLL gain was large (``experiments/README.md``).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..evaluation import metrics as M
from ..scene.scene import Scene
from .tempering import HeldOutCase, Tempering, held_out_cases, tempered_weights

__all__ = ["Selection", "held_out_scores", "scores_from_cases", "choose_option",
           "choose_prior_mean", "with_rollout", "rollout_label", "ROLLOUT_SPEED_OPTIONS",
           "SPEED_SPREAD_OPTIONS"]

#: The rollout speeds ``rollout_speed="auto"`` chooses between, the paper's first (the same
#: rule as the prior mean's, on the same held-out cases).
ROLLOUT_SPEED_OPTIONS = ("mean", "chord")
#: The speed spreads ``speed_spread="auto"`` chooses between, the paper's (none) first.
SPEED_SPREAD_OPTIONS = ("none", "observed")


@dataclass(frozen=True)
class Selection:
    """The chosen prior mean and every option's held-out figures.

    Attributes
    ----------
    chosen : str
    scores : dict option -> ``{"accuracy_pct", "nll", "accuracy_se", "n_cases"}`` (means over
        the common cases; ``accuracy_se`` the paired standard error against the most
        accurate option); empty when nothing was scored
    """

    chosen: str
    scores: dict = field(default_factory=dict)


def held_out_scores(held_out: Sequence[tuple[object, object]], scene: Scene | None,
                    tempering: Tempering) -> dict[tuple, tuple[float, float]]:
    """Held-out accuracy and mixture NLL of the tempered inner models, per case.

    Parameters
    ----------
    held_out : ``(model, val)`` pairs of inner models (:func:`~.tempering.inner_split`),
        untempered and without behaviours
    scene : Scene or None
    tempering : the tempering fitted on ``held_out`` (:func:`~.tempering.fit_tempering`)

    Returns
    -------
    dict ``(track id, t_now) -> (accuracy %, NLL)``
    """
    tempered = []
    for model, val in held_out:
        m = copy.copy(model)  # shares the fitted state; only the tempering differs
        m.temperature_, m.std_scale_ = tempering.temperature, tempering.std_scale
        tempered.append((m, val))
    # their weights are softmax(beta ll + lp) of their own candidates and their std is
    # already scaled: read with beta and no further factor
    return scores_from_cases(held_out_cases(tempered, scene),
                             Tempering(tempering.temperature, std_scale=1.0))


def scores_from_cases(cases: Sequence[HeldOutCase], tempering: Tempering
                      ) -> dict[tuple, tuple[float, float]]:
    """:func:`held_out_scores` without predicting again: the tempered models' weights are
    ``softmax(beta ll + lp)`` of the untempered ones and their std the factor times the
    untempered std, so the cases that :func:`~.tempering.fit_tempering` predicted give the
    same figures (tested; not with ``marginalize_source``, whose source sets read ``beta``).

    Returns
    -------
    dict ``(track id, t_now) -> (accuracy %, NLL)``
    """
    out: dict[tuple, tuple[float, float]] = {}
    for c in cases:
        w = tempered_weights(c.ll, c.lp, tempering.temperature)
        out[c.key] = (float(M.classification_accuracy(c.paths, w, c.last, c.future)),
                      float(M.mixture_nll(c.paths, tempering.std_scale * c.std, w, c.future)))
    return out


def with_rollout(held_out: Sequence[tuple[object, object]], speed: str, spread: str) -> list:
    """``held_out`` with each inner model replaced by a shallow copy that rolls out at
    ``speed`` with the speed spread ``spread`` (the fitted state shared; only the two
    parameters and their fitted choices ``rollout_speed_``, ``speed_spread_`` differ).

    The inner models are fitted with the first option of each (``CASNSC._held_out``), so
    that they hold nothing out themselves."""
    out = []
    for model, val in held_out:
        model.__dict__.setdefault("_bank_cache", {})  # one bank for the model and its copies
        m = copy.copy(model)
        m.rollout_speed = m.rollout_speed_ = speed
        m.speed_spread = m.speed_spread_ = spread
        out.append((m, val))
    return out


def rollout_label(speed: str, spread: str) -> str:
    """The key of a ``(speed, spread)`` pair in ``CASNSC.speed_scores_``: ``"speed/spread"``."""
    return f"{speed}/{spread}"


def choose_prior_mean(options: Sequence[str],
                      per_case: Sequence[dict[tuple, tuple[float, float]]]) -> Selection:
    """:func:`choose_option` over prior means (the default first)."""
    return choose_option(options, per_case)


def choose_option(options: Sequence[str],
                  per_case: Sequence[dict[tuple, tuple[float, float]]]) -> Selection:
    """The one-standard-error rule of the module docstring over the cases every option
    scored (the first option when there are none).

    Parameters
    ----------
    options : the options (prior means, rollout speeds), the default first
    per_case : for each option, :func:`held_out_scores` of its inner models
    """
    common = set.intersection(*(set(p) for p in per_case)) if per_case else set()
    if not common:
        return Selection(options[0])
    keys = sorted(common, key=str)
    acc = np.array([[p[k][0] for k in keys] for p in per_case])  # (M, n)
    nll = np.array([[p[k][1] for k in keys] for p in per_case])  # (M, n)
    best = int(np.argmax(acc.mean(1)))
    diff = acc[best] - acc  # (M, n)
    se = diff.std(1, ddof=1) / np.sqrt(len(keys)) if len(keys) > 1 else np.zeros(len(acc))
    within = diff.mean(1) <= se + 1e-12
    chosen = min(np.flatnonzero(within), key=lambda m: (nll[m].mean(), m))
    scores = {opt: {"accuracy_pct": float(acc[m].mean()), "nll": float(nll[m].mean()),
                    "accuracy_se": float(se[m]), "n_cases": len(keys)}
              for m, opt in enumerate(options)}
    return Selection(options[int(chosen)], scores)
