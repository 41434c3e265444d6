"""Scoring of predictions: the metrics of one case and the records of a fitted model.

A *record* is a flat dict per (method, case): ``method``, ``fold``, ``case_id``,
``track_id``, ``stratum``, ``time_s`` (wall time of the prediction) and every key of
:func:`evaluate_case`. :mod:`bayes_casnsc.evaluation.tables` summarises records.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from ..scene.scene import Scene
from ..validation import check_instance
from . import metrics as M
from .protocols import Case

__all__ = ["METRIC_KEYS", "evaluate_case", "score_cases"]

#: The per-case scalar metrics that tables summarise (mean and bootstrap interval).
METRIC_KEYS = ("accuracy_pct", "mhd_m", "auc_m2", "time_s", "ade_m", "fde_m", "min_ade_m",
               "min_fde_m", "nll", "brier", "brier_min_fde_m")


def evaluate_case(pred, case: Case) -> dict[str, Any]:
    """Per-case metrics of a :class:`~bayes_casnsc.prediction.PredictionSet`.

    ``accuracy_pct``, ``mhd_m``, ``auc_m2``, ``ade_m`` / ``fde_m`` (of the most likely
    candidate) and ``min_ade_m`` / ``min_fde_m`` (best of the set); ``nll`` (per step, nats)
    of the true future under the predicted Gaussian mixture
    (:func:`~bayes_casnsc.evaluation.metrics.mixture_nll`, std floor 0.1 m), ``brier`` of
    the weights against the correct candidate
    (:func:`~bayes_casnsc.evaluation.metrics.correct_candidate`), ``brier_min_fde_m``, and
    the ``(weight, hit)`` pairs of every candidate (``calib``) that the ECE pools over cases.
    """
    fut = case.window.future.xy
    p0 = case.window.observed.xy[-1]
    ade, fde = M.most_likely_ade_fde(pred.paths, pred.weights, fut)
    mn_ade, mn_fde = M.min_ade_fde(pred.paths, pred.weights, fut)
    correct = int(M.correct_candidate(pred.paths, pred.weights, p0, fut))
    hits = M.candidate_hits(pred.weights, correct)
    return {
        "nll": float(M.mixture_nll(pred.paths, pred.std, pred.weights, fut)),
        "brier": float(M.brier_score(pred.weights, correct)),
        "brier_min_fde_m": float(M.brier_min_fde(pred.paths, pred.weights, fut)),
        "calib": [(float(w), bool(h)) for w, h in zip(pred.weights, hits)],
        "accuracy_pct": float(M.classification_accuracy(pred.paths, pred.weights, p0, fut)),
        "mhd_m": float(M.weighted_mhd(pred.paths, pred.weights, fut)),
        "auc_m2": float(M.prediction_auc(pred.paths, pred.std, pred.weights)),
        "ade_m": float(ade), "fde_m": float(fde),
        "min_ade_m": float(mn_ade), "min_fde_m": float(mn_fde),
    }


def score_cases(model, name: str, fold: int, cases: Sequence[Case], scene: Scene | None,
                on_prediction: Callable[[Case, Any], None] | None = None) -> list[dict]:
    """Predict every case with a fitted model: one record per case (metrics and time).

    ``on_prediction(case, prediction_set)``, optional, sees every prediction (for metrics
    that need more than the records, e.g. the synthetic ground-truth route gap).
    """
    check_instance("on_prediction", on_prediction, Callable, allow_none=True)
    records = []
    for c in cases:
        t1 = time.perf_counter()
        pred = model.predict(c.window.observed, scene, c.window.t_now)
        rec = {"method": name, "fold": fold, "case_id": c.case_id, "track_id": c.track_id,
               "stratum": c.stratum, "time_s": time.perf_counter() - t1}
        rec.update(evaluate_case(pred, c))
        records.append(rec)
        if on_prediction is not None:
            on_prediction(c, pred)
    return records
