"""Calibration of the candidate weights: NLL, Brier, ECE, reliability diagrams, and the gap to
the simulator's true route probabilities (synthetic intersection, decision protocol).

Every method is fitted per fold (5-fold track-level CV, seed 0) on the same pool as Table I
(218 + 55 synthetic tracks) and predicts the decision cases of its test fold. For each case the
predicted probability of each first-decision route is the sum of the weights of the
candidates that :func:`~bayes_casnsc.data.synthetic.classify_first_route` assigns to it; the
gap is ``|p_pred(r) - p_true(r)|`` over the three routes of every case, against the
simulator's ``choice_probs`` (mean and 90th percentile).

    python experiments/calibration.py [OUT_DIR]          (CI=1: a small smoke run)
    python experiments/calibration.py OUT --data sind:PATH   (no ground-truth gap on SinD)
"""

import json
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bayes_casnsc.data.spec import load_data_spec  # noqa: E402
from bayes_casnsc.data.synthetic import DEFAULT_GEOMETRY, ROUTES, classify_first_route  # noqa: E402
from bayes_casnsc.evaluation import cross_validate, table_markdown  # noqa: E402
from bayes_casnsc.evaluation import metrics as M  # noqa: E402
from bayes_casnsc.methods import standard_methods  # noqa: E402
from bayes_casnsc.plotting import plot_reliability  # noqa: E402
from bayes_casnsc.transitions import TransitionModelConfig  # noqa: E402

SMOKE = "CI" in os.environ
#: Fit sizes of the smoke run (``CI``), lighter than the quick ones: it checks that the script
#: runs end to end, not its numbers.
SMOKE_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20)
METHODS = ("CVM", "ASNSC", "CASNSC-3", "B-CASNSC-3")
#: The row whose fitted likelihood temperature is reported per fold.
TEMPERED = "B-CASNSC-3"


def smoke_sized(factory, bayes: bool):
    """``factory`` with :data:`SMOKE_FIT` (and, for the Bayesian row, fewer SVI steps)."""
    pyro = dict(transition_config=TransitionModelConfig(svi_steps=60, num_samples=40))
    return lambda: factory().set_params(**SMOKE_FIT, **(pyro if bayes else {}))


def route_gaps(pred, track, geometry) -> np.ndarray:
    """``|p_pred(r) - p_true(r)|`` for the routes of ``track``'s first decision: ``(3,)``."""
    names = classify_first_route(pred.paths, track, geometry)
    p_pred = {r: 0.0 for r in ROUTES}
    for name, w in zip(names, pred.weights):
        p_pred[name] += float(w)
    true = track.info["choice_probs"]
    return np.array([abs(p_pred[r] - float(true[r])) for r in ROUTES])


def run_cv(data, tracks, methods, folds, seed, geometry):
    """Cross-validate with hooks: the result, the route gaps by method, beta per fold."""
    gaps = {m: [] for m in methods}
    betas = []

    def on_fit(fold, name, model, train):
        if name == TEMPERED:
            betas.append(model.temperature_)

    def on_prediction(fold, name, case, pred):
        if geometry is not None:
            gaps[name].append(route_gaps(pred, tracks.by_id(case.track_id), geometry))

    res = cross_validate(methods, tracks, data.scene, protocol="decision", folds=folds,
                         seed=seed, dataset=data.name, progress=True, on_fit=on_fit,
                         on_prediction=on_prediction)
    return res, gaps, betas


def summary_rows(table, gaps) -> list[dict]:
    """The calibration fields of every table row, with the route gap where known."""
    rows = []
    for row in table["rows"]:
        m = row["method"]
        entry = {k: row[k] for k in ("method", "n_cases", "accuracy_pct", "nll", "brier",
                                     "brier_min_fde_m", "ece", "fde_m")}
        entry["ci95"] = {k: row["ci95"].get(k) for k in ("nll", "brier", "ece", "accuracy_pct")}
        if gaps[m]:
            g = np.concatenate(gaps[m])
            entry["route_gap_mean"] = float(g.mean())
            entry["route_gap_p90"] = float(np.percentile(g, 90))
            entry["route_gap_ci95"] = M.summarize(np.stack(gaps[m]).mean(1))["ci95"]
        rows.append(entry)
    return rows


def summary_markdown(rows) -> str:
    lines = ["| Method | NLL | Brier | ECE | route gap mean | route gap p90 |",
             "|---|---|---|---|---|---|"]
    for e in rows:
        def ci(k, nd=3, e=e):
            lo, hi = e["ci95"].get(k) or (None, None)
            return f"{e[k]:.{nd}f}" + (f" [{lo:.{nd}f}, {hi:.{nd}f}]" if lo is not None else "")
        gap = (f"{e['route_gap_mean']:.3f} | {e['route_gap_p90']:.3f}" if "route_gap_mean" in e
               else "– | –")
        lines.append(f"| {e['method']} | {ci('nll', 2)} | {ci('brier')} | {ci('ece')} | {gap} |")
    return "\n".join(lines) + "\n"


def main(out: Path, data_spec: str = "synthetic", folds: int = 5, seed: int = 0) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    data = load_data_spec(data_spec, quick=SMOKE)
    tracks = data.tracks
    if SMOKE:
        tracks = tracks.subset(tracks.ids[:24])
        folds = 2
    geometry = DEFAULT_GEOMETRY if data_spec.startswith("synthetic") else None
    methods, _ = standard_methods(quick=SMOKE, seed=seed)
    methods = {k: methods[k] for k in METHODS}
    if SMOKE:
        methods = {k: f if k == "CVM" else smoke_sized(f, bayes=k == TEMPERED)
                   for k, f in methods.items()}
    res, gaps, betas = run_cv(data, tracks, methods, folds, seed, geometry)
    table = res.table()
    (out / "table1.json").write_text(json.dumps(table, indent=1))
    (out / "table1.md").write_text(table_markdown(table))
    summary = {"dataset": data.name, "protocol": "decision", "folds": folds, "seed": seed,
               "n_cases": res.n_cases, "beta_per_fold": betas,
               "rows": summary_rows(table, gaps)}
    (out / "calibration.json").write_text(json.dumps(summary, indent=1))
    ax = plot_reliability({m: res.reliability(m) for m in methods})
    ax.set_title(f"Reliability of candidate weights ({data.name}, decision cases)")
    ax.figure.savefig(out / "reliability.png", dpi=120, bbox_inches="tight")
    plt.close(ax.figure)
    md = summary_markdown(summary["rows"])
    (out / "calibration.md").write_text(md)
    print(md)
    print("beta per fold:", summary["beta_per_fold"])
    return summary


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    spec = "synthetic"
    if "--data" in sys.argv:
        spec = sys.argv[sys.argv.index("--data") + 1]
        args = [a for a in args if a != spec]
    main(Path(args[0] if args else "out/calibration"), spec)
