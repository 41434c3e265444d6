"""Where B-CASNSC-3's weight goes: the behaviours' and the motion patterns' shares of each
prediction set, per stratum, on the Table I folds.

For every test case of the project's protocols (the synthetic intersection: decision cases;
each SinD recording: sliding windows) and 5-fold track cross-validation (seed 0, the Table I
folds), B-CASNSC-3 (the project's model, defaults) predicts a set of candidates; this script
splits the set's weight by what proposed each candidate (``keep``, ``wait``, the motion
patterns) and reports, per stratum (from the ground truth):

* ``weight``: the mean total weight of each kind;
* ``accuracy``: the mean weight of each kind's candidates within 40 degrees of the true end
  point (the kinds' parts of the set's accuracy, which sum to it);
* ``patterns_only``: the accuracy the pattern candidates reach alone (their weights
  renormalised; cases without one count as their set's accuracy) and ``keep_only``: constant
  velocity's (the keep candidate alone).

So it shows whether the behaviour categorical tells the strata apart (a keep share that falls
where pedestrians turn) and what the behaviours cost or gain against the patterns alone.

    python experiments/behaviour_weights.py [OUT_DIR]

Writes ``OUT_DIR/behaviour_weights.json`` (copy it to ``experiments/figures/``;
`make_readme.py` renders it). SinD from ``$BAYES_CASNSC_SIND`` or ``../shared/data/sind``
beside the repository (skipped, and said so, without it). ``CI=1``: 24 synthetic tracks only,
light fits, 2 folds, 6 cases per fold.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
from turning_hypotheses import datasets  # the same data sets (a script beside this one)

from bayes_casnsc import CASNSC
from bayes_casnsc.behaviours.model import BEHAVIOUR_ATOMS
from bayes_casnsc.evaluation import cross_validate
from bayes_casnsc.evaluation import metrics as M
from bayes_casnsc.evaluation.protocols import STRATA
from bayes_casnsc.transitions import TransitionModelConfig

SMOKE = "CI" in os.environ
#: Fit sizes of the smoke run (``CI``), lighter than the quick ones: it checks that the script
#: runs end to end, not its numbers.
SMOKE_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20,
                 transition_config=TransitionModelConfig(svi_steps=60, num_samples=40))
REPO = Path(__file__).resolve().parents[1]
#: The accuracy criterion's angle (degrees), as in Table I.
MAX_ANGLE = 40.0
KIND_OF_ATOM = {a: b for b, a in BEHAVIOUR_ATOMS.items()}


def candidate_hits(case, pred) -> np.ndarray:
    """``(J,)`` bool: each candidate alone scores the accuracy criterion (end point within
    :data:`MAX_ANGLE` of the truth, degenerate cases as Table I counts them)."""
    p0, fut = case.window.observed.xy[-1], case.window.future.xy
    return np.array([M.classification_accuracy(path[None], [1.0], p0, fut, MAX_ANGLE) > 50.0
                     for path in np.asarray(pred.paths)])


def case_summary(case, pred) -> dict:
    """The weight and accuracy of each kind of candidate in one prediction set."""
    w = np.asarray(pred.weights, dtype=np.float64)
    hit = candidate_hits(case, pred)
    kinds = np.array([KIND_OF_ATOM.get(int(a), "patterns") for a in np.asarray(pred.atoms)])
    out = {"stratum": case.stratum, "track": str(case.track_id)}
    for k in ("keep", "wait", "patterns"):
        sel = kinds == k
        out[f"{k}_weight"] = float(w[sel].sum())
        out[f"{k}_accuracy"] = float((w * hit)[sel].sum())
    pat = kinds == "patterns"
    total = w[pat].sum()
    out["patterns_only"] = (float((w * hit)[pat].sum() / total) if total > 0
                            else float((w * hit).sum()))
    keep = kinds == "keep"
    out["keep_only"] = float(hit[keep][0]) if keep.any() else float("nan")
    return out


def summarise(rows: list[dict]) -> dict:
    """Per stratum (and ``all``): cases, tracks and the means of :func:`case_summary`."""
    out = {}
    for stratum in ("all",) + STRATA:
        sel = [r for r in rows if stratum == "all" or r["stratum"] == stratum]
        if not sel:
            continue
        keys = [k for k in sel[0] if k not in ("stratum", "track")]
        out[stratum] = {"cases": len(sel), "tracks": len({r["track"] for r in sel}),
                        **{k: 100.0 * float(np.nanmean([r[k] for r in sel]))
                           if k.endswith(("accuracy", "_only")) else
                           float(np.mean([r[k] for r in sel])) for k in keys}}
    return out


def run(name: str, tracks, scene, protocol: str) -> dict:
    kw = dict(SMOKE_FIT, seed=0) if SMOKE else dict(seed=0)
    rows: list[dict] = []
    fits: list = []

    def on_prediction(fold, method, case, pred):
        rows.append(case_summary(case, pred))

    def on_fit(fold, method, model, train):
        fits.append({"fold": fold, "prior_mean": model.prior_mean_,
                     "label_counts": model.behaviour_model_.label_counts_})

    cross_validate({"B-CASNSC-3": lambda: CASNSC(feature_set="casnsc3",
                                                 transition_model="bayes", **kw)},
                   tracks, scene, protocol=protocol, folds=2 if SMOKE else 5, seed=0,
                   dataset=name, progress=not SMOKE, max_cases_per_fold=6 if SMOKE else None,
                   on_fit=on_fit, on_prediction=on_prediction)
    return {"name": name, "protocol": protocol, "folds": fits, "strata": summarise(rows)}


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else REPO / "out" / "behaviour_weights"
    out.mkdir(parents=True, exist_ok=True)
    result = {"max_angle_deg": MAX_ANGLE, "method": "B-CASNSC-3", "datasets": []}
    for name, protocol, tracks, scene in datasets(smoke_tracks=24, smoke_sind=False):
        entry = run(name, tracks, scene, protocol)
        result["datasets"].append(entry)
        for stratum, s in entry["strata"].items():
            print(f"{name} {stratum}: {s['cases']} cases, weight keep {s['keep_weight']:.3f} "
                  f"wait {s['wait_weight']:.3f} patterns {s['patterns_weight']:.3f}; accuracy "
                  f"{s['keep_accuracy'] + s['wait_accuracy'] + s['patterns_accuracy']:.1f}% "
                  f"(patterns only {s['patterns_only']:.1f}%, keep only {s['keep_only']:.1f}%)")
        # written after each data set, so a long run leaves what it finished
        (out / "behaviour_weights.json").write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
