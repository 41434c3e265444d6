"""Track-level K-fold cross-validation and cross-scene transfer of several methods.

:func:`cross_validate` splits the tracks into K folds by track (a track is never in both
train and test), fits every method on the training tracks of each fold and scores it on the
test cases of the fold's tracks; :func:`evaluate_transfer` fits on one scene and scores on
another. Both return an :class:`EvaluationResult`: the per-case records and their
summaries (means with 95% percentile-bootstrap intervals over test cases).

Two optional callbacks let a caller see more than the records without copying the loop:
``on_fit(fold, name, model, train_tracks)`` after each fit (e.g. to read a fitted
parameter), ``on_prediction(fold, name, case, prediction)`` after each prediction (e.g.
for a metric that needs the simulator's ground truth).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ..data.tracks import TrackSet, as_trackset
from ..exceptions import DataError, ParameterError
from ..scene.scene import Scene
from ..validation import check_instance, check_number
from .protocols import Case, cases_by_track, kfold_split, make_cases
from .scoring import score_cases
from .tables import reliability_pairs, results_table, summarize_records

__all__ = ["FoldModels", "EvaluationResult", "cross_validate", "evaluate_transfer",
           "FitHook", "PredictionHook"]

#: ``on_fit(fold, name, model, train_tracks)``: called after each fit.
FitHook = Callable[[int, str, Any, TrackSet], None]
#: ``on_prediction(fold, name, case, prediction)``: called after each prediction.
PredictionHook = Callable[[int, str, Case, Any], None]


@dataclass(frozen=True)
class FoldModels:
    """The fitted models of one fold with the data they were fitted and tested on.

    Attributes
    ----------
    models : dict name -> fitted estimator, in the order of the methods
    train : TrackSet, the fold's training tracks
    cases : list of :class:`~bayes_casnsc.evaluation.protocols.Case`, the fold's test cases
        (after the ``max_cases_per_fold`` cap)
    """

    models: dict[str, Any]
    train: TrackSet
    cases: list[Case]


@dataclass
class EvaluationResult:
    """Per-case records of a cross-validated comparison and their summaries.

    Attributes
    ----------
    dataset, protocol, folds, seed : what was run
    methods : the method names, in table order
    records : one dict per (method, test case); see :mod:`bayes_casnsc.evaluation.scoring`
    fit_time_s : name -> fit wall time of every fold (s)
    skipped : rows or protocols left out, each with why (copied into the table)
    first_fold : the models of the first fold (for figures), or None
    """

    dataset: str
    protocol: str
    folds: int
    seed: int
    methods: list[str]
    records: list[dict] = field(default_factory=list)
    fit_time_s: dict[str, list[float]] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    first_fold: FoldModels | None = None

    @property
    def n_cases(self) -> int:
        return len({r["case_id"] for r in self.records})

    def strata(self) -> list[str]:
        return sorted({r["stratum"] for r in self.records})

    def summary(self, method: str, stratum: str | None = None, n_boot: int = 2000) -> dict:
        """Summary row of one method (:func:`~bayes_casnsc.evaluation.tables.summarize_records`)."""
        return summarize_records(self.records, method, stratum, n_boot, self.seed,
                                 self.fit_time_s.get(method, []))

    def reliability(self, method: str, stratum: str | None = None):
        """``(confidences, hits)`` pooled over the cases of one method (reliability diagram)."""
        return reliability_pairs(self.records, method, stratum)

    def table(self) -> dict:
        """The results JSON (:func:`~bayes_casnsc.evaluation.tables.results_table`)."""
        return results_table(self.records, self.methods, dataset=self.dataset,
                             protocol=self.protocol, folds=self.folds, seed=self.seed,
                             fit_time_s=self.fit_time_s, skipped=self.skipped)


def _check_run_args(methods, on_fit, on_prediction) -> None:
    check_instance("methods", methods, Mapping)
    if not methods:
        raise DataError("methods is empty: give at least one name -> factory")
    check_instance("on_fit", on_fit, Callable, allow_none=True)
    check_instance("on_prediction", on_prediction, Callable, allow_none=True)


def _timed_fit(factory, train: TrackSet, scene: Scene | None):
    """``(factory().fit(train, scene), seconds)``."""
    t0 = time.perf_counter()
    model = factory().fit(train, scene)
    return model, time.perf_counter() - t0


def _fit_and_score(res: EvaluationResult, fold: int, name: str, factory, train: TrackSet,
                   train_scene: Scene | None, cases: Sequence[Case], test_scene: Scene | None,
                   on_fit: FitHook | None, on_prediction: PredictionHook | None):
    """Fit one method, record its fit time and the records of ``cases``; the fitted model."""
    model, fit_s = _timed_fit(factory, train, train_scene)
    res.fit_time_s.setdefault(name, []).append(fit_s)
    if on_fit is not None:
        on_fit(fold, name, model, train)
    hook = None
    if on_prediction is not None:
        def hook(case, pred):
            on_prediction(fold, name, case, pred)
    res.records += score_cases(model, name, fold, cases, test_scene, on_prediction=hook)
    return model


def _capped(cases: list[Case], cap: int | None, rng: np.random.Generator) -> list[Case]:
    """A seeded subset of ``cap`` cases (in their order) when there are more."""
    if cap is None or len(cases) <= cap:
        return cases
    pick = np.sort(rng.choice(len(cases), cap, replace=False))
    return [cases[i] for i in pick]


def _fit_score_task(fold: int, name: str, factory, train: TrackSet, scene: Scene | None,
                    cases: Sequence[Case], threads: int):
    """One (fold, method) of a parallel run, in a worker: ``(records, fit time, model)``."""
    import torch

    torch.set_num_threads(int(threads))
    model, fit_s = _timed_fit(factory, train, scene)
    return score_cases(model, name, fold, cases, scene), fit_s, model


def _parallel_folds(res: EvaluationResult, methods, tracks: TrackSet, scene, splits, fold_cases,
                    jobs: int, progress: bool) -> None:
    """Every (fold, method) fit and scored in ``jobs`` worker processes (joblib, loky), each
    with ``cpu_count // jobs`` torch threads; results gathered in the serial order."""
    import os

    from joblib import Parallel, delayed

    threads = max(1, (os.cpu_count() or 1) // int(jobs))
    tasks = [(f, name, factory, tracks.subset(train_ids), fold_cases[f])
             for f, (train_ids, _) in enumerate(splits) for name, factory in methods.items()]
    out = Parallel(n_jobs=int(jobs), backend="loky", return_as="generator")(
        delayed(_fit_score_task)(f, name, factory, train, scene, cases, threads)
        for f, name, factory, train, cases in tasks)
    models: dict[str, Any] = {}
    for (f, name, _, train, cases), (records, fit_s, model) in zip(
            tasks, tqdm(out, total=len(tasks), desc="CV", disable=not progress)):
        res.fit_time_s.setdefault(name, []).append(fit_s)
        res.records += records
        if f == 0:
            models[name] = model
            res.first_fold = FoldModels(models=dict(models), train=train, cases=cases)


def cross_validate(
    methods: Mapping[str, Callable[[], Any]],
    tracks: TrackSet,
    scene: Scene | None,
    protocol: str = "decision",
    folds: int = 5,
    seed: int = 0,
    dataset: str = "",
    progress: bool = False,
    max_cases_per_fold: int | None = None,
    case_kwargs: Mapping[str, Any] | None = None,
    *,
    on_fit: FitHook | None = None,
    on_prediction: PredictionHook | None = None,
    jobs: int = 1,
) -> EvaluationResult:
    """Track-level K-fold comparison of several methods.

    Parameters
    ----------
    methods : mapping name -> zero-argument factory of an estimator with
        ``fit(tracks, scene)`` and ``predict(observed, scene, t_now)``
    tracks : TrackSet
    scene : Scene or None
    protocol : ``"decision"`` or ``"sliding"``
    folds, seed : the split
    dataset : name written into the table
    progress : a progress bar over (fold, method)
    max_cases_per_fold : optional cap (a seeded subset), for quick runs
    case_kwargs : keyword arguments of the protocol's case function
    on_fit : ``on_fit(fold, name, model, train_tracks)``, called after each fit
    on_prediction : ``on_prediction(fold, name, case, prediction)``, after each prediction
    jobs : worker processes (joblib): ``1`` (default) fits in this process; ``N > 1`` fits
        and scores the (fold, method) pairs in N processes with ``cpu_count // N`` torch
        threads each (the hooks then cannot run: they would run in the workers). The folds,
        seeds and records are those of the serial run; the numbers agree up to the
        floating-point order of the torch threads.

    Returns
    -------
    EvaluationResult, with the first fold's models in ``first_fold``
    """
    _check_run_args(methods, on_fit, on_prediction)
    check_number("jobs", jobs, 1, integer=True, strict=False)
    if jobs > 1 and (on_fit is not None or on_prediction is not None):
        raise ParameterError("on_fit and on_prediction run in this process: use jobs=1 with "
                             "hooks")
    if max_cases_per_fold is not None:
        check_number("max_cases_per_fold", max_cases_per_fold, 1, integer=True, strict=False)
    tracks = as_trackset(tracks)
    cases = make_cases(protocol, tracks, scene, **dict(case_kwargs or {}))
    if not cases:
        raise DataError(f"the {protocol!r} protocol found no test cases in {len(tracks)} tracks")
    by_track = cases_by_track(cases)
    res = EvaluationResult(dataset=dataset, protocol=protocol, folds=folds, seed=seed,
                           methods=list(methods))
    splits = kfold_split(tracks.ids, folds, seed)
    rng = np.random.default_rng(seed)
    all_cases = [_capped([c for tid in test_ids for c in by_track.get(tid, [])],
                         max_cases_per_fold, rng) for _, test_ids in splits]
    if jobs > 1:
        _parallel_folds(res, methods, tracks, scene, splits, all_cases, jobs, progress)
        return res
    bar = tqdm(total=folds * len(methods), desc=f"{protocol} CV", disable=not progress)
    for f, (train_ids, _) in enumerate(splits):
        train = tracks.subset(train_ids)
        fold_cases = all_cases[f]
        models = {}
        for name, factory in methods.items():
            models[name] = _fit_and_score(res, f, name, factory, train, scene, fold_cases,
                                          scene, on_fit, on_prediction)
            bar.update(1)
        if f == 0:
            res.first_fold = FoldModels(models=models, train=train, cases=fold_cases)
    bar.close()
    return res


def evaluate_transfer(
    methods: Mapping[str, Callable[[], Any]],
    train: TrackSet, train_scene: Scene | None,
    test: TrackSet, test_scene: Scene | None,
    protocol: str = "decision", dataset: str = "transfer", seed: int = 0,
    progress: bool = False,
    *,
    on_fit: FitHook | None = None,
    on_prediction: PredictionHook | None = None,
) -> EvaluationResult:
    """Fit every method on one scene and evaluate it on another (transfer; no folds).

    ``folds`` of the result is 1 (the hooks see fold 0) and ``first_fold`` holds the fitted
    models; intervals are bootstrap intervals over the test cases.
    """
    _check_run_args(methods, on_fit, on_prediction)
    cases = make_cases(protocol, as_trackset(test), test_scene)
    if not cases:
        raise DataError(f"the {protocol!r} protocol found no test cases in the target tracks")
    train = as_trackset(train)
    res = EvaluationResult(dataset=dataset, protocol=protocol, folds=1, seed=seed,
                           methods=list(methods))
    models = {}
    for name, factory in tqdm(methods.items(), desc="transfer", disable=not progress):
        models[name] = _fit_and_score(res, 0, name, factory, train, train_scene, cases,
                                      test_scene, on_fit, on_prediction)
    res.first_fold = FoldModels(models=models, train=train, cases=cases)
    return res
