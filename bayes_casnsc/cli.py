"""The ``bayes-casnsc`` command line.

``reproduce``  Table I: cross-validated comparison, ``table1.json`` / ``table1.md`` / figures.
``fit``        fit one model on a data spec and save it.
``predict``    load a model and predict one track's future at a given time (``--all``: every
               track, as JSON Lines or CSV).
``ard``        ARD length-scale relevance of each feature set.
``simulate``   write the synthetic intersection to ``tracks.csv`` + ``scene.json``.
``bench``      the speed benchmark (fixed seeded inputs), printed as JSON.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .exceptions import BayesCasnscError, DataError, ParameterError
from .outputs import RunFolder, write_atomic

__all__ = ["main", "build_parser", "predictions_csv", "EXIT_ERROR", "EXIT_INTERRUPTED",
           "PREDICT_FORMATS", "CSV_COLUMNS"]

#: Exit status of a refused input or a failed command (a one-line message on stderr).
EXIT_ERROR = 2
#: Exit status after Ctrl-C (the run folder's ``run.json`` says ``interrupted``).
EXIT_INTERRUPTED = 130


def _n_atoms(text: str):
    """``--n-atoms``: a positive integer or ``auto``."""
    if text == "auto":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer or 'auto', got {text!r}") from None


def _pick_cases(cases: list, n: int = 3) -> list:
    """Up to ``n`` cases spread over the fold, preferring ones where the future turns."""
    turning = [c for c in cases if c.stratum == "turning"] or cases
    idx = np.linspace(0, len(turning) - 1, min(n, len(turning))).astype(int)
    return [turning[i] for i in idx]


def _figures(res, scene, run) -> list[str]:
    """``atoms.png`` (ASNSC's dictionary) and ``predictions.png`` from the first fold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import plot_atoms, plot_comparison

    fold = res.first_fold
    if fold is None:
        return []
    written = []
    atom_model = fold.models.get("ASNSC")
    if atom_model is not None:
        fig, ax = plt.subplots(figsize=(7, 7))
        plot_atoms(atom_model.atoms_, atom_model.grid_, scene, ax=ax)
        run.write("atoms.png", lambda p: fig.savefig(p, format="png", dpi=120,
                                                     bbox_inches="tight"))
        plt.close(fig)
        written.append("atoms.png")
    if fold.cases:
        rows = []
        for c in _pick_cases(fold.cases):
            preds = {name: m.predict(c.window.observed, scene, c.window.t_now)
                     for name, m in fold.models.items()}
            rows.append((c.window.observed.xy, c.window.future.xy, preds))
        fig = plot_comparison(rows, scene, fold.train)
        run.write("predictions.png", lambda p: fig.savefig(p, format="png", dpi=110,
                                                           bbox_inches="tight"))
        plt.close(fig)
        written.append("predictions.png")
    return written


def _select_methods(methods: dict, spec: str | None) -> dict:
    """The rows named in ``spec`` (comma-separated), in its order; all rows when None."""
    if not spec:
        return methods
    wanted = [m.strip() for m in spec.split(",")]
    unknown = [m for m in wanted if m not in methods]
    if unknown:
        raise ParameterError(f"unknown or unavailable method(s) {unknown}; "
                             f"available: {list(methods)}")
    return {m: methods[m] for m in wanted}


def _reproduce_setup(args, data) -> tuple[str, dict, list[str]]:
    """The protocol, the methods and the skipped rows of ``reproduce`` on ``data``."""
    from .methods import standard_methods

    protocol = args.protocol
    skipped = []
    if data.scene is None and protocol == "decision":
        skipped.append("decision protocol: needs a scene with corner zones; ran the sliding "
                       "protocol instead")
        protocol = "sliding"
    truth = protocol == "decision" and len(data.tracks) and all(
        "choice_probs" in tr.info for tr in data.tracks)  # simulated: the Oracle row
    methods, skipped_methods = standard_methods(args.quick, args.seed, data.scene is not None,
                                                progress=not args.no_progress,
                                                obs_s=args.obs_s, horizon_s=args.horizon_s,
                                                oracle_tracks=data.tracks if truth else None)
    return protocol, _select_methods(methods, args.methods), skipped + skipped_methods


def _write_table(run, table: dict, md: str) -> None:
    """``table1.json`` and ``table1.md`` into the run folder, and the Markdown printed."""
    run.write("table1.json", json.dumps(table, indent=1))
    run.write("table1.md", md)
    print(md)
    print(f"wrote {run.path / 'table1.json'} ({table['wall_time_s']:.1f} s)")


#: Environment variable of the default ``reproduce --scheduler`` (Dask's own name for it).
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"


def _scheduler(args, environ: Mapping[str, str] | None = None) -> str | None:
    """The Dask scheduler of ``reproduce``: ``--scheduler``, else ``$DASK_SCHEDULER_ADDRESS``
    unless ``--jobs`` > 1 (the local workers then win); None for none (or an empty value).
    ``environ`` is the environment to read (default ``os.environ``).

    Raises
    ------
    ParameterError
        When ``--scheduler`` is given together with ``--jobs`` > 1.
    """
    if args.scheduler is not None:
        if args.jobs > 1:
            raise ParameterError(f"--scheduler {args.scheduler} and --jobs {args.jobs} both say "
                                 "where the fits run: give one of them (with --scheduler, the "
                                 "cluster's workers set the parallelism)")
        return args.scheduler.strip() or None
    if args.jobs > 1:
        return None
    environ = os.environ if environ is None else environ
    return environ.get(SCHEDULER_ENV, "").strip() or None


def cmd_reproduce(args) -> int:
    from .data.spec import load_data_spec
    from .evaluation import cross_validate, table_markdown

    if args.max_cases_per_fold is not None and args.max_cases_per_fold < 1:
        raise ParameterError(f"--max-cases-per-fold must be >= 1, got {args.max_cases_per_fold}")
    args.scheduler = _scheduler(args)  # resolved, so that run.json records where it ran
    with RunFolder(args.out, "reproduce", vars(args)) as run:
        data = load_data_spec(args.data, args.scene, quick=args.quick,
                              time_unit=args.time_unit)
        protocol, methods, skipped = _reproduce_setup(args, data)
        for s in skipped:
            print(f"skipped: {s}", file=sys.stderr)
        folds = args.folds if args.folds is not None else (3 if args.quick else 5)
        t0 = time.perf_counter()
        res = cross_validate(methods, data.tracks, data.scene, protocol=protocol, folds=folds,
                             seed=args.seed, dataset=data.name, progress=not args.no_progress,
                             max_cases_per_fold=args.max_cases_per_fold, jobs=args.jobs,
                             scheduler=args.scheduler,
                             case_kwargs={"obs_s": args.obs_s, "future_s": args.horizon_s})
        res.skipped = skipped
        table = res.table()
        table["wall_time_s"] = time.perf_counter() - t0
        md = table_markdown(table)
        if not args.no_figures:
            figs = _figures(res, data.scene, run)
            md += "\nFigures: " + ", ".join(figs) + "\n"
        _write_table(run, table, md)
    return 0


#: The default rows of ``transfer``: the methods whose features do not depend on where the
#: intersection lies in world coordinates.
TRANSFER_METHODS = ("CVM", "Base rates", "CASNSC-3", "B-CASNSC-3")


def cmd_transfer(args) -> int:
    from .data.spec import load_data_spec
    from .evaluation import evaluate_transfer, leave_one_scene_out, table_markdown
    from .methods import standard_methods

    if args.leave_one_out == (args.test is not None):
        raise ParameterError("give --test SPEC (fit on the --train data, test there) or "
                             "--leave-one-out (each --train data set in turn tested on the "
                             "others pooled), not both nor neither")
    if args.leave_one_out and len(args.train) < 2:
        raise ParameterError("--leave-one-out needs two or more --train data sets")
    trains = [load_data_spec(spec, quick=args.quick) for spec in args.train]
    test = None if args.test is None else load_data_spec(args.test, quick=args.quick)
    pooled = len(trains) > 1 and not (args.leave_one_out and len(trains) == 2)
    if pooled and any(t.scene is None for t in trains):
        raise ParameterError(
            "several --train data sets are pooled by their scenes (each intersection laid "
            "beside the others, bayes_casnsc.data.pooling.pool_scenes), so each needs one; "
            + ", ".join(t.name for t in trains if t.scene is None) + " has none")
    tested = trains if args.leave_one_out else [test]
    if args.protocol == "decision" and any(t.scene is None for t in tested):
        raise ParameterError("the decision protocol needs a test scene with corner zones")
    scenes = all(t.scene is not None for t in trains) and (test is None
                                                            or test.scene is not None)
    methods, skipped = standard_methods(args.quick, args.seed, scenes, pooled=pooled,
                                        progress=not args.no_progress)
    methods = _select_methods(methods, args.methods or ",".join(
        m for m in TRANSFER_METHODS if m in methods))
    for s in skipped:
        print(f"skipped: {s}", file=sys.stderr)
    with RunFolder(args.out, "transfer", vars(args)) as run:
        t0 = time.perf_counter()
        if args.leave_one_out:
            results = leave_one_scene_out(methods, [(t.tracks, t.scene) for t in trains],
                                          [t.name for t in trains], protocol=args.protocol,
                                          seed=args.seed, progress=not args.no_progress)
            for k, (res, held) in enumerate(zip(results, trains)):
                res.skipped = skipped
                table = res.table()
                table["train"] = " + ".join(t.name for t in trains if t is not held)
                table["test"] = held.name
                table["wall_time_s"] = time.perf_counter() - t0
                name = f"table1_{k}_{_file_name(held.name)}"
                run.write(f"{name}.json", json.dumps(table, indent=1))
                md = table_markdown(table)
                run.write(f"{name}.md", md)
                print(md)
            return 0
        train = (trains[0].tracks if len(trains) == 1
                 else [(t.tracks, t.scene) for t in trains])
        label = " + ".join(t.name for t in trains)
        res = evaluate_transfer(methods, train, trains[0].scene if len(trains) == 1 else None,
                                test.tracks, test.scene, protocol=args.protocol,
                                dataset=f"{label} -> {test.name}", seed=args.seed,
                                progress=not args.no_progress)
        res.skipped = skipped
        table = res.table()
        table["train"], table["test"] = label, test.name
        table["wall_time_s"] = time.perf_counter() - t0
        md = table_markdown(table)
        _write_table(run, table, md)
    return 0


def _file_name(text: str) -> str:
    """``text`` with every character but letters, digits, ``-``, ``_`` and ``.`` as ``_``."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def cmd_fit(args) -> int:
    from .casnsc import CASNSC
    from .data.spec import load_data_spec
    from .methods import QUICK

    data = load_data_spec(args.data, args.scene, quick=False, time_unit=args.time_unit)
    kw = dict(QUICK) if args.quick else {}
    if args.n_atoms != "auto" or not args.quick:
        kw["n_atoms"] = args.n_atoms
    model = CASNSC(feature_set=args.feature_set, transition_model=args.transition_model,
                   obs_s=args.obs_s, horizon_s=args.horizon_s, seed=args.seed,
                   progress=not args.no_progress, **kw).fit(data.tracks, data.scene)
    path = model.save(args.model_out)
    print(f"fitted {model.method} on {len(data.tracks)} tracks in {model.fit_time_s_:.1f} s: "
          f"{model.atoms_.shape[0]} atoms, {len(model.gps_)} GP patterns -> {path}")
    return 0


def model_info(model) -> dict:
    """What a fitted model holds, as plain values (``bayes-casnsc info``)."""
    from .version import __version__

    info = {"method": model.method, "feature_set": model.feature_set,
            "n_atoms": model.n_atoms_, "n_gp_patterns": len(model.gps_),
            "n_unitary_patterns": sum(i == j for i, j in model.gps_),
            "n_train_tracks": model.n_train_tracks_, "grid": model.grid_.to_dict(),
            "transition_model": model.transition_model,
            "temperature": model.temperature_, "std_scale": model.std_scale_,
            "behaviours": (None if model.behaviour_model_ is None
                           else list(model.behaviour_model_.categories_)),
            "prior_mean": model.prior_mean_, "prior_mean_scores": model.selection_scores_,
            "rollout_speed": model.rollout_speed_, "speed_spread": model.speed_spread_,
            "rollout_scores": model.speed_scores_,
            "novelty": None if model.novelty_ is None else model.novelty_.to_dict(),
            "trained_on": {k: v for k, v in model.provenance_.items() if k != "scene"},
            "scene": (None if not model.provenance_.get("scene") else
                      {k: model.provenance_["scene"][k] for k in
                       ("scene_id", "bounds", "geometry_sha256", "signal_ids")}),
            "fit_time_s": model.fit_time_s_, "package_version": __version__,
            "params": {k: (v if isinstance(v, (str, int, float, bool, type(None))) else repr(v))
                       for k, v in model.get_params().items()}}
    if model.behaviour_model_ is not None:
        bm = model.behaviour_model_
        info["behaviour_labels"] = dict(bm.label_counts_)
        info["wait_tau_s"] = bm.wait_.tau
    return info


def cmd_info(args) -> int:
    from .casnsc import CASNSC

    info = model_info(CASNSC.load(args.model))
    print(json.dumps(info, indent=1))
    return 0


def _prediction_figure(path: str, model, pred, obs, tr, t_now: float, data) -> None:
    """A PNG of one prediction with the observed and the true future positions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import plot_prediction

    fut = tr.xy[(tr.t > t_now) & (tr.t <= t_now + model.horizon_s + 1e-9)]
    ax = plot_prediction(pred, obs.xy, fut, data.scene, data.tracks)
    ax.figure.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(ax.figure)


def cmd_predict(args) -> int:
    from .casnsc import CASNSC
    from .data.spec import load_data_spec

    fmt = _predict_format(args)  # refused before anything is loaded
    model = CASNSC.load(args.model)
    data = load_data_spec(args.data, args.scene, quick=False, time_unit=args.time_unit)
    if args.all:
        return _predict_all(args, model, data, fmt)
    if args.track_id is None:
        raise ParameterError("predict needs --track-id ID or --all")
    try:
        tr = data.tracks.by_id(args.track_id)
    except KeyError:
        raise DataError(f"track id {args.track_id!r} not found in {data.name}") from None
    tr = tr if tr.is_uniform(model.dt) else tr.resample(model.dt)
    t_now = float(tr.t[0] + model.obs_s) if args.t_now is None else float(args.t_now)
    obs = tr.slice_time(t_now - model.obs_s, t_now)
    pred = model.predict(obs, data.scene, t_now)
    d = with_intent(pred.to_dict(), obs.xy, model.dt)
    d["track_id"] = args.track_id
    text = predictions_csv([d]) if fmt == "csv" else json.dumps(d)  # fmt: from the suffix
    if args.out:
        write_atomic(args.out, text)
        print(f"wrote {args.out}")
    names = {-2: "keep going", -3: "wait"}
    summary = ", ".join(f"{names.get(int(a), f'atom {a}')}: w={w:.3f}"
                        for a, w in zip(pred.atoms, pred.weights))
    print(f"{pred.method} at t={t_now:.1f} s, source atom {pred.source_atom}; {summary}")
    if args.figure:
        _prediction_figure(args.figure, model, pred, obs, tr, t_now, data)
        print(f"wrote {args.figure}")
    return 0


def with_intent(record: dict, observed_xy: np.ndarray, dt: float) -> dict:
    """A prediction set's dict with its intent: ``intent_<class>`` (the weights summed per
    class of the candidates' mean paths, :func:`~bayes_casnsc.evaluation.intent.
    intent_probabilities`, the probabilities the evaluation scores) and each candidate's
    class ``intent_class``, the classes of :data:`~bayes_casnsc.evaluation.intent.INTENTS`
    judged against the observation ``observed_xy (n, 2)``."""
    from .evaluation.intent import INTENTS, intent_class, intent_probabilities

    paths, w = np.asarray(record["paths"]), np.asarray(record["weights"])
    obs = np.asarray(observed_xy, dtype=np.float64)
    proba = intent_probabilities(obs, paths, w, dt)
    out = dict(record)
    out.update({f"intent_{c}": float(p) for c, p in zip(INTENTS, proba)})
    out["intent_class"] = [INTENTS[int(k)] for k in intent_class(obs, paths, dt)]
    return out


#: The output formats of ``predict --all``.
PREDICT_FORMATS = ("jsonl", "csv")

#: The leading columns of ``predict --all --format csv``: one row per (track, candidate, step),
#: ``step`` 1..H and ``t`` its seconds after ``t_now``.
CSV_COLUMNS = ("track_id", "t_now", "candidate", "weight", "atom", "step", "t", "x", "y", "std")

#: Fields of a prediction set's dict that :data:`CSV_COLUMNS` (and ``p0_x``, ``p0_y``) hold.
_CSV_SET_FIELDS = frozenset({"track_id", "t_now", "t", "paths", "std", "weights", "atoms", "p0"})


def _is_cell(v) -> bool:
    return isinstance(v, (str, int, float, bool)) or v is None


def _extra_columns(records: Sequence[Mapping]) -> tuple[list[str], list[str]]:
    """The fields of the prediction-set dicts beyond :data:`CSV_COLUMNS`: those that are one
    value per set (``method``, ``source_atom``, a flag, ...) and those that are one value per
    candidate (a list of length ``J`` in every set that has it), in order of appearance.
    Other fields (arrays of another shape) have no place in the long form and are left out."""
    per_set: dict[str, bool] = {}
    per_candidate: dict[str, bool] = {}
    for r in records:
        n_candidates = len(r["weights"])
        for key, v in r.items():
            if key in _CSV_SET_FIELDS or v is None:
                continue
            per_set.setdefault(key, True)
            per_candidate.setdefault(key, True)
            per_set[key] &= _is_cell(v)
            per_candidate[key] &= (isinstance(v, list) and len(v) == n_candidates
                                   and all(_is_cell(x) for x in v))
    return ([k for k, ok in per_set.items() if ok],
            [k for k, ok in per_candidate.items() if ok and not per_set[k]])


def predictions_csv(records: Sequence[Mapping]) -> str:
    """Prediction sets as CSV text in long form, one row per (track, candidate, step).

    Parameters
    ----------
    records : sequence of dicts, each :meth:`PredictionSet.to_dict
        <bayes_casnsc.prediction.PredictionSet.to_dict>` with a ``track_id`` (the objects of
        ``predict --all``'s JSON Lines)

    Returns
    -------
    str, a header and ``sum_i J_i * H`` rows: the columns :data:`CSV_COLUMNS` (``step`` 1..H,
    ``t`` its seconds after ``t_now``, ``x``/``y`` the candidate's position and ``std`` its
    positional standard deviation, metres), then ``p0_x``, ``p0_y`` (the last observed
    position), then every other field that is one value per set (``method``, ``source_atom``
    and any per-prediction flag; repeated on the set's rows) or one value per candidate.
    Floats are written with ``repr`` and read back exactly.
    """
    per_set, per_candidate = _extra_columns(records)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*CSV_COLUMNS, "p0_x", "p0_y", *per_set, *per_candidate])
    for r in records:
        head = [r["track_id"], r["t_now"]]
        tail = [*r["p0"], *(r.get(k) for k in per_set)]
        for j, (weight, atom, path, std) in enumerate(zip(r["weights"], r["atoms"], r["paths"],
                                                           r["std"])):
            cand = [r[k][j] if isinstance(r.get(k), list) else None for k in per_candidate]
            for h, (t, (x, y), s) in enumerate(zip(r["t"], path, std)):
                w.writerow([*head, j, weight, atom, h + 1, t, x, y, s, *tail, *cand])
    return buf.getvalue()


def _predict_format(args) -> str:
    """``predict --format``, else CSV when ``--out`` ends in ``.csv``, else JSON Lines.

    Raises
    ------
    ParameterError
        When ``--format`` is given without ``--all``.
    """
    if args.format is not None:
        if not args.all:
            raise ParameterError(f"--format {args.format} applies to predict --all; a single "
                                 "prediction is written as JSON (CSV when --out ends in .csv)")
        return args.format
    return "csv" if args.out and Path(args.out).suffix.lower() == ".csv" else "jsonl"


def _predict_all(args, model, data, fmt: str) -> int:
    """``predict --all``: every track (at ``obs_s`` after its start, or every track alive at
    ``--t-now``) in one ``predict_batch``; one JSON object per line (``fmt="jsonl"``, JSON
    Lines) or the long CSV of :func:`predictions_csv` (``"csv"``)."""
    obs, ids, times = [], [], []
    for tr in data.tracks:
        tr = tr if tr.is_uniform(model.dt) else tr.resample(model.dt)
        t_now = float(tr.t[0] + model.obs_s) if args.t_now is None else float(args.t_now)
        if t_now - model.obs_s < tr.t[0] - 1e-6 or t_now > tr.t[-1] + 1e-6:
            continue  # not observed for obs_s at t_now
        obs.append(tr.slice_time(t_now - model.obs_s, t_now))
        ids.append(tr.track_id)
        times.append(t_now)
    if not obs:
        raise DataError(f"no track of {data.name} is observed for {model.obs_s} s at "
                        f"t_now={args.t_now}")
    sets = model.predict_sets(obs, data.scene, times)
    records = [dict(with_intent(ps.to_dict(), o.xy, model.dt), track_id=tid)
               for tid, ps, o in zip(ids, sets, obs)]
    if fmt == "csv":
        text = predictions_csv(records)
    else:
        text = "\n".join(json.dumps(r) for r in records) + "\n"
    if args.out:
        write_atomic(args.out, text)
        print(f"wrote {len(records)} prediction sets to {args.out} "
              f"({'CSV' if fmt == 'csv' else 'JSON Lines'})")
    else:
        sys.stdout.write(text)
    return 0


def cmd_ard(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .data.spec import load_data_spec
    from .methods import QUICK_ARD
    from .relevance import ard_markdown, ard_report, plot_ard

    data = load_data_spec(args.data, args.scene, quick=args.quick,
                          time_unit=args.time_unit)
    if data.scene is None:
        raise DataError("ARD relevance of the context feature sets needs a scene (--scene)")
    kw = dict(seed=args.seed)
    if args.quick:
        kw.update(QUICK_ARD)
    # where the data come with a training split (the simulator's), only those tracks are used
    tracks = data.tracks if data.train_ids is None else data.tracks.subset(data.train_ids)
    with RunFolder(args.out, "ard", vars(args)) as run:
        models, table = ard_report(tracks, data.scene, progress=not args.no_progress, **kw)
        md = ard_markdown(table)
        ax = plot_ard(models)
        run.write("ard_relevance.png", lambda p: ax.figure.savefig(p, format="png", dpi=120,
                                                                   bbox_inches="tight"))
        plt.close(ax.figure)
        run.write("ard_relevance.json", json.dumps(table, indent=1))
        run.write("ard_relevance.md", md)
    print(md)
    return 0


def cmd_simulate(args) -> int:
    from .data.io import write_scene_json, write_tracks_csv
    from .data.synthetic import make_dataset

    ds = make_dataset(seed=args.seed, n_train=args.n_train, n_test=args.n_test)
    out = Path(args.out)
    write_tracks_csv(ds.train.concat(ds.test), out / "tracks.csv")
    write_scene_json(ds.scene, out / "scene.json")
    print(f"wrote {len(ds.train) + len(ds.test)} tracks to {out / 'tracks.csv'} and the scene "
          f"to {out / 'scene.json'}")
    return 0


def cmd_bench(args) -> int:
    from .bench import run_benchmark

    res = run_benchmark(quick=args.quick, seed=args.seed, device=args.device, dtype=args.dtype,
                        threads=args.threads, progress=not args.no_progress)
    text = json.dumps(res, indent=1)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        write_atomic(args.json, text)
    print(text)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bayes-casnsc", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    def data_args(sp):
        sp.add_argument("--data", default="synthetic",
                        help="synthetic | synthetic:seed=N | csv:FILE | sind:PATH (a SinD "
                             "recording folder) | ethucy:FILE|DIR[,fps=F] (ETH/UCY text files; "
                             "default: synthetic)")
        sp.add_argument("--scene", default=None, help="scene JSON for csv: data")
        sp.add_argument("--time-unit", choices=["s", "ms"], default="s",
                        help="unit of the t column of csv: data (default s)")
        sp.add_argument("--seed", type=int, default=0)
        sp.add_argument("--no-progress", action="store_true", help="no progress bars")

    r = sub.add_parser("reproduce", help="Table I on a data set")
    data_args(r)
    r.add_argument("--protocol", choices=["decision", "sliding"], default="decision")
    r.add_argument("--out", default="out")
    r.add_argument("--quick", action="store_true",
                   help="small data (90 + 30 synthetic tracks), light fits, 3 folds")
    r.add_argument("--folds", type=int, default=None, help="K of the K-fold split (default 5; "
                   "3 with --quick)")
    r.add_argument("--methods", default=None, help="comma-separated subset of rows")
    r.add_argument("--max-cases-per-fold", type=int, default=None)
    r.add_argument("--obs-s", type=float, default=2.5, help="observation window (s)")
    r.add_argument("--horizon-s", type=float, default=5.0, help="prediction horizon (s)")
    r.add_argument("--jobs", type=int, default=1,
                   help="worker processes for the (fold, method) fits (default 1)")
    r.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the (fold, method) fits on a Dask cluster, e.g. "
                        "tcp://127.0.0.1:8786 (default: $DASK_SCHEDULER_ADDRESS unless --jobs "
                        "> 1; '' for none); needs pip install \"bayes_casnsc[dask]\"")
    r.add_argument("--no-figures", action="store_true")
    r.set_defaults(func=cmd_reproduce)

    t = sub.add_parser("transfer", help="fit on one data set (or several, pooled), test on "
                                        "every case of another")
    t.add_argument("--train", action="append", required=True,
                   help="data spec of the training data (synthetic | csv:FILE | sind:PATH); "
                        "repeat it to pool several intersections (each with its scene)")
    t.add_argument("--test", default=None, help="data spec of the test data")
    t.add_argument("--leave-one-out", action="store_true",
                   help="instead of --test: each --train data set in turn is the test data "
                        "of the methods fitted on the others pooled (one table1_<k>_<name>"
                        ".json each)")
    t.add_argument("--protocol", choices=["decision", "sliding"], default="sliding")
    t.add_argument("--out", default="out/transfer")
    t.add_argument("--methods", default=None,
                   help=f"comma-separated rows (default: {','.join(TRANSFER_METHODS)})")
    t.add_argument("--quick", action="store_true", help="light fits")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--no-progress", action="store_true")
    t.set_defaults(func=cmd_transfer)

    f = sub.add_parser("fit", help="fit one model and save it")
    data_args(f)
    f.add_argument("--feature-set", default="asnsc")
    f.add_argument("--n-atoms", type=_n_atoms, default="auto",
                   help="dictionary size K, or 'auto' (one atom per four training tracks, "
                        "4 to 24; default)")
    f.add_argument("--transition-model", choices=["counts", "bayes"], default="counts",
                   help="the paper's counts or the Bayesian transition model (B-CASNSC)")
    f.add_argument("--obs-s", type=float, default=2.5, help="observation window (s)")
    f.add_argument("--horizon-s", type=float, default=5.0, help="prediction horizon (s)")
    f.add_argument("--quick", action="store_true", help="light fit sizes")
    f.add_argument("--model-out", required=True)
    f.set_defaults(func=cmd_fit)

    i = sub.add_parser("info", help="print what a saved model holds (JSON)")
    i.add_argument("model")
    i.set_defaults(func=cmd_info)

    q = sub.add_parser("predict",
                       help="predict one track (or every track: --all) with a saved model")
    data_args(q)
    q.add_argument("--model", required=True)
    q.add_argument("--track-id", default=None)
    q.add_argument("--all", action="store_true",
                   help="every track (or every track observed at --t-now) in one batch, "
                        "written as JSON Lines or CSV (--format)")
    q.add_argument("--t-now", type=float, default=None,
                   help="prediction time (default: obs_s after the track's start)")
    q.add_argument("--out", default=None,
                   help="write the prediction set as JSON (with --all: JSON Lines or CSV, "
                        "see --format; default: stdout)")
    q.add_argument("--format", choices=PREDICT_FORMATS, default=None,
                   help="output of --all: jsonl (one prediction set per line) or csv (long "
                        "form, one row per track, candidate and step: track_id, t_now, "
                        "candidate, weight, atom, step, t, x, y, std, ...); default: csv when "
                        "--out ends in .csv, else jsonl")
    q.add_argument("--figure", default=None, help="write a PNG of the prediction")
    q.set_defaults(func=cmd_predict)

    a = sub.add_parser("ard", help="ARD length-scale relevance per feature set")
    data_args(a)
    a.add_argument("--out", default="out/ard")
    a.add_argument("--quick", action="store_true")
    a.set_defaults(func=cmd_ard)

    s = sub.add_parser("simulate", help="write the synthetic intersection as CSV + JSON")
    s.add_argument("--out", required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--n-train", type=int, default=218)
    s.add_argument("--n-test", type=int, default=55)
    s.set_defaults(func=cmd_simulate)

    b = sub.add_parser("bench", help="speed benchmark on fixed synthetic inputs (JSON)")
    b.add_argument("--json", default=None, help="also write the JSON to this file")
    b.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--device", default="cpu")
    b.add_argument("--dtype", choices=["float64", "float32"], default="float64")
    b.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    b.add_argument("--no-progress", action="store_true")
    b.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("bayes-casnsc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (BayesCasnscError, ValueError, TypeError, OSError) as exc:
        print(f"bayes-casnsc: error: {exc}", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
