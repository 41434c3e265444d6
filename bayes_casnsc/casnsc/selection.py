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
change their predictions only, so each speed predicts the held-out cases once (the inner
state's :class:`~.predictor.Predictor` with that :class:`~.state.RolloutRule`,
:func:`~.tempering.held_out_cases`), the observed spread is added to those predictions' std
(:func:`~.tempering.with_observed_spread`), and each ``(speed, spread)`` pair is tempered and
scored on them (with the prior mean each pair would choose, :func:`scores_from_cases`); no
model is fitted again. The pairs are labelled ``"speed/spread"``
(:attr:`~.state.RolloutRule.label`).

:class:`HeldOutSelector` owns all of it: the inner split, the inner models (one
:class:`~.stages.StageFitter` state per split and prior mean; the split's dictionary and
transition model shared), the joint choice and the tempering of the choice, returned as one
:class:`SelectionResult` with a ``cv_results``-style table.

The behaviours are not chosen this way: scoring them needs a behaviour categorical
cross-fitted inside the held-out tracks, which made a fit five times slower, and on every
data set measured the model without them has a much larger mixture NLL (the
``patterns only`` rows of ``experiments/README.md``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..evaluation import metrics as M
from ..scene.scene import Scene
from .priors import BAYES_ROLLOUT_SPEEDS, BAYES_SPEED_SPREADS
from .stages import StageFitter
from .state import RolloutRule
from .tempering import (
    HeldOutCase,
    Tempering,
    held_out_cases,
    inner_split,
    tempered_weights,
    tempering_from_cases,
    with_observed_spread,
)

__all__ = ["Selection", "SelectionResult", "HeldOutSelector", "scores_from_cases",
           "choose_option", "choose_prior_mean", "rollout_label", "ROLLOUT_SPEED_OPTIONS",
           "SPEED_SPREAD_OPTIONS"]

#: The rollout speeds ``rollout_speed="auto"`` chooses between, the paper's first (the same
#: rule as the prior mean's, on the same held-out cases).
ROLLOUT_SPEED_OPTIONS = BAYES_ROLLOUT_SPEEDS
#: The speed spreads ``speed_spread="auto"`` chooses between, the paper's (none) first.
SPEED_SPREAD_OPTIONS = BAYES_SPEED_SPREADS


@dataclass(frozen=True)
class Selection:
    """The chosen option and every option's held-out figures.

    Attributes
    ----------
    chosen : str
    scores : dict option -> ``{"accuracy_pct", "nll", "accuracy_se", "n_cases"}`` (means over
        the common cases; ``accuracy_se`` the paired standard error against the most
        accurate option); empty when nothing was scored
    """

    chosen: str
    scores: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SelectionResult:
    """What :class:`HeldOutSelector` chose, and on what.

    Attributes
    ----------
    prior_mean : str; rule : RolloutRule; tempering : Tempering (of the chosen pair)
    prior_scores : dict prior mean -> figures of the prior-mean choice under the chosen rule
        (:class:`Selection`; empty when nothing was chosen)
    rule_scores : dict ``"speed/spread"`` -> figures of the rule choice, each at the prior
        mean it would choose (empty when nothing was chosen)
    held_out : tuple of ``(Predictor, TrackSet)``, the inner models of the chosen prior mean
        predicting with the chosen rule, each with the tracks it did not see (empty when the
        training tracks are too few to hold any out); the estimator reads them for the
        behaviour labels and the novelty, and keeps none
    """

    prior_mean: str
    rule: RolloutRule
    tempering: Tempering = Tempering()
    prior_scores: dict = field(default_factory=dict)
    rule_scores: dict = field(default_factory=dict)
    held_out: tuple = ()

    @property
    def cv_results(self) -> dict[str, list]:
        """One table (columns of equal length, as scikit-learn's ``cv_results_``) of every
        option scored: ``stage`` (``"prior mean"`` or ``"rollout"``), ``option``,
        ``accuracy_pct``, ``nll``, ``accuracy_se``, ``n_cases`` and ``chosen``."""
        cols: dict[str, list] = {k: [] for k in ("stage", "option", "accuracy_pct", "nll",
                                                 "accuracy_se", "n_cases", "chosen")}
        for stage, scores, chosen in (("prior mean", self.prior_scores, self.prior_mean),
                                      ("rollout", self.rule_scores, self.rule.label)):
            for option, fig in scores.items():
                cols["stage"].append(stage)
                cols["option"].append(option)
                for k in ("accuracy_pct", "nll", "accuracy_se", "n_cases"):
                    cols[k].append(fig[k])
                cols["chosen"].append(option == chosen)
        return cols


@dataclass(frozen=True)
class HeldOutSelector:
    """The held-out choice of the prior mean, the rollout rule and the tempering.

    Each pair of :func:`~.tempering.inner_split` (``folds``, ``seed``) gets one dictionary
    stage and, per prior mean, one inner state (:meth:`~.stages.StageFitter.state` with the
    first rule; the Pyro transition model of the first prior mean shared with the others:
    it reads neither the GP patterns' targets nor their mean). Each ``(prior mean, rule)``
    predicts the held-out cases once, is tempered on them when ``tempered``
    (:func:`~.tempering.tempering_from_cases`) and scored (:func:`scores_from_cases`); the
    rule of the module docstring picks the prior mean per rule, then the rule.

    Attributes
    ----------
    fitter : StageFitter
    prior_means : tuple of str, the options, the default first
    rules : tuple of RolloutRule, the options, the default first
    tempered : bool, fit the tempering (else ``beta = s = 1``)
    folds : int, ``held_out_folds``; seed : int
    """

    fitter: StageFitter
    prior_means: tuple[str, ...]
    rules: tuple[RolloutRule, ...]
    tempered: bool
    folds: int = 1
    seed: int = 0

    def inner_models(self, tracks, scene: Scene | None, n_atoms: int) -> dict[str, list]:
        """``{prior mean: [(Predictor, val), ...]}`` over the inner split, each predicting
        with the first rule; empty lists when a split leaves too few tracks to fit on (fewer
        than ``n_atoms``, or 2)."""
        splits = inner_split(tracks, self.seed, self.folds)
        out: dict[str, list] = {p: [] for p in self.prior_means}
        if any(len(inner) < max(2, n_atoms) or not len(val) for inner, val in splits):
            return out
        for inner, val in splits:
            stage, shared = self.fitter.dictionary(inner, scene), None
            for prior in self.prior_means:
                state = self.fitter.state(stage, scene, prior, self.rules[0], shared=shared)
                out[prior].append((self.fitter.predictor(state), val))
                shared = state.prior.model
        return out

    def fit(self, tracks, scene: Scene | None, n_atoms: int) -> SelectionResult:
        """Fit the inner models on ``tracks`` and choose (see the class docstring)."""
        held = self.inner_models(tracks, scene, n_atoms)
        rules = self.rules

        def pairs(p: str, rule: RolloutRule) -> list:
            return [(m.with_rule(rule), val) for m, val in held[p]]

        predicted: dict = {}

        def cases(p: str, rule: RolloutRule) -> list[HeldOutCase]:
            if (p, rule) not in predicted:
                plain = RolloutRule(rule.speed, "none")
                if rule.spread == "observed" and plain in rules:
                    predicted[p, rule] = with_observed_spread(cases(p, plain))
                else:
                    predicted[p, rule] = held_out_cases(pairs(p, rule), scene)
            return predicted[p, rule]

        temperings = {(p, r): (tempering_from_cases(cases(p, r))
                               if self.tempered and held[p] else Tempering())
                      for p in self.prior_means for r in rules}
        scored: dict = {}

        def scores(p: str, rule: RolloutRule) -> dict:
            if (p, rule) not in scored:
                scored[p, rule] = scores_from_cases(cases(p, rule), temperings[p, rule])
            return scored[p, rule]

        can_score = all(held.values())
        priors = self.prior_means
        by_rule = {r: (choose_prior_mean(priors, [scores(p, r) for p in priors])
                       if len(priors) > 1 and can_score else Selection(priors[0]))
                   for r in rules}
        labels = [r.label for r in rules]
        choice = (choose_option(labels, [scores(by_rule[r].chosen, r) for r in rules])
                  if len(rules) > 1 and can_score else Selection(labels[0]))
        rule = rules[labels.index(choice.chosen)]
        prior = by_rule[rule].chosen
        return SelectionResult(prior, rule, temperings[prior, rule], by_rule[rule].scores,
                               choice.scores, tuple(pairs(prior, rule)))


def scores_from_cases(cases: Sequence[HeldOutCase], tempering: Tempering
                      ) -> dict[tuple, tuple[float, float]]:
    """Held-out accuracy and mixture NLL of the tempered inner models, per case, without
    predicting again: the tempered models' weights are ``softmax(beta ll + lp)`` of the
    untempered ones and their std the factor times the untempered std, so the cases that
    :func:`~.tempering.fit_tempering` predicted give the same figures.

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


def rollout_label(speed: str, spread: str) -> str:
    """The key of a ``(speed, spread)`` pair in ``CASNSC.speed_scores_``: ``"speed/spread"``
    (:attr:`~.state.RolloutRule.label`)."""
    return RolloutRule(speed, spread).label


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
    per_case : for each option, :func:`scores_from_cases` of its inner models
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


def cv_results(state) -> dict[str, list]:
    """Every option a fit's held-out selection scored, as one table: the columns of
    :attr:`SelectionResult.cv_results` (the prior mean and the rollout rule, by held-out
    accuracy and mixture NLL), then the tempering's grids (``"temperature"`` by mean Brier
    score, ``"std scale"`` by mean mixture NLL) and the behaviour categorical's context
    (``"behaviour context"``, by cross-fitted log score, :mod:`~bayes_casnsc.behaviours.
    selection`) and the intent correction (``"intent calibration"``, ``"none"`` and
    ``"fitted"`` by the intent log score and Brier score of the held-out windows it was
    fitted on, :mod:`~.intent_calibration`), with ``brier`` and ``log_score`` columns; a
    figure a stage does not score is NaN.

    Parameters
    ----------
    state : FittedState
    """
    nan = float("nan")
    table = state.selection.cv_results if state.selection is not None else {
        k: [] for k in ("stage", "option", "accuracy_pct", "nll", "accuracy_se", "n_cases",
                        "chosen")}
    table = {k: list(v) for k, v in table.items()}
    table["brier"] = [nan] * len(table["stage"])
    table["log_score"] = [nan] * len(table["stage"])
    t = state.tempering
    bm, ic = state.behaviour_model, state.intent_calibration
    rows = ([("temperature", str(k), {"brier": v}, k == t.temperature)
             for k, v in t.temperature_scores.items()]
            + [("std scale", str(k), {"nll": v}, k == t.std_scale)
               for k, v in t.std_scale_scores.items()]
            + ([("behaviour context", k, {"log_score": v["log_score"],
                                          "accuracy_se": v["se"], "n_cases": v["n_windows"]},
                 k == ("+".join(bm.context_) or "motion"))
                for k, v in bm.context_scores_.items()] if bm is not None else [])
            + ([("intent calibration", k, {"log_score": v["log_score"], "brier": v["brier"],
                                           "n_cases": v["n_windows"]},
                 k == ("none" if ic.is_identity else "fitted"))
                for k, v in ic.scores.items()] if ic is not None else []))
    for stage, option, figs, chosen in rows:
        table["stage"].append(stage)
        table["option"].append(option)
        for k in ("accuracy_pct", "nll", "accuracy_se", "n_cases", "brier", "log_score"):
            table[k].append(figs.get(k, nan))
        table["chosen"].append(bool(chosen))
    return table
