"""Evaluation: metrics, protocols (test cases), scoring, cross-validation and result tables.

Layers, lowest first (each imports only the ones before it, and none imports the estimator
at module level):

:mod:`~bayes_casnsc.evaluation.metrics`
    Metrics of a predicted set of weighted candidate trajectories.
:mod:`~bayes_casnsc.evaluation.protocols`
    Test cases (``decision`` and ``sliding`` protocols, strata) and the K-fold split by track.
:mod:`~bayes_casnsc.evaluation.intent`
    Intent classes (straight, left, right, stop) of true and predicted futures, a set's
    intent probabilities and their scores (log score, Brier, ECE, reliability).
:mod:`~bayes_casnsc.evaluation.spatial`
    Calibration in space: highest-density-region coverage and the energy score of the
    predictive mixture.
:mod:`~bayes_casnsc.evaluation.scoring`
    Per-case metrics of a prediction and the records of a fitted model.
:mod:`~bayes_casnsc.evaluation.tables`
    Summaries of records (means, bootstrap intervals, ECE) and Markdown tables.
:mod:`~bayes_casnsc.evaluation.cross_validation`
    K-fold cross-validation and transfer between scenes, with callbacks.
"""

from . import metrics
from .cross_validation import (
    EvaluationResult,
    FitHook,
    FoldModels,
    PredictionHook,
    cross_validate,
    evaluate_transfer,
    leave_one_scene_out,
)
from .intent import (
    INTENTS,
    intent_brier,
    intent_class,
    intent_ece,
    intent_log_score,
    intent_probabilities,
    intent_reliability,
)
from .protocols import (
    PROTOCOLS,
    STOP_SPEED,
    STRATA,
    Case,
    case_stratum,
    cases_by_track,
    decision_cases,
    future_mean_speed,
    kfold_split,
    make_cases,
    sliding_cases,
)
from .scoring import METRIC_KEYS, evaluate_case, score_cases
from .spatial import energy_score, hdr_coverage
from .tables import (
    PAIRED_KEYS,
    method_records,
    paired_summary,
    pooled_ece,
    reliability_pairs,
    results_table,
    summarize_records,
    table_markdown,
)

__all__ = [
    "metrics",
    # protocols
    "Case", "PROTOCOLS", "STRATA", "STOP_SPEED", "case_stratum", "future_mean_speed",
    "decision_cases", "sliding_cases", "make_cases", "cases_by_track", "kfold_split",
    # intent
    "INTENTS", "intent_class", "intent_probabilities", "intent_log_score", "intent_brier",
    "intent_ece", "intent_reliability",
    # spatial
    "hdr_coverage", "energy_score",
    # scoring
    "METRIC_KEYS", "evaluate_case", "score_cases",
    # tables
    "PAIRED_KEYS", "paired_summary", "method_records", "pooled_ece", "summarize_records",
    "reliability_pairs", "results_table",
    "table_markdown",
    # cross-validation
    "FoldModels", "EvaluationResult", "cross_validate", "evaluate_transfer",
    "leave_one_scene_out", "FitHook",
    "PredictionHook",
]
