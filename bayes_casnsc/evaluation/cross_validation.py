"""Evaluation protocols, track-level cross-validation and result tables (DESIGN sec. 10, 12).

Protocols
---------
``decision`` (the paper's): the observation window ends when the pedestrian first enters a
corner zone of the scene (the sample before lies outside every zone); ``obs_s`` observed,
``future_s`` predicted. Tracks that do not cover the window around that moment give no case.

``sliding``: a window every ``step_s`` seconds wherever ``obs_s + future_s`` are available and
the pedestrian is moving (mean observed speed >= ``min_speed``). Each case is ``turning`` when
the angle between the last observed heading (displacement over the last 0.5 s) and the future
displacement ``f(end) - p0`` is at least ``turn_deg`` (30 deg), else ``straight``.

Splits are K-fold by track (a track is never in both train and test) with a fixed seed.
Aggregates are means with 95% percentile-bootstrap intervals over test cases.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from . import metrics as M
from ..data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, DEFAULT_OBS_S, TrackSet, Window, as_trackset
from ..scene.scene import Scene

__all__ = [
    "Case", "decision_cases", "sliding_cases", "make_cases", "kfold_split", "evaluate_case",
    "score_cases",
    "EvaluationResult", "cross_validate", "evaluate_transfer", "PROTOCOLS", "METRIC_KEYS",
]

PROTOCOLS = ("decision", "sliding")
METRIC_KEYS = ("accuracy_pct", "mhd_m", "auc_m2", "time_s", "ade_m", "fde_m", "min_ade_m",
               "min_fde_m", "nll", "brier", "brier_min_fde_m")


@dataclass(frozen=True)
class Case:
    """One test case: a window of one track, with its stratum."""

    case_id: str
    track_id: Any
    window: Window
    stratum: str


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-9 or nb < 1e-9:
        return 0.0
    c = float(np.clip(a @ b / (na * nb), -1.0, 1.0))
    return float(np.degrees(np.arccos(c)))


def _turn_stratum(win: Window, turn_deg: float, dt: float) -> str:
    obs = win.observed.xy
    k = min(len(obs) - 1, int(round(0.5 / dt)))
    heading = obs[-1] - obs[-1 - k]
    disp = win.future.xy[-1] - obs[-1]
    return "turning" if _angle_deg(heading, disp) >= turn_deg else "straight"


def decision_cases(tracks: TrackSet, scene: Scene, obs_s: float = DEFAULT_OBS_S,
                   future_s: float = DEFAULT_FUTURE_S, dt: float = DEFAULT_DT,
                   turn_deg: float = 30.0) -> list[Case]:
    """Cases of the ``decision`` protocol (first entry into a corner zone)."""
    if scene is None:
        raise ValueError("the decision protocol needs a scene with corner zones; got None")
    cases = []
    for tr in as_trackset(tracks):
        tr = tr if tr.is_uniform(dt) else tr.resample(dt)
        zone = scene.map.corner_zone_index(tr.xy)  # (T,)
        inside = zone >= 0
        entries = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1
        if entries.size == 0:
            continue
        t_e = float(tr.t[entries[0]])
        try:
            win = tr.window(t_e, obs_s, future_s, dt)
        except ValueError:
            continue
        cases.append(Case(f"{tr.track_id}@{t_e:.1f}", tr.track_id, win,
                          _turn_stratum(win, turn_deg, dt)))
    return cases


def sliding_cases(tracks: TrackSet, obs_s: float = DEFAULT_OBS_S,
                  future_s: float = DEFAULT_FUTURE_S, dt: float = DEFAULT_DT,
                  step_s: float = 1.0, min_speed: float = 0.3, turn_deg: float = 30.0) -> list[Case]:
    """Cases of the ``sliding`` protocol, stratified ``straight`` / ``turning``."""
    cases = []
    for tr in as_trackset(tracks):
        tr = tr if tr.is_uniform(dt) else tr.resample(dt)
        t_now = tr.t[0] + obs_s
        while t_now + future_s <= tr.t[-1] + 1e-6:
            win = tr.window(t_now, obs_s, future_s, dt)
            obs = win.observed
            speed = np.linalg.norm(obs.xy[-1] - obs.xy[0]) / max(obs.duration, 1e-9)
            if speed >= min_speed:
                cases.append(Case(f"{tr.track_id}@{win.t_now:.1f}", tr.track_id, win,
                                  _turn_stratum(win, turn_deg, dt)))
            t_now += step_s
    return cases


def make_cases(protocol: str, tracks: TrackSet, scene: Scene | None, **kw) -> list[Case]:
    """Dispatch on the protocol name (``decision`` or ``sliding``)."""
    if protocol == "decision":
        return decision_cases(tracks, scene, **kw)
    if protocol == "sliding":
        return sliding_cases(tracks, **kw)
    raise ValueError(f"unknown protocol {protocol!r}; expected one of {PROTOCOLS}")


def kfold_split(ids: Sequence[Any], k: int = 5, seed: int = 0) -> list[tuple[list, list]]:
    """K folds over track ids: ``[(train_ids, test_ids)]``, a seeded permutation split evenly."""
    ids = list(ids)
    if not isinstance(k, (int, np.integer)) or k < 2:
        raise ValueError(f"folds must be an integer >= 2, got {k!r}")
    if len(ids) < k:
        raise ValueError(f"cannot split {len(ids)} tracks into {k} folds")
    perm = np.random.default_rng(seed).permutation(len(ids))
    parts = np.array_split(perm, k)
    out = []
    for f in range(k):
        test = set(parts[f].tolist())
        out.append(([ids[i] for i in range(len(ids)) if i not in test],
                    [ids[i] for i in sorted(test)]))
    return out


def evaluate_case(pred, case: Case) -> dict[str, Any]:
    """Per-case metrics of a :class:`~bayes_casnsc.prediction.PredictionSet`.

    Besides the paper's metrics: ``nll`` (per step, nats) of the true future under the
    predicted Gaussian mixture (:func:`~bayes_casnsc.metrics.mixture_nll`, std floor
    0.1 m), ``brier`` of the weights against the correct candidate
    (:func:`~bayes_casnsc.metrics.correct_candidate`), ``brier_min_fde_m``, and the
    ``(weight, hit)`` pairs of every candidate (``calib``) that ECE pools over cases.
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


@dataclass
class EvaluationResult:
    """Per-case records of a cross-validated comparison and their summaries.

    ``first_fold`` keeps the first fold's fitted models by method name, its training tracks
    (``"_train"``) and its test cases (``"_cases"``), for figures.
    """

    dataset: str
    protocol: str
    folds: int
    seed: int
    methods: list[str]
    records: list[dict] = field(default_factory=list)
    fit_time_s: dict[str, list[float]] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    first_fold: dict[str, Any] = field(default_factory=dict)

    @property
    def n_cases(self) -> int:
        return len({r["case_id"] for r in self.records})

    def strata(self) -> list[str]:
        return sorted({r["stratum"] for r in self.records})

    def summary(self, method: str, stratum: str | None = None, n_boot: int = 2000) -> dict:
        rows = [r for r in self.records if r["method"] == method
                and (stratum is None or r["stratum"] == stratum)]
        out: dict[str, Any] = {"method": method, "n_cases": len(rows)}
        ci = {}
        for key in METRIC_KEYS:
            vals = np.array([r[key] for r in rows], dtype=np.float64)
            if vals.size == 0:
                out[key] = None
                continue
            s = M.summarize(vals, n_boot=n_boot, seed=self.seed)
            out[key] = s["mean"]
            ci[key] = s["ci95"]
        pairs = [r.get("calib", []) for r in rows]
        if rows and all(pairs):
            out["ece"], ci["ece"] = self._ece(pairs, n_boot)
        else:
            out["ece"] = None
        out["ci95"] = ci
        fits = self.fit_time_s.get(method, [])
        out["fit_time_s"] = float(np.mean(fits)) if fits else None
        return out

    def _ece(self, pairs: list, n_boot: int) -> tuple[float, list[float]]:
        """ECE over the pooled ``(weight, hit)`` pairs of all cases, with a case bootstrap."""
        conf = [np.array([w for w, _ in p]) for p in pairs]
        hit = [np.array([h for _, h in p], dtype=float) for p in pairs]
        ece = M.expected_calibration_error(np.concatenate(conf), np.concatenate(hit))
        rng = np.random.default_rng(self.seed)
        boots = []
        for _ in range(min(n_boot, 500)):
            idx = rng.integers(0, len(pairs), len(pairs))
            boots.append(M.expected_calibration_error(np.concatenate([conf[i] for i in idx]),
                                                      np.concatenate([hit[i] for i in idx])))
        return float(ece), [float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))]

    def reliability(self, method: str, stratum: str | None = None):
        """``(confidences, hits)`` pooled over the cases of one method (reliability diagram)."""
        rows = [r for r in self.records if r["method"] == method
                and (stratum is None or r["stratum"] == stratum)]
        pairs = [p for r in rows for p in r.get("calib", [])]
        return (np.array([w for w, _ in pairs]), np.array([h for _, h in pairs], dtype=bool))

    def table(self) -> dict:
        """The results-contract JSON (DESIGN sec. 12), strata as an extra field."""
        rows = []
        strata = self.strata()
        for m in self.methods:
            row = self.summary(m)
            if self.protocol == "sliding" or len(strata) > 1:
                row["strata"] = {s: self.summary(m, s) for s in strata}
            rows.append(row)
        return {"dataset": self.dataset, "protocol": self.protocol, "n_cases": self.n_cases,
                "folds": self.folds, "seed": self.seed, "rows": rows,
                "skipped": list(self.skipped)}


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
    max_cases_per_fold : optional cap (a seeded subset), for quick runs

    Returns
    -------
    EvaluationResult
    """
    tracks = as_trackset(tracks)
    cases = make_cases(protocol, tracks, scene, **dict(case_kwargs or {}))
    if not cases:
        raise ValueError(f"the {protocol!r} protocol found no test cases in {len(tracks)} tracks")
    by_track: dict[Any, list[Case]] = {}
    for c in cases:
        by_track.setdefault(c.track_id, []).append(c)
    res = EvaluationResult(dataset=dataset, protocol=protocol, folds=folds, seed=seed,
                           methods=list(methods))
    splits = kfold_split(tracks.ids, folds, seed)
    rng = np.random.default_rng(seed)
    bar = tqdm(total=folds * len(methods), desc=f"{protocol} CV", disable=not progress)
    for f, (train_ids, test_ids) in enumerate(splits):
        train = tracks.subset(train_ids)
        fold_cases = [c for tid in test_ids for c in by_track.get(tid, [])]
        if max_cases_per_fold is not None and len(fold_cases) > max_cases_per_fold:
            pick = np.sort(rng.choice(len(fold_cases), max_cases_per_fold, replace=False))
            fold_cases = [fold_cases[i] for i in pick]
        for name, factory in methods.items():
            t0 = time.perf_counter()
            model = factory().fit(train, scene)
            res.fit_time_s.setdefault(name, []).append(time.perf_counter() - t0)
            if f == 0:
                res.first_fold[name] = model
            res.records += score_cases(model, name, f, fold_cases, scene)
            bar.update(1)
        if f == 0:
            res.first_fold["_train"] = train
            res.first_fold["_cases"] = fold_cases
    bar.close()
    return res


def evaluate_transfer(
    methods: Mapping[str, Callable[[], Any]],
    train: TrackSet, train_scene: Scene | None,
    test: TrackSet, test_scene: Scene | None,
    protocol: str = "decision", dataset: str = "transfer", seed: int = 0,
    progress: bool = False,
) -> EvaluationResult:
    """Fit every method on one scene and evaluate it on another (transfer; no folds).

    ``folds`` of the result is 1; intervals are bootstrap intervals over the test cases.
    """
    cases = make_cases(protocol, as_trackset(test), test_scene)
    if not cases:
        raise ValueError(f"the {protocol!r} protocol found no test cases in the target tracks")
    res = EvaluationResult(dataset=dataset, protocol=protocol, folds=1, seed=seed,
                           methods=list(methods))
    for name, factory in tqdm(methods.items(), desc="transfer", disable=not progress):
        t0 = time.perf_counter()
        model = factory().fit(as_trackset(train), train_scene)
        res.fit_time_s[name] = [time.perf_counter() - t0]
        res.records += score_cases(model, name, 0, cases, test_scene)
    return res


def table_markdown(table: Mapping[str, Any]) -> str:
    """A Markdown rendering of :meth:`EvaluationResult.table` (means with 95% intervals)."""
    cols = [("accuracy_pct", "Accuracy (%)", 1), ("mhd_m", "MHD (m)", 2),
            ("auc_m2", "AUC (m²)", 1), ("ade_m", "ADE (m)", 2), ("fde_m", "FDE (m)", 2),
            ("nll", "NLL", 2), ("brier", "Brier", 3), ("ece", "ECE", 3), ("time_s", "Time (s)", 4)]

    def fmt(row, key, nd):
        v = row.get(key)
        if v is None:
            return "–"
        lo, hi = row.get("ci95", {}).get(key, (None, None))
        if lo is None:
            return f"{v:.{nd}f}"
        return f"{v:.{nd}f} [{lo:.{nd}f}, {hi:.{nd}f}]"

    def block(rows, title):
        head = "| Method | n | " + " | ".join(c[1] for c in cols) + " |"
        sep = "|---|---|" + "---|" * len(cols)
        lines = [f"**{title}**", "", head, sep]
        for r in rows:
            lines.append(f"| {r['method']} | {r['n_cases']} | "
                         + " | ".join(fmt(r, k, nd) for k, _, nd in cols) + " |")
        return "\n".join(lines)

    split = (f"{table['folds']}-fold track-level CV (seed {table['seed']})" if table["folds"] > 1
             else "fitted on the source, tested on every target case")
    out = [f"Dataset `{table['dataset']}`, protocol `{table['protocol']}`, {split}, "
           f"{table['n_cases']} cases; mean [95% bootstrap CI].", ""]
    out.append(block(table["rows"], "all cases"))
    strata = sorted({s for r in table["rows"] for s in r.get("strata", {})})
    for s in strata:
        out += ["", block([r["strata"][s] for r in table["rows"] if s in r.get("strata", {})],
                          f"stratum: {s}")]
    if table.get("skipped"):
        out += ["", "Skipped: " + "; ".join(table["skipped"])]
    return "\n".join(out) + "\n"
