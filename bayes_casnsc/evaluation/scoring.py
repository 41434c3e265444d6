"""Scoring of predictions: the metrics of one case and the records of a fitted model.

A *record* is a flat dict per (method, case): ``method``, ``fold``, ``case_id``,
``track_id``, ``stratum``, ``time_s`` (wall time of the prediction) and every key of
:func:`evaluate_case`. :mod:`bayes_casnsc.evaluation.tables` summarises records.

Besides the paper's metrics a record scores the set's intent (:mod:`.intent`: the weights
summed per class of the candidates' mean paths against the true future's class) and its
calibration in space (:mod:`.spatial`): whether the true position lies in the mixture's 50,
80 and 95 % highest-density regions at the steps of :data:`COVERAGE_STEPS_S` (the last is the
5 s step of ``coverage_80`` and ``coverage_95``), and the energy score of the mixture averaged
over the same steps, both from :data:`SPATIAL_SAMPLES` draws of the mixture with seed 0 (the
same draws for every method and case).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..scene.scene import Scene
from ..validation import check_instance
from . import metrics as M
from .intent import intent_brier, intent_class, intent_log_score, intent_probabilities
from .protocols import Case
from .spatial import energy_score, hdr_coverage

__all__ = ["METRIC_KEYS", "INTENT_KEYS", "SPATIAL_KEYS", "COVERAGE_LEVELS", "COVERAGE_STEPS_S",
           "SPATIAL_SAMPLES", "evaluate_case", "score_cases"]

#: The per-case scalar metrics of the intent and of the calibration in space.
INTENT_KEYS = ("intent_log_score", "intent_brier")
SPATIAL_KEYS = ("coverage_50", "coverage_80", "coverage_95", "energy_score")
#: The per-case scalar metrics that tables summarise (mean and bootstrap interval).
METRIC_KEYS = (("accuracy_pct", "mhd_m", "auc_m2", "time_s", "ade_m", "fde_m", "min_ade_m",
               "min_fde_m", "nll", "brier", "brier_min_fde_m", "brier_merged") + INTENT_KEYS
               + SPATIAL_KEYS)
#: The highest-density regions whose coverage is scored.
COVERAGE_LEVELS = (0.5, 0.8, 0.95)
#: The steps (seconds after ``t_now``) of the coverage curve and the energy score; the last
#: is the horizon's end.
COVERAGE_STEPS_S = (1.0, 2.0, 3.0, 4.0, 5.0)
#: Draws of the predictive mixture for the coverage and the energy score.
SPATIAL_SAMPLES = 1000


#: Cases scored together by :func:`calibration_keys` (bounds the draws' memory).
_CHUNK = 64


def _padded_sets(preds: Sequence[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``paths (N, J, H, 2)``, ``std (N, J, H)`` and ``weights (N, J)`` of sets of ``J_i``
    candidates, padded to the largest ``J`` with weight 0 (a padded slot repeats the set's
    first candidate, so that it stays finite)."""
    J = max(len(p.weights) for p in preds)
    idx = [np.r_[np.arange(len(p.weights)), np.zeros(J - len(p.weights), dtype=int)]
           for p in preds]
    paths = np.stack([p.paths[i] for p, i in zip(preds, idx)])
    std = np.stack([p.std[i] for p, i in zip(preds, idx)])
    w = np.stack([np.r_[p.weights, np.zeros(J - len(p.weights))] for p in preds])
    return paths, std, w


def calibration_keys(preds: Sequence[Any], cases: Sequence[Case]) -> list[dict[str, Any]]:
    """The intent and spatial keys of ``N`` sets and their cases, scored in batches.

    Intent: the set's class probabilities (the weights summed per class of its candidates'
    mean paths, :func:`~.intent.intent_probabilities`; or the set's own ``info["intent"]``
    where its candidates do not carry the classes, as the ``Base rates`` reference), the true
    class (:func:`~.intent.intent_class`), ``intent_log_score``, ``intent_brier`` and the
    top class's ``(probability, hit)`` pair ``intent_calib``. Space: ``coverage_50``,
    ``coverage_80``, ``coverage_95`` at the last step of :data:`COVERAGE_STEPS_S`,
    ``coverage_curve`` (the steps' times and the coverage of each level) and
    ``energy_score`` (averaged over the same steps), from :data:`SPATIAL_SAMPLES` draws of
    each mixture with seed 0 (:mod:`.spatial`). A case's keys do not depend on the batch.
    """
    out: list[dict[str, Any]] = []
    for a in range(0, len(preds), _CHUNK):
        out += _calibration_chunk(preds[a:a + _CHUNK], cases[a:a + _CHUNK])
    return out


def _calibration_chunk(preds: Sequence[Any], cases: Sequence[Case]) -> list[dict[str, Any]]:
    t = preds[0].t
    if any(len(p.t) != len(t) for p in preds):
        raise ValueError("calibration_keys scores sets of one horizon; got several")
    dt = float(t[0])
    obs = np.stack([c.window.observed.xy for c in cases])  # (N, n, 2)
    fut = np.stack([c.window.future.xy for c in cases])  # (N, H, 2)
    paths, std, w = _padded_sets(preds)
    truth = intent_class(obs, fut, dt)  # (N,)
    proba = intent_probabilities(obs, paths, w, dt)  # (N, 4)
    for i, p in enumerate(preds):
        if p.info.get("intent") is not None:
            proba[i] = np.asarray(p.info["intent"], dtype=np.float64)
    log_score, brier = intent_log_score(proba, truth), intent_brier(proba, truth)
    steps = [h for h in (int(round(s_ / dt)) - 1 for s_ in COVERAGE_STEPS_S) if 0 <= h < len(t)]
    steps = steps or [len(t) - 1]
    cov = hdr_coverage(paths, std, w, fut, COVERAGE_LEVELS, n_samples=SPATIAL_SAMPLES, seed=0,
                       steps=steps)  # (N, L, S)
    es = energy_score(paths[:, :, steps], std[:, :, steps], w, fut[:, steps],
                      n_samples=SPATIAL_SAMPLES, seed=0)  # (N,)
    names = [f"{int(round(100 * lv))}" for lv in COVERAGE_LEVELS]
    rows = []
    for i in range(len(preds)):
        top = int(np.argmax(proba[i]))
        rows.append({"intent_true": int(truth[i]), "intent_proba": proba[i].tolist(),
                     "intent_log_score": float(log_score[i]), "intent_brier": float(brier[i]),
                     "intent_calib": [(float(proba[i, top]), top == int(truth[i]))],
                     **{f"coverage_{n}": float(cov[i, j, -1]) for j, n in enumerate(names)},
                     "coverage_curve": {"t_s": [float(t[h]) for h in steps],
                                        **{n: cov[i, j].astype(float).tolist()
                                           for j, n in enumerate(names)}},
                     "energy_score": float(es[i])})
    return rows


def evaluate_case(pred, case: Case) -> dict[str, Any]:
    """Per-case metrics of a :class:`~bayes_casnsc.prediction.PredictionSet`.

    ``accuracy_pct``, ``mhd_m``, ``auc_m2``, ``ade_m`` / ``fde_m`` (of the most likely
    candidate) and ``min_ade_m`` / ``min_fde_m`` (best of the set); ``nll`` (per step, nats)
    of the true future under the predicted Gaussian mixture
    (:func:`~bayes_casnsc.evaluation.metrics.mixture_nll`, std floor 0.1 m), ``brier`` of
    the weights against the correct candidate
    (:func:`~bayes_casnsc.evaluation.metrics.correct_candidate`), ``brier_min_fde_m``, and
    the ``(weight, hit)`` pairs of every candidate (``calib``) that the ECE pools over cases;
    the intent keys (``intent_true``, ``intent_proba`` (4,), ``intent_log_score``,
    ``intent_brier``, the top class's ``(probability, hit)`` pair ``intent_calib``) and the
    spatial keys (``coverage_50``, ``coverage_80``, ``coverage_95`` at the horizon's end,
    ``coverage_curve``, ``energy_score``) of :func:`calibration_keys`.
    """
    return _paper_keys(pred, case) | merged_keys(pred, case) | calibration_keys([pred], [case])[0]


def merged_keys(pred, case: Case, level: float = 0.95) -> dict[str, Any]:
    """The candidate-matched Brier score and ECE pairs of a set whose indistinguishable
    candidates are merged for the scoring only (:func:`~bayes_casnsc.reduction.
    merge_duplicates` at ``level``: "keep going" and the patterns that revert to it are one
    hypothesis, whose summed weight is then scored as one): ``brier_merged`` and
    ``calib_merged`` (pooled into ``ece_merged`` by the tables). The prediction itself is not
    changed."""
    from ..reduction import merge_duplicates

    merged = merge_duplicates(pred, level)
    fut, p0 = case.window.future.xy, case.window.observed.xy[-1]
    w = np.asarray(merged.weights, dtype=np.float64)
    keep = w > 0
    paths, w = np.asarray(merged.paths)[keep], w[keep] / w[keep].sum()
    correct = int(M.correct_candidate(paths, w, p0, fut))
    hits = M.candidate_hits(w, correct)
    return {"brier_merged": float(M.brier_score(w, correct)),
            "calib_merged": [(float(a), bool(h)) for a, h in zip(w, hits)]}


def _paper_keys(pred, case: Case) -> dict[str, Any]:
    """The paper's metrics of one set (and the project's NLL and Brier scores)."""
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
    records, preds = [], []
    for c in cases:
        t1 = time.perf_counter()
        pred = model.predict(c.window.observed, scene, c.window.t_now)
        rec = {"method": name, "fold": fold, "case_id": c.case_id, "track_id": c.track_id,
               "stratum": c.stratum, "time_s": time.perf_counter() - t1}
        rec.update(_paper_keys(pred, c))
        rec.update(merged_keys(pred, c))
        records.append(rec)
        preds.append(pred)
        if on_prediction is not None:
            on_prediction(c, pred)
    if cases:  # the intent and spatial keys in batches (the same figures as case by case)
        for rec, keys in zip(records, calibration_keys(preds, list(cases))):
            rec.update(keys)
    return records
