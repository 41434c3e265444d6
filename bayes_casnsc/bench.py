"""The speed benchmark behind ``bayes-casnsc bench``: fixed, seeded inputs; figures as JSON.

Everything is measured in one process on the same fitted model and the same inputs:

* ``predict_single_ms``: median wall time of :meth:`CASNSC.predict` over single decision
  cases (after a warm-up); ``predict_single_ms_fast`` with fast variances;
  ``predict_single_stages_ms`` the median of each stage over the same calls (a profile);
* ``predict_batch_ms_per_ped``: :meth:`CASNSC.predict_batch` on batches of 1, 64 and 1024
  observed sliding-protocol windows (cycled from the test tracks), wall time per pedestrian;
  ``predict_batch_stages_ms_per_ped`` splits the largest batch into its stages (a profile);
  ``predict_batch_ms_per_ped_fast`` and ``predict_batch_stages_ms_per_ped_fast`` the same
  with fast variances (``variance="fast"``, the default rank);
* ``speedup_vs_gpytorch_loop``: the median time of the step-by-step prediction with the stock
  gpytorch models (:func:`~bayes_casnsc.casnsc.reference.gpytorch_reference_predict`) over
  the median of the fast path, on the same single cases (``..._batched``: over the
  per-pedestrian time of the largest batch); ``max_abs_diff_vs_gpytorch_m`` checks they agree;
* ``rollout_engine_ms``: the rollout stage alone
  (:func:`~bayes_casnsc.casnsc.rollout.rollout_entries`) of a fixed set of candidate rows,
  on numpy and on torch, per number of rows (median ms per call): where the two cross is
  :data:`~bayes_casnsc.casnsc.rollout.NUMPY_MAX_ROWS` (``rollout_numpy_max_rows``);
* ``fit_s``: :meth:`CASNSC.fit` per feature set on the default synthetic dataset (218
  training tracks); ``fit_s_scaling``: CASNSC-3 fits on 1x, 4x and 16x as many tracks, and
  their ratio to 1x;
* ``peak_rss_mb``: the process's peak resident memory (``ru_maxrss``), read before the
  cross-validation below (its worker processes are not counted in any case);
* ``fast_variance``: the fast predictive variances (``GPBank(variance="fast")``, a low-rank
  cache of ``A^{-1}``, :mod:`~bayes_casnsc.patterns.lowrank`) against the exact ones on the
  same model and windows, per rank: variance, path, weight, std and mixture-NLL differences,
  and the per-pedestrian time of the source-likelihood stage
  (:func:`fast_variance_figures`); ``fast_var_max_path_err_m`` and ``fast_var_max_weight_err``
  are its path and weight differences at the default rank
  (:data:`~bayes_casnsc.patterns.bank.DEFAULT_FAST_RANKS`);
* ``reproduce_quick_s``: wall time of a small ``reproduce --quick``-like cross-validation
  (:func:`~bayes_casnsc.evaluation.cross_validate` of rows of
  :func:`~bayes_casnsc.methods.standard_methods` with the quick sizes, decision protocol, fixed
  tracks, folds and seed) with ``jobs=1`` and ``jobs=2`` (``jobs2`` includes starting the two
  worker processes), and ``speedup`` = ``jobs1 / jobs2``.

This is a benchmark that reports, not a test that asserts: compare figures only between runs
on the same machine (the JSON records the device, thread count and versions).
"""

from __future__ import annotations

import contextlib
import gc
import platform
import resource
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from .patterns.bank import DEFAULT_FAST_RANKS
from .validation import check_bool, check_choice, check_number

__all__ = ["fast_variance_figures", "run_benchmark"]

_DTYPES = {"float64": torch.float64, "float32": torch.float32}

#: CASNSC parameters of ``--quick``. Smaller than :data:`bayes_casnsc.methods.QUICK`: the
#: quick benchmark is a smoke run (four CASNSC-3 fits) whose timings nobody compares, so it
#: only needs a model of the usual shape, not one whose predictions are worth scoring.
_SMOKE_FIT = dict(n_atoms=12, gp_iters=10, max_points_per_gp=100, dict_max_iter=40)


@dataclass(frozen=True)
class _Sizes:
    """The data and batch sizes of one benchmark run."""

    n_train: int
    n_test: int
    batch_sizes: tuple[int, ...]
    feature_sets: tuple[str, ...]
    scale_base: int
    scales: tuple[int, ...]
    n_ref: int
    cv_tracks: int
    cv_folds: int
    cv_rows: tuple[str, ...]
    cv_max_cases: int | None
    fv_windows: int
    fv_ranks: tuple[int, ...]
    fv_batch: int
    engine_rows: tuple[int, ...]

    @classmethod
    def of(cls, quick: bool) -> _Sizes:
        if quick:
            return cls(60, 20, (1, 8, 32), ("casnsc3",), 30, (1, 2, 4), 2,
                       40, 2, ("CVM", "ASNSC"), 10, 32, (16, 96), 32, (4, 8))
        return cls(218, 55, (1, 64, 1024), ("asnsc", "casnsc1", "casnsc2", "casnsc3"), 218,
                   (1, 4, 16), 5, 120, 3, ("CVM", "ASNSC", "CASNSC-3", "B-CASNSC-3"), None,
                   200, (8, 16, 32, 64, 96, 128), 256, (4, 16, 32, 64, 96, 128, 256))


def _decision_windows(tracks, limit: int):
    out = []
    for tr in tracks:
        try:
            out.append(tr.window(tr.info["decision_time"]))
        except (KeyError, ValueError):
            continue
        if len(out) == limit:
            break
    return out


def _header(quick: bool, seed: int, device: str, dtype: str, n_train: int) -> dict[str, Any]:
    return {
        "quick": quick, "seed": seed, "device": str(torch.device(device)), "dtype": dtype,
        "threads": torch.get_num_threads(), "torch": torch.__version__,
        "python": platform.python_version(), "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "n_train": n_train,
    }


def _fit_models(ds, feature_sets, fit_kw, bar) -> tuple[dict, dict[str, float]]:
    """One CASNSC per feature set on the training tracks, and the fit times."""
    from .casnsc import CASNSC

    fit_s, models = {}, {}
    for name in feature_sets:
        t0 = time.perf_counter()
        models[name] = CASNSC(feature_set=name, **fit_kw).fit(ds.train, ds.scene)
        fit_s[name] = time.perf_counter() - t0
        bar.update(1)
    return models, fit_s


def _bank_figures(model, tdt, device) -> dict[str, Any]:
    """Time to build the GP bank (after a first build), pattern count and size."""
    model.gp_bank(tdt, device)  # built once after fit; its cost is reported separately
    t0 = time.perf_counter()
    model.clear_cache()
    model.gp_bank(tdt, device)
    return {"bank_build_s": time.perf_counter() - t0, "n_gp_patterns": len(model.gps_),
            "max_points_per_gp": int(max(gp.n for gp in model.gps_.values()))}


def _single_figures(model, wins, scene, variance: str = "exact") -> tuple[float, dict]:
    """Median wall time (ms) of single predictions, after a warm-up on the first three:
    :meth:`CASNSC.predict` (its batch of one, unpacked), with ``variance``; and the median of
    each stage of :meth:`CASNSC.predict_batch`'s own ``timing`` over the same calls (ms)."""
    def one(w):
        b = model.predict_batch([w.observed], scene, [w.t_now], variance=variance)
        return b.prediction_set(0, model.method), b.timing

    for w in wins[:3]:
        one(w)
    single, stages = [], {}
    for w in wins:
        t0 = time.perf_counter()
        _, timing = one(w)
        single.append(time.perf_counter() - t0)
        for k, v in timing.items():
            stages.setdefault(k, []).append(v)
    return 1e3 * float(np.median(single)), {k: 1e3 * float(np.median(v))
                                            for k, v in stages.items()}


def _batch_figures(model, cases, scene, batch_sizes, tdt, device) -> dict[str, Any]:
    """Per-pedestrian batch times and the stages of the largest batch, with exact and with
    fast variances (``..._fast``), and float32 beside them."""
    out: dict[str, Any] = {}
    for variance, suffix in (("exact", ""), ("fast", "_fast")):
        per_ped, stages = {}, {}
        for P in batch_sizes:
            sel = [cases[i % len(cases)] for i in range(P)]
            obs = [c.window.observed for c in sel]
            tn = [c.window.t_now for c in sel]
            kw = dict(device=device, dtype=tdt, variance=variance)
            model.predict_batch(obs[:min(P, 4)], scene, tn[:min(P, 4)], **kw)
            reps = 5 if P == 1 else (3 if P <= 64 else 1)
            times = []
            for _ in range(reps):
                t0 = time.perf_counter()
                b = model.predict_batch(obs, scene, tn, **kw)
                times.append(time.perf_counter() - t0)
            per_ped[str(P)] = 1e3 * float(np.median(times)) / P
            stages = {k: 1e3 * v / P for k, v in b.timing.items()}
        out["predict_batch_ms_per_ped" + suffix] = per_ped
        out["predict_batch_stages_ms_per_ped" + suffix] = stages
    if tdt == torch.float64:  # the same largest batch in float32, for comparison
        model.predict_batch(obs[:4], scene, tn[:4], device=device, dtype=torch.float32)
        t0 = time.perf_counter()
        model.predict_batch(obs, scene, tn, device=device, dtype=torch.float32)
        out["predict_batch_ms_per_ped_float32"] = {str(P): 1e3 * (time.perf_counter() - t0) / P}
    return out


def _engine_figures(model, cases, scene, rows: Sequence[int]) -> dict[str, Any]:
    """Median ms of one rollout of ``r`` candidate rows on each engine: entries of four rows
    (the bank's GPs in turn), one pedestrian per row (sliding windows in turn)."""
    from .casnsc import batch as B
    from .casnsc.rollout import NUMPY_MAX_ROWS, rollout_entries
    from .features import get_feature_set

    fs = get_feature_set(model.feature_set)
    bank = model.gp_bank()
    H = int(round(model.horizon_s / model.dt))
    out: dict[str, Any] = {}
    for r in rows:
        c = min(4, r)
        E = -(-r // c)
        sel = [cases[i % len(cases)].window for i in range(E * c)]
        obs = B.observe([w.observed for w in sel], fs, scene, [w.t_now for w in sel],
                        dt=model.dt, obs_s=model.obs_s, min_speed=model.min_speed,
                        dtype=torch.float64, device=torch.device("cpu"),
                        heading_prior=model._heading_prior, speed_rule=model.rollout_rule)
        ped = np.arange(E * c).reshape(E, c)
        kw = dict(dtype=torch.float64)
        args = (bank.subset(np.arange(E) % bank.G, gather=False),
                fs.batch_program(scene, obs.t_now, torch.float64, "cpu"),
                torch.as_tensor(obs.xy[:, -1][ped], **kw), torch.as_tensor(ped),
                torch.as_tensor(obs.speed[ped], **kw), torch.as_tensor(obs.start[ped], **kw),
                H, model.dt)
        fig = {}
        with torch.inference_mode():
            for engine in ("numpy", "torch"):
                rollout_entries(*args, heading_prior=model._heading_prior, engine=engine)
                times = []
                for _ in range(max(3, 60 // r)):
                    t0 = time.perf_counter()
                    rollout_entries(*args, heading_prior=model._heading_prior, engine=engine)
                    times.append(time.perf_counter() - t0)
                fig[engine] = 1e3 * float(np.median(times))
        out[str(E * c)] = fig
    return {"rollout_engine_ms": out, "rollout_numpy_max_rows": NUMPY_MAX_ROWS}


def _reference_figures(model, wins, scene, batch_ms_per_ped: float) -> dict[str, Any]:
    """The step-by-step gpytorch prediction against the fast path on the same cases."""
    from .casnsc.reference import gpytorch_reference_predict

    ref_t, fast_t, diff = [], [], 0.0
    for w in wins:
        t0 = time.perf_counter()
        ref = gpytorch_reference_predict(model, w.observed, scene, w.t_now)
        ref_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        fast = model.predict(w.observed, scene, w.t_now)
        fast_t.append(time.perf_counter() - t0)
        diff = max(diff, float(np.abs(ref.paths - fast.paths).max()))
    return {
        "gpytorch_loop_ms": 1e3 * float(np.median(ref_t)),
        "speedup_vs_gpytorch_loop": float(np.median(ref_t) / np.median(fast_t)),
        # the same loop against the per-pedestrian cost of the largest batch
        "speedup_vs_gpytorch_loop_batched": float(1e3 * np.median(ref_t) / batch_ms_per_ped),
        "max_abs_diff_vs_gpytorch_m": diff,
    }


@contextlib.contextmanager
def _bank_in_use(model, bank):
    """Predict with ``bank`` (e.g. a fast-variance bank built with a scheme that
    ``predict_batch(variance="fast")`` does not take) instead of the model's cached one: the
    bank stands in the fitted state's cache under the exact float64 CPU key for the
    duration, and the cached bank is put back on exit."""
    cache = model.state_.cache.banks
    key = (torch.float64, str(torch.device("cpu")), "exact", None)
    saved = cache.pop(key, None)
    keys = sorted(model.gps_)
    index = {k: g for g, k in enumerate(keys)}
    uni = [k for k in range(model.n_atoms_) if (k, k) in model.gps_]
    cache[key] = (bank, index, uni, bank.subset([index[(k, k)] for k in uni]))
    try:
        yield
    finally:
        cache.pop(key, None)
        if saved is not None:
            cache[key] = saved


def _padded(t, J: int, fill: float = 0.0) -> np.ndarray:
    """``(P, j, ...)`` tensor -> ``(P, J, ...)`` array (slots past ``j`` filled)."""
    a = t.detach().cpu().double().numpy()
    pad = [(0, 0), (0, J - a.shape[1])] + [(0, 0)] * (a.ndim - 2)
    return np.pad(np.nan_to_num(a), pad, constant_values=fill)


def _prediction_errors(fast, ref, future: np.ndarray) -> dict[str, Any]:
    """Differences between two batch predictions of the same windows (``ref`` exact)."""
    from .evaluation.metrics import mixture_nll

    J = max(fast.paths.shape[1], ref.paths.shape[1])
    mask = _padded(fast.mask, J).astype(bool) & _padded(ref.mask, J).astype(bool)
    dp = np.linalg.norm(_padded(fast.paths, J) - _padded(ref.paths, J), axis=-1).max(-1)
    sf, se = _padded(fast.std, J, 1.0), _padded(ref.std, J, 1.0)
    dstd = np.abs(sf - se) / np.maximum(se, 1e-12)
    nll = [mixture_nll(_padded(b.paths, J), _padded(b.std, J, 1.0), _padded(b.weights, J),
                       future) for b in (fast, ref)]
    atoms_f, atoms_e = _padded(fast.atoms, J, -1), _padded(ref.atoms, J, -1)
    dnll = nll[0] - nll[1]
    return {
        "path_max_m": float(np.where(mask, dp, 0.0).max()),
        "weight_max": float(np.abs(_padded(fast.weights, J) - _padded(ref.weights, J)).max()),
        "std_rel_max": float(np.where(mask[..., None], dstd, 0.0).max()),
        "nll_mean_diff": float(dnll.mean()), "nll_max_abs_diff": float(np.abs(dnll).max()),
        "source_changes": int((fast.source_atom != ref.source_atom).sum()),
        "candidate_changes": int((atoms_f != atoms_e).any(1).sum()),
    }


def _source_variance_errors(exact_bank, fast_bank, model, obs,
                            chunk: int = 512) -> dict[str, float]:
    """Latent variances of every observed sample under every unitary pattern (the inputs of
    the source likelihoods, eq. 3), fast against exact (``chunk`` samples at a time)."""
    keys = sorted(model.gps_)
    g = [i for i, k in enumerate(keys) if k[0] == k[1]]
    ent_e, ent_f = exact_bank.subset(g), fast_bank.subset(g)
    noise = ent_e.noise[:, None, :]
    X = obs.X[obs.mask]  # (M, d)
    rel = lat = ab = 0.0
    for a in range(0, X.shape[0], chunk):
        x = X[a:a + chunk].expand(len(g), -1, -1)
        _, ve = ent_e.predict(x)
        _, vf = ent_f.predict(x)
        d = (vf - ve).abs()
        rel = max(rel, float((d / (ve + noise)).max()))
        lat = max(lat, float((d / ve).max()))
        ab = max(ab, float(d.max()))
    return {"var_rel_max": rel, "latent_var_rel_max": lat, "var_abs_max": ab}


def _source_ms_per_ped(model, banks: dict, obs, tn, scene, reps: int) -> dict[str, float]:
    """Per-pedestrian time (ms) of the source-likelihood stage of ``predict_batch`` with each
    bank: the minimum over ``reps`` rounds, the banks interleaved within each round (so that
    a load beside the benchmark slows them alike; the minimum is the least disturbed run)."""
    times: dict[str, list[float]] = {name: [] for name in banks}
    for _ in range(reps):
        for name, bank in banks.items():
            with _bank_in_use(model, bank):
                b = model.predict_batch(obs, scene, tn)
            times[name].append(b.timing["source_s"])
    return {name: 1e3 * min(t) / len(obs) for name, t in times.items()}


def fast_variance_figures(model, windows: Sequence, scene, ranks: Sequence[int],
                          batch: int = 256, scheme: str = "eig",
                          reps: int = 3) -> dict[str, Any]:
    """Fast predictive variances against the exact ones, per rank of the low-rank cache.

    The model predicts ``windows`` (:class:`~bayes_casnsc.data.tracks.Window`, with their
    futures) once with the exact bank and once per rank ``r`` with
    ``GPBank(variance="fast", rank=r, scheme=scheme)`` (float64, CPU; Pleiss et al. 2018
    for LOVE, :mod:`~bayes_casnsc.patterns.lowrank` for the schemes). The means, hence the
    rollouts of a given candidate, are the same; the variances change the likelihoods (the
    source atom, the candidates and their weights) and the positional std.

    Parameters
    ----------
    model : a fitted CASNSC
    windows : sequence of ``W`` Windows (observations and futures of the same horizon)
    scene : the scene of the model's feature set (or None)
    ranks : the ranks ``r`` to try
    batch : pedestrians of the timed batch (the windows cycled to ``batch``)
    scheme : ``"eig"``, ``"truncated"`` or ``"lanczos"``
    reps : timed rounds (each bank once per round; the minimum is reported)

    Returns
    -------
    dict with ``scheme``, ``n_windows``, ``batch``, ``source_ms_per_ped_exact`` (the
    source-likelihood stage per pedestrian at ``batch``, exact bank), ``bank_build_s_exact``
    and ``ranks``: for each ``str(r)``:

    * ``var_rel_max``: ``max |s_f^2 - s_e^2| / (s_e^2 + sigma_n^2)`` (the predictive variance
      of eq. 3) over the observed samples under every unitary pattern;
      ``latent_var_rel_max`` the same over ``s_e^2``, ``var_abs_max`` absolute;
    * ``path_max_m``: max distance between the candidate paths of the same slot (real in
      both; nonzero only where the candidates themselves changed: ``source_changes``,
      ``candidate_changes`` count the windows whose source atom or candidate list differ);
    * ``weight_max``: max ``|w_f - w_e|`` (every slot); ``std_rel_max``: max relative
      positional-std difference (slots real in both);
    * ``nll_mean_diff`` and ``nll_max_abs_diff``: mixture NLL (nats per step, floor 0.1 m,
      :func:`~bayes_casnsc.evaluation.metrics.mixture_nll`) fast minus exact;
    * ``source_ms_per_ped``, ``speedup_source`` (exact / fast), ``bank_build_s``.
    """
    from .casnsc import batch as B
    from .features import get_feature_set
    from .patterns import GPBank

    if not windows:
        raise ValueError("fast_variance_figures needs at least one window")
    obs = [w.observed for w in windows]
    tn = [w.t_now for w in windows]
    future = np.stack([w.future.xy for w in windows])  # (W, H, 2)
    posteriors = [model.gps_[k] for k in sorted(model.gps_)]
    t0 = time.perf_counter()
    banks = {"exact": GPBank(posteriors)}
    build = {"exact": time.perf_counter() - t0}
    for r in ranks:
        t0 = time.perf_counter()
        banks[str(int(r))] = GPBank(posteriors, variance="fast", rank=int(r), scheme=scheme)
        build[str(int(r))] = time.perf_counter() - t0
    fs = get_feature_set(model.feature_set)
    ob = B.observe(obs, fs, scene, tn, dt=model.dt, obs_s=model.obs_s,
                   min_speed=model.min_speed, dtype=torch.float64, device="cpu",
                   heading_prior=model._heading_prior)
    preds = {}
    for name, bank in banks.items():
        with _bank_in_use(model, bank):
            preds[name] = model.predict_batch(obs, scene, tn)
    big = [obs[i % len(obs)] for i in range(batch)]
    big_t = [tn[i % len(tn)] for i in range(batch)]
    ms = _source_ms_per_ped(model, banks, big, big_t, scene, reps)
    out: dict[str, Any] = {"scheme": scheme, "n_windows": len(windows), "batch": batch,
                           "source_ms_per_ped_exact": ms["exact"],
                           "bank_build_s_exact": build["exact"], "ranks": {}}
    for name in banks:
        if name == "exact":
            continue
        fig = _source_variance_errors(banks["exact"], banks[name], model, ob)
        fig.update(_prediction_errors(preds[name], preds["exact"], future))
        fig.update(source_ms_per_ped=ms[name], speedup_source=ms["exact"] / ms[name],
                   bank_build_s=build[name])
        out["ranks"][name] = fig
    return out


def _scaling_figures(seed: int, scale_base: int, scales, fit_kw, bar) -> dict[str, Any]:
    """CASNSC-3 fit times on ``scale_base * s`` tracks for each ``s`` of ``scales``."""
    from .casnsc import CASNSC
    from .data.synthetic import make_dataset

    scaling = {}
    for s in scales:
        big = make_dataset(seed=seed + 1000, n_train=scale_base * s, n_test=1)
        t0 = time.perf_counter()
        CASNSC(feature_set="casnsc3", **fit_kw).fit(big.train, big.scene)
        scaling[f"{s}x"] = time.perf_counter() - t0
        bar.update(1)
    return {"fit_s_scaling": scaling,
            "fit_s_scaling_tracks": {f"{s}x": scale_base * s for s in scales},
            "fit_s_scaling_ratio": scaling[f"{scales[-1]}x"] / scaling["1x"]}


def _cv_figures(ds, seed: int, sz: _Sizes, bar) -> dict[str, Any]:
    """Wall time of the same cross-validation with ``jobs=1`` and ``jobs=2``.

    The first ``sz.cv_tracks`` training tracks, the rows ``sz.cv_rows`` of the quick
    :func:`~bayes_casnsc.methods.standard_methods`, ``sz.cv_folds`` folds with ``seed``, the
    decision protocol and at most ``sz.cv_max_cases`` cases per fold.
    """
    from .evaluation import cross_validate
    from .methods import standard_methods

    rows, _ = standard_methods(quick=True, seed=seed, scene_available=ds.scene is not None)
    methods = {name: rows[name] for name in sz.cv_rows}
    tracks = ds.train[:sz.cv_tracks]
    times = {}
    for jobs in (1, 2):
        t0 = time.perf_counter()
        cross_validate(methods, tracks, ds.scene, protocol="decision", folds=sz.cv_folds,
                       seed=seed, dataset="bench", max_cases_per_fold=sz.cv_max_cases,
                       jobs=jobs)
        times[f"jobs{jobs}"] = time.perf_counter() - t0
        bar.update(1)
    times["speedup"] = times["jobs1"] / times["jobs2"]
    return {"reproduce_quick_s": times}


def run_benchmark(quick: bool = False, seed: int = 0, device: str = "cpu",
                  dtype: str = "float64", threads: int | None = None,
                  progress: bool = True) -> dict[str, Any]:
    """Run the benchmark and return its figures (see the module docstring).

    Parameters
    ----------
    quick : small sizes (CI smoke run): 60 training tracks, batches of 1/8/32, scaling at
        1x/2x/4x of 30 tracks, one feature set fitted, a cross-validation of CVM and ASNSC on
        40 tracks (2 folds, 10 cases each) for ``reproduce_quick_s``, ``fast_variance`` at
        ranks 16 and 96 on 32 windows (non-quick: ranks 8 to 128 on 200 windows, timed at a
        batch of 256)
    seed : seed of the synthetic data and the models
    device : torch device of the prediction path
    dtype : ``"float64"`` or ``"float32"`` for the prediction path
    threads : torch intra-op threads (default: torch's default)
    """
    from .data.synthetic import make_dataset
    from .evaluation.protocols import sliding_cases

    check_bool("quick", quick)
    check_choice("dtype", dtype, sorted(_DTYPES))
    if threads is not None:
        check_number("threads", threads, 1, integer=True, strict=False)
        torch.set_num_threads(threads)
    tdt = _DTYPES[dtype]
    sz = _Sizes.of(quick)
    fit_kw: dict[str, Any] = dict(seed=seed, **(_SMOKE_FIT if quick else {}))

    out = _header(quick, seed, device, dtype, sz.n_train)
    ds = make_dataset(seed=seed, n_train=sz.n_train, n_test=sz.n_test)
    bar = tqdm(total=len(sz.feature_sets) + len(sz.scales) + 7, desc="bench",
               disable=not progress)
    models, out["fit_s"] = _fit_models(ds, sz.feature_sets, fit_kw, bar)
    model = models["casnsc3"]
    out.update(_bank_figures(model, tdt, device))
    wins = _decision_windows(ds.test, 30)
    out["predict_single_ms"], out["predict_single_stages_ms"] = _single_figures(
        model, wins, ds.scene)
    out["predict_single_ms_fast"], _ = _single_figures(model, wins, ds.scene, "fast")
    bar.update(1)
    out.update(_batch_figures(model, sliding_cases(ds.test), ds.scene, sz.batch_sizes, tdt,
                              device))
    bar.update(1)
    out.update(_reference_figures(model, wins[:sz.n_ref], ds.scene,
                                  out["predict_batch_ms_per_ped"][str(sz.batch_sizes[-1])]))
    out.update(_engine_figures(model, sliding_cases(ds.test), ds.scene, sz.engine_rows))
    bar.update(1)
    fv_wins = [c.window for c in sliding_cases(ds.test)[:sz.fv_windows]]
    fv = out["fast_variance"] = fast_variance_figures(model, fv_wins, ds.scene, sz.fv_ranks,
                                                      batch=sz.fv_batch)
    at_default = fv["ranks"][str(DEFAULT_FAST_RANKS[fv["scheme"]])]
    out["fast_var_max_path_err_m"] = at_default["path_max_m"]
    out["fast_var_max_weight_err"] = at_default["weight_max"]
    bar.update(1)
    # fit-time scaling with the number of training tracks (the prediction models are freed
    # first, so peak_rss_mb is the larger of the two phases, not their sum)
    del models, model
    gc.collect()
    out.update(_scaling_figures(seed, sz.scale_base, sz.scales, fit_kw, bar))
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    bar.update(1)
    out.update(_cv_figures(ds, seed, sz, bar))  # after peak_rss_mb: comparable to earlier runs
    bar.close()
    return out
