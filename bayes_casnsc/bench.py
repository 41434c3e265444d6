"""The speed benchmark behind ``bayes-casnsc bench``: fixed, seeded inputs; figures as JSON.

Everything is measured in one process on the same fitted model and the same inputs:

* ``predict_single_ms``: median wall time of :meth:`CASNSC.predict` over single decision
  cases (after a warm-up);
* ``predict_batch_ms_per_ped``: :meth:`CASNSC.predict_batch` on batches of 1, 64 and 1024
  observed sliding-protocol windows (cycled from the test tracks), wall time per pedestrian;
  ``predict_batch_stages`` splits the largest batch into its stages (a profile);
* ``speedup_vs_gpytorch_loop``: the median time of the step-by-step gpytorch evaluation of
  Algorithm 1 (:func:`~bayes_casnsc.rollout.gpytorch_reference_predict`) over the median
  of the fast path, on the same single cases (``..._batched``: over the per-pedestrian time
  of the largest batch); ``max_abs_diff_vs_gpytorch_m`` checks they agree;
* ``fit_s``: :meth:`CASNSC.fit` per feature set on the default synthetic dataset (218
  training tracks); ``fit_s_scaling``: CASNSC-3 fits on 1x, 4x and 16x as many tracks, and
  their ratio to 1x;
* ``peak_rss_mb``: the process's peak resident memory (``ru_maxrss``).

This is a benchmark that reports, not a test that asserts: compare figures only between runs
on the same machine (the JSON records the device, thread count and versions).
"""

from __future__ import annotations

import gc
import platform
import resource
import time
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

__all__ = ["run_benchmark"]

_DTYPES = {"float64": torch.float64, "float32": torch.float32}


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


def run_benchmark(quick: bool = False, seed: int = 0, device: str = "cpu",
                  dtype: str = "float64", threads: int | None = None,
                  progress: bool = True) -> dict[str, Any]:
    """Run the benchmark and return its figures (see the module docstring).

    Parameters
    ----------
    quick : small sizes (CI smoke run): 60 training tracks, batches of 1/8/32, scaling at
        1x/2x/4x of 30 tracks, one feature set fitted
    seed : seed of the synthetic data and the models
    device : torch device of the prediction path
    dtype : ``"float64"`` or ``"float32"`` for the prediction path
    threads : torch intra-op threads (default: torch's default)
    """
    from .data.synthetic import make_dataset
    from .evaluation.cross_validation import sliding_cases
    from .casnsc.estimator import CASNSC
    from .rollout import gpytorch_reference_predict

    if dtype not in _DTYPES:
        raise ValueError(f"dtype must be one of {sorted(_DTYPES)}, got {dtype!r}")
    if threads is not None:
        if not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads must be a positive integer, got {threads!r}")
        torch.set_num_threads(threads)
    tdt = _DTYPES[dtype]
    n_train = 60 if quick else 218
    n_test = 20 if quick else 55
    fit_kw: dict[str, Any] = dict(seed=seed)
    if quick:
        fit_kw.update(n_atoms=12, gp_iters=10, max_points_per_gp=100, dict_max_iter=40)
    batch_sizes = (1, 8, 32) if quick else (1, 64, 1024)
    feature_sets = ("casnsc3",) if quick else ("asnsc", "casnsc1", "casnsc2", "casnsc3")
    scale_base = 30 if quick else n_train
    scales = (1, 2, 4) if quick else (1, 4, 16)
    n_ref = 2 if quick else 5

    out: dict[str, Any] = {
        "quick": quick, "seed": seed, "device": str(torch.device(device)), "dtype": dtype,
        "threads": torch.get_num_threads(), "torch": torch.__version__,
        "python": platform.python_version(), "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "n_train": n_train,
    }
    ds = make_dataset(seed=seed, n_train=n_train, n_test=n_test)
    bar = tqdm(total=len(feature_sets) + len(scales) + 4, desc="bench", disable=not progress)

    fit_s, models = {}, {}
    for name in feature_sets:
        t0 = time.perf_counter()
        models[name] = CASNSC(feature_set=name, **fit_kw).fit(ds.train, ds.scene)
        fit_s[name] = time.perf_counter() - t0
        bar.update(1)
    out["fit_s"] = fit_s
    model = models["casnsc3"]
    model.gp_bank(tdt, device)  # built once after fit; its cost is reported separately
    t0 = time.perf_counter()
    model.__dict__.pop("_bank_cache", None)
    model.gp_bank(tdt, device)
    out["bank_build_s"] = time.perf_counter() - t0
    out["n_gp_patterns"] = len(model.gps_)
    out["max_points_per_gp"] = int(max(gp.n for gp in model.gps_.values()))

    # single predictions on decision cases
    wins = _decision_windows(ds.test, 30)
    for w in wins[:3]:
        model.predict(w.observed, ds.scene, w.t_now)
    single = []
    for w in wins:
        t0 = time.perf_counter()
        model.predict(w.observed, ds.scene, w.t_now)
        single.append(time.perf_counter() - t0)
    out["predict_single_ms"] = 1e3 * float(np.median(single))
    bar.update(1)

    # batches of sliding windows (cycled)
    cases = sliding_cases(ds.test)
    per_ped, stages = {}, {}
    for P in batch_sizes:
        sel = [cases[i % len(cases)] for i in range(P)]
        obs = [c.window.observed for c in sel]
        tn = [c.window.t_now for c in sel]
        model.predict_batch(obs[:min(P, 4)], ds.scene, tn[:min(P, 4)], device=device, dtype=tdt)
        reps = 5 if P == 1 else (3 if P <= 64 else 1)
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            b = model.predict_batch(obs, ds.scene, tn, device=device, dtype=tdt)
            times.append(time.perf_counter() - t0)
        per_ped[str(P)] = 1e3 * float(np.median(times)) / P
        stages = {k: 1e3 * v / P for k, v in b.timing.items()}
    out["predict_batch_ms_per_ped"] = per_ped
    out["predict_batch_stages_ms_per_ped"] = stages
    if tdt == torch.float64:  # the same largest batch in float32, for comparison
        model.predict_batch(obs[:4], ds.scene, tn[:4], device=device, dtype=torch.float32)
        t0 = time.perf_counter()
        model.predict_batch(obs, ds.scene, tn, device=device, dtype=torch.float32)
        out["predict_batch_ms_per_ped_float32"] = {str(P): 1e3 * (time.perf_counter() - t0) / P}
    bar.update(1)

    # the step-by-step gpytorch loop on the same model and cases
    ref_t, fast_t, diff = [], [], 0.0
    for w in wins[:n_ref]:
        t0 = time.perf_counter()
        ref = gpytorch_reference_predict(model, w.observed, ds.scene, w.t_now)
        ref_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        fast = model.predict(w.observed, ds.scene, w.t_now)
        fast_t.append(time.perf_counter() - t0)
        diff = max(diff, float(np.abs(ref.paths - fast.paths).max()))
    out["gpytorch_loop_ms"] = 1e3 * float(np.median(ref_t))
    out["speedup_vs_gpytorch_loop"] = float(np.median(ref_t) / np.median(fast_t))
    # the same loop against the per-pedestrian cost of the largest batch
    out["speedup_vs_gpytorch_loop_batched"] = float(
        1e3 * np.median(ref_t) / per_ped[str(batch_sizes[-1])])
    out["max_abs_diff_vs_gpytorch_m"] = diff
    bar.update(1)

    # fit-time scaling with the number of training tracks (the prediction models are freed
    # first, so peak_rss_mb is the larger of the two phases, not their sum)
    del models, model
    gc.collect()
    scaling = {}
    for s in scales:
        big = make_dataset(seed=seed + 1000, n_train=scale_base * s, n_test=1)
        t0 = time.perf_counter()
        CASNSC(feature_set="casnsc3", **fit_kw).fit(big.train, big.scene)
        scaling[f"{s}x"] = time.perf_counter() - t0
        bar.update(1)
    out["fit_s_scaling"] = scaling
    out["fit_s_scaling_tracks"] = {f"{s}x": scale_base * s for s in scales}
    out["fit_s_scaling_ratio"] = scaling[f"{scales[-1]}x"] / scaling["1x"]
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    bar.update(1)
    bar.close()
    return out
