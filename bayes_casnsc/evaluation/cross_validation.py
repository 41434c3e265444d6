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

The (fold, method) fits can run in parallel: ``jobs=N`` in N local worker processes
(joblib's loky backend), ``scheduler=`` on a Dask cluster (joblib's dask backend; needs the
``[dask]`` extra). Either way the folds, seeds and records are those of the serial run.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ..data.pooling import pool_scenes, training_data
from ..data.tracks import TrackSet, as_trackset
from ..exceptions import DataError, ParameterError
from ..scene.scene import Scene
from ..validation import check_instance, check_number
from .protocols import Case, cases_by_track, kfold_split, make_cases
from .scoring import score_cases
from .tables import reliability_pairs, results_table, summarize_records

__all__ = ["FoldModels", "EvaluationResult", "cross_validate", "evaluate_transfer",
           "leave_one_scene_out",
           "FitHook", "PredictionHook", "DASK_INSTALL_HINT"]

#: ``on_fit(fold, name, model, train_tracks)``: called after each fit.
FitHook = Callable[[int, str, Any, TrackSet], None]
#: ``on_prediction(fold, name, case, prediction)``: called after each prediction.
PredictionHook = Callable[[int, str, Case, Any], None]

#: How to install the optional dependencies of ``cross_validate(..., scheduler=...)``.
DASK_INSTALL_HINT = 'pip install "bayes_casnsc[dask]"'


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


def _fit_score_task(index: int, fold: int, name: str, factory, train: TrackSet,
                    train_scene: Scene | None, cases: Sequence[Case], scene: Scene | None,
                    threads: int, keep_model: bool):
    """One (fold, method) of a parallel run, in a worker: ``(index, records, fit time, model)``
    (``index``: the task's place in the serial order; ``model`` None unless ``keep_model``:
    a fitted CASNSC-3 of the synthetic Table I pickles to about 160 MB, and only the
    first fold's models are kept)."""
    import torch

    torch.set_num_threads(int(threads))
    model, fit_s = _timed_fit(factory, train, train_scene)
    records = score_cases(model, name, fold, cases, scene)
    return index, records, fit_s, model if keep_model else None


def _fold_training_data(train: TrackSet, scene: Scene | None,
                   extra_train: Sequence[tuple[Any, Scene]]) -> tuple[TrackSet, Scene | None]:
    """A fold's training tracks and scene: as given, or pooled with ``extra_train``'s
    intersections (:func:`~bayes_casnsc.data.pooling.pool_scenes`, the fold's scene first,
    so that its coordinates stay those of the test cases)."""
    if not extra_train:
        return train, scene
    if scene is None:
        raise ParameterError("extra_train pools intersections by their scenes: the data "
                             "cross-validated need a scene too")
    pooled = pool_scenes([(train, scene), *extra_train])
    return pooled.tracks, pooled.scene


def _import_distributed():
    """The ``distributed`` module, or a :class:`ParameterError` saying how to install it."""
    try:
        import distributed
    except ImportError as exc:
        raise ParameterError(f"a Dask scheduler was given, but Dask is not installed ({exc}): "
                             f"{DASK_INSTALL_HINT}") from None
    return distributed


def _check_scheduler(scheduler) -> None:
    """``scheduler`` is None, a non-empty address or a ``distributed.Client``."""
    if scheduler is None:
        return
    distributed = _import_distributed()
    if isinstance(scheduler, str):
        if not scheduler.strip():
            raise ParameterError("scheduler is an empty string: give a Dask scheduler address "
                                 "such as 'tcp://127.0.0.1:8786', a distributed.Client or None")
        return
    if not isinstance(scheduler, distributed.Client):
        raise ParameterError("scheduler must be a Dask scheduler address (str), a "
                             f"distributed.Client or None, got {type(scheduler).__name__}")


@contextlib.contextmanager
def _dask_client(scheduler) -> Iterator[Any]:
    """A ``distributed.Client`` of ``scheduler``: the given client, or one connected to the
    address for the duration of the block (and closed after it)."""
    distributed = _import_distributed()
    if isinstance(scheduler, distributed.Client):
        yield scheduler
        return
    try:
        client = distributed.Client(scheduler, set_as_default=False)
    except OSError as exc:
        raise OSError(f"could not connect to the Dask scheduler at {scheduler!r} (is it "
                      f"running and reachable from here?): {exc}") from exc
    try:
        yield client
    finally:
        client.close()


def _costliest_first(factories: Sequence[Callable[[], Any]]) -> list[int]:
    """Task indices in the order to start them: the highest
    :meth:`~bayes_casnsc.base.Estimator.fit_cost` first, ties in the serial order (the
    longest-processing-time rule: with the one long row of a table last, it would run alone
    while the other workers wait). A factory is called only to read the hint."""
    costs = [float(getattr(f(), "fit_cost", lambda: 0.0)()) for f in factories]
    return sorted(range(len(costs)), key=lambda i: -costs[i])


def _parallel_folds(res: EvaluationResult, methods, tracks: TrackSet, scene, splits, fold_cases,
                    jobs: int, progress: bool, client=None, extra_train=()) -> None:
    """Every (fold, method) fitted and scored in worker processes; gathered in serial order.

    With ``client`` None: ``jobs`` local processes (joblib, loky), each task with
    ``cpu_count // jobs`` torch threads. With a ``distributed.Client``: the cluster's workers
    (joblib's dask backend), one torch thread per task (a worker runs as many tasks at once
    as it has threads). The progress bar counts tasks as they complete, in any order.
    """
    from joblib import Parallel, delayed, parallel_config

    if client is None:
        n_jobs, threads = int(jobs), max(1, (os.cpu_count() or 1) // int(jobs))
        config = parallel_config(backend="loky")
    else:
        n_jobs, threads = -1, 1  # -1: every thread of every worker
        config = parallel_config(backend="dask", client=client)
    trains = [_fold_training_data(tracks.subset(train_ids), scene, extra_train)
              for train_ids, _ in splits]
    tasks = [(f, name, factory, trains[f], fold_cases[f])
             for f in range(len(splits)) for name, factory in methods.items()]
    done: list[Any] = [None] * len(tasks)
    order = _costliest_first([factory for _, _, factory, _, _ in tasks])
    with config:
        out = Parallel(n_jobs=n_jobs, return_as="generator_unordered", batch_size=1)(
            delayed(_fit_score_task)(i, f, name, factory, train[0], train[1], cases, scene,
                                     threads, f == 0)
            for i, (f, name, factory, train, cases) in ((i, tasks[i]) for i in order))
        for i, records, fit_s, model in tqdm(out, total=len(tasks), desc="CV",
                                             disable=not progress):
            done[i] = (records, fit_s, model)
    models: dict[str, Any] = {}
    for (f, name, _, train, cases), (records, fit_s, model) in zip(tasks, done):
        res.fit_time_s.setdefault(name, []).append(fit_s)
        res.records += records
        if f == 0:
            models[name] = model
            res.first_fold = FoldModels(models=dict(models), train=train[0], cases=cases)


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
    scheduler: Any = None,
    extra_train: Sequence[tuple[Any, Scene]] = (),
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
        floating-point order of the torch threads (equal with the same thread count).
    scheduler : None (default), a Dask scheduler address (``"tcp://127.0.0.1:8786"``) or a
        ``distributed.Client``: the (fold, method) pairs then run on that cluster's workers
        (joblib's dask backend) with one torch thread per task, a worker running as many
        tasks at once as it has threads. The workers need ``bayes_casnsc`` installed. An
        address is connected to for this call only; a given client is left open. Needs the
        ``[dask]`` extra; not with ``jobs > 1`` nor with the hooks.
    extra_train : ``(tracks, scene)`` pairs of other intersections, added to every training
        fold: each fold fits on its tracks pooled with these
        (:func:`~bayes_casnsc.data.pooling.pool_scenes`, the fold's scene first); the folds,
        cases and test scene are those of ``tracks`` and ``scene`` alone

    Returns
    -------
    EvaluationResult, with the first fold's models in ``first_fold``
    """
    _check_run_args(methods, on_fit, on_prediction)
    check_number("jobs", jobs, 1, integer=True, strict=False)
    if scheduler is not None and jobs > 1:
        raise ParameterError(f"jobs={jobs} and scheduler={scheduler!r} both say where the fits "
                             "run: give jobs=1 with a scheduler (its workers set the "
                             "parallelism), or no scheduler")
    _check_scheduler(scheduler)
    if (jobs > 1 or scheduler is not None) and (on_fit is not None
                                               or on_prediction is not None):
        raise ParameterError("on_fit and on_prediction run in this process: use jobs=1 with "
                             "hooks (and no scheduler)")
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
    extra_train = list(extra_train)
    if scheduler is not None:
        with _dask_client(scheduler) as client:
            _parallel_folds(res, methods, tracks, scene, splits, all_cases, jobs, progress,
                            client, extra_train)
        return res
    if jobs > 1:
        _parallel_folds(res, methods, tracks, scene, splits, all_cases, jobs, progress,
                        extra_train=extra_train)
        return res
    bar = tqdm(total=folds * len(methods), desc=f"{protocol} CV", disable=not progress)
    for f, (train_ids, _) in enumerate(splits):
        train, train_scene = _fold_training_data(tracks.subset(train_ids), scene, extra_train)
        fold_cases = all_cases[f]
        models = {}
        for name, factory in methods.items():
            models[name] = _fit_and_score(res, f, name, factory, train, train_scene,
                                          fold_cases, scene, on_fit, on_prediction)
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
    """Fit every method on one scene (or several, pooled) and evaluate it on another
    (transfer; no folds).

    ``train`` is a TrackSet on ``train_scene``, or a list of ``(tracks, scene)`` pairs of
    several intersections with ``train_scene=None``: every method is then fitted on them
    pooled (:func:`~bayes_casnsc.data.pooling.pool_scenes`). ``folds`` of the result is 1
    (the hooks see fold 0) and ``first_fold`` holds the fitted models; intervals are
    bootstrap intervals over the test cases.
    """
    _check_run_args(methods, on_fit, on_prediction)
    cases = make_cases(protocol, as_trackset(test), test_scene)
    if not cases:
        raise DataError(f"the {protocol!r} protocol found no test cases in the target tracks")
    train, train_scene = training_data(train, train_scene)
    train = as_trackset(train)
    res = EvaluationResult(dataset=dataset, protocol=protocol, folds=1, seed=seed,
                           methods=list(methods))
    models = {}
    for name, factory in tqdm(methods.items(), desc="transfer", disable=not progress):
        models[name] = _fit_and_score(res, 0, name, factory, train, train_scene, cases,
                                      test_scene, on_fit, on_prediction)
    res.first_fold = FoldModels(models=models, train=train, cases=cases)
    return res


def leave_one_scene_out(
    methods: Mapping[str, Callable[[], Any]],
    parts: Sequence[tuple[Any, Scene]],
    names: Sequence[str],
    protocol: str = "sliding", seed: int = 0, progress: bool = False,
) -> list[EvaluationResult]:
    """Cross-recording validation: each intersection in turn is the test data of every
    method fitted on all the others pooled (:func:`evaluate_transfer`).

    Parameters
    ----------
    methods : mapping name -> factory
    parts : two or more ``(tracks, scene)`` pairs
    names : a name per part (its ``dataset`` reads ``"A + B -> C"``)

    Returns
    -------
    list of EvaluationResult, one per held-out part, in the order of ``parts``
    """
    parts, names = list(parts), [str(n) for n in names]
    if len(parts) < 2 or len(names) != len(parts):
        raise ParameterError(f"leave-one-out needs two or more (tracks, scene) parts and a "
                             f"name each; got {len(parts)} parts and {len(names)} names")
    out = []
    for i, (test, test_scene) in enumerate(parts):
        rest = [p for j, p in enumerate(parts) if j != i]
        train = rest if len(rest) > 1 else rest[0][0]
        train_scene = None if len(rest) > 1 else rest[0][1]
        label = " + ".join(n for j, n in enumerate(names) if j != i) + f" -> {names[i]}"
        out.append(evaluate_transfer(methods, train, train_scene, test, test_scene,
                                     protocol=protocol, dataset=label, seed=seed,
                                     progress=progress))
    return out
