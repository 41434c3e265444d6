"""torch.compile of the rollout on CPU: compile time, steady-state time, break-even.

A single prediction spends most of its time in the rollout's loop of ``H = 50`` sequential
steps, each a few dozen small torch operations whose dispatch cost outweighs their arithmetic.
This script measures, on the benchmark's model (CASNSC-3 on the default synthetic data) and
single decision windows, the rollout of every candidate of one pedestrian:

* ``eager``: :func:`~bayes_casnsc.casnsc.rollout.rollout_entries` on its torch engine (the
  estimator runs a rollout this small on numpy, the ``rollout_engine_ms`` figure of the bench);
* ``compiled_function``: ``torch.compile(rollout_entries, dynamic=True)``;
* ``compiled_step``: one step of the loop (features, GP mean, step rule) compiled, the loop in
  Python;
* ``compiled_loop``: the ``H`` steps unrolled in one compiled graph (the paths only: the
  variance product after the loop is one matrix product either way).

Each compiled variant calls the package's step (:func:`rollout_step`: the bank's
:meth:`~bayes_casnsc.patterns.bank.GPEntries.mean` and :func:`next_direction`) and is checked
against the eager paths. Reported: ``compile_s`` (the first call, with an empty inductor
cache, plus what the first calls on later windows took beyond their steady time),
``later_first_call_max_ms`` (the slowest first call on another window, with its own shapes
and signal table: a recompilation shows here), ``steady_ms`` (median of repeated calls on
each other window) and ``break_even_predictions`` (how many predictions repay the compile
time, where the variant is faster).

    python experiments/compile_rollout.py [OUT_DIR]

Writes ``OUT_DIR/compile_rollout.json``. ``CI=1``: a light model, ``H = 2``, the eager and
the compiled loop only, traced by dynamo without inductor (the smoke run checks the script,
not the compiler).
"""

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from bayes_casnsc import CASNSC
from bayes_casnsc.casnsc import batch as B
from bayes_casnsc.casnsc.rollout import rollout_entries, rollout_step
from bayes_casnsc.data.synthetic import make_dataset
from bayes_casnsc.features import get_feature_set

SMOKE = "CI" in os.environ
#: Fit sizes of the smoke run (``CI``), lighter than the quick ones: it checks that the script
#: runs end to end, not its numbers.
SMOKE_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20)
#: inductor (C++ code generation) for the measurement; the smoke run only traces the graphs
#: (dynamo with the eager backend: a cold inductor compile alone takes ~25 s)
BACKEND = "eager" if SMOKE else "inductor"
REPO = Path(__file__).resolve().parents[1]


def _step(entries, program, p0, q, direction, step, flat_ped, ones, init_dir,
          heading_prior: bool):
    """One step of :func:`rollout_entries`' loop (:func:`rollout_step` and the position
    update)."""
    direction, _ = rollout_step(entries, program, p0 + q, flat_ped, ones, direction,
                                init_dir if heading_prior else None)
    return q + step[..., None] * direction, direction


def _paths(step_fn, entries, program, p0, ped, speed, init_dir, H, dt, heading_prior):
    """The rollout's paths ``(E, c, H, 2)`` with ``step_fn`` as the step."""
    E, c = ped.shape
    q, direction = torch.zeros_like(p0), init_dir
    ones = torch.ones(E, c, 1, dtype=p0.dtype)
    out = []
    for _ in range(H):
        q, direction = step_fn(entries, program, p0, q, direction, speed * dt,
                               ped.reshape(-1), ones, init_dir, heading_prior)
        out.append(q)
    return p0[:, :, None] + torch.stack(out, 2)


def _rollout_inputs(model, window, scene):
    """The rollout's inputs for one window: every candidate row of its pedestrian."""
    fs = get_feature_set(model.feature_set)
    kw = dict(dtype=torch.float64)
    obs = B.observe([window.observed], fs, scene, [window.t_now], dt=model.dt,
                    obs_s=model.obs_s, min_speed=model.min_speed, device="cpu", **kw)
    pred = model.predict_batch([window.observed], scene, [window.t_now])
    atoms = pred.atoms[0][pred.mask[0]].tolist()
    k_hat = int(pred.source_atom[0])
    keys = sorted(model.gps_)
    gps = [keys.index((k_hat, j)) for j in atoms if (k_hat, j) in model.gps_]
    entries = model.gp_bank().subset(gps)
    E = len(gps)
    p0 = torch.as_tensor(obs.xy[:, -1], **kw).expand(E, 1, 2).contiguous()
    start = torch.as_tensor(obs.start, **kw).expand(E, 1, 2).contiguous()
    speed = torch.full((E, 1), float(obs.speed[0]), **kw)
    ped = torch.zeros(E, 1, dtype=torch.long)
    program = fs.batch_program(scene, obs.t_now, torch.float64, "cpu")
    return entries, program, p0, ped, speed, start


def _median_ms(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def measure(model, windows, scene, H: int, reps: int) -> dict:
    """The figures of the module docstring for the rollouts of ``windows``."""
    dt, hp = model.dt, model._heading_prior
    inputs = [_rollout_inputs(model, w, scene) for w in windows]

    def eager(args):  # the torch engine: the code each compiled variant traces
        return rollout_entries(*args, H, dt, heading_prior=hp, engine="torch")[0]

    variants = {
        "eager": None,
        "compiled_function": torch.compile(rollout_entries, dynamic=True, backend=BACKEND),
        "compiled_step": torch.compile(_step, dynamic=True, backend=BACKEND),
        "compiled_loop": torch.compile(_paths, dynamic=True, backend=BACKEND),
    }
    calls = {
        "eager": eager,
        "compiled_function": lambda a: variants["compiled_function"](
            *a, H, dt, heading_prior=hp, engine="torch")[0],
        "compiled_step": lambda a: _paths(variants["compiled_step"], *a, H, dt, hp),
        "compiled_loop": lambda a: variants["compiled_loop"](_step, *a, H, dt, hp),
    }
    if SMOKE:  # the smoke run checks the two ends only (compiling costs seconds each)
        calls = {k: calls[k] for k in ("eager", "compiled_loop")}
    out: dict = {"H": H, "n_windows": len(windows),
                 "candidates": [int(a[0].B.shape[0]) for a in inputs]}
    ref = [eager(a) for a in inputs]
    for name, call in calls.items():
        t0 = time.perf_counter()
        first = call(inputs[0])
        compile_s = time.perf_counter() - t0
        firsts, diff = [], float((first - ref[0]).abs().max())
        for a, r in zip(inputs[1:], ref[1:]):  # other shapes and signal tables: recompiles?
            t0 = time.perf_counter()
            diff = max(diff, float((call(a) - r).abs().max()))
            firsts.append(time.perf_counter() - t0)
        per = [_median_ms(lambda a=a, f=call: f(a), reps) for a in inputs[1:]]
        steady = float(np.median(per))
        if name != "eager":  # recompilations on later windows count as compile time
            compile_s += sum(max(0.0, t - 1e-3 * m) for t, m in zip(firsts, per))
        out[name] = {"compile_s": compile_s if name != "eager" else 0.0,
                     "steady_ms": steady, "max_abs_diff_m": diff,
                     "later_first_call_max_ms": 1e3 * max(firsts)}
    base = out["eager"]["steady_ms"]
    for name in calls:
        fig = out[name]
        gain = base - fig["steady_ms"]
        fig["speedup"] = base / fig["steady_ms"]
        fig["break_even_predictions"] = (None if name == "eager" or gain <= 0
                                         else int(np.ceil(1e3 * fig["compile_s"] / gain)))
    return out


def main(argv: list[str]) -> int:
    out_dir = Path(argv[0]) if argv else REPO / "out" / "compile_rollout"
    torch.set_num_threads(2)
    ds = make_dataset(seed=0, n_train=30 if SMOKE else 218, n_test=10 if SMOKE else 55)
    model = CASNSC(feature_set="casnsc3", seed=0, **(SMOKE_FIT if SMOKE else {})).fit(
        ds.train, ds.scene)
    windows = []
    for tr in ds.test:
        try:
            windows.append(tr.window(tr.info["decision_time"]))
        except (KeyError, ValueError):
            continue
    windows = windows[:3 if SMOKE else 10]
    # a cold compile, as a user's first run: inductor's on-disk cache would hide its cost
    with tempfile.TemporaryDirectory(prefix="inductor_") as cache, torch.inference_mode():
        os.environ["TORCHINDUCTOR_CACHE_DIR"] = cache
        fig = measure(model, windows, ds.scene, H=2 if SMOKE else 50, reps=5 if SMOKE else 30)
    fig.update(torch=torch.__version__, threads=torch.get_num_threads(), smoke=SMOKE,
               backend=BACKEND)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "compile_rollout.json").write_text(json.dumps(fig, indent=1))
    print(f"rollout of one pedestrian, H={fig['H']}, candidates {fig['candidates']}")
    print("| variant | compile s | later first call ms | steady ms | speedup | "
          "break-even predictions | max diff m |")
    print("|---|---|---|---|---|---|---|")
    for name in ("eager", "compiled_function", "compiled_step", "compiled_loop"):
        if name not in fig:
            continue
        f = fig[name]
        print(f"| {name} | {f['compile_s']:.1f} | {f['later_first_call_max_ms']:.1f} | "
              f"{f['steady_ms']:.2f} | {f['speedup']:.2f} | "
              f"{f['break_even_predictions'] or '-'} | {f['max_abs_diff_m']:.1e} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
