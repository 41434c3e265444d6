"""Accuracy against calibration: B-CASNSC-3's pattern weights sharpened after the fact.

The classification accuracy of Table I is the weight of the candidates heading within 40
degrees of the truth: linear in the weights, so it is not a proper score. It is highest when
all the weight sits on the most likely direction, not when the weights are the
probabilities. This script measures how much of the synthetic decision cases' accuracy moves
with the sharpness of the weights alone. B-CASNSC-3 (the project's model, defaults) is
fitted on the Table I folds (5-fold track CV, seed 0) and predicts every decision case once;
then, for each power ``gamma`` of a fixed grid, the pattern candidates' weights inside the
patterns' share are raised to ``gamma`` and renormalised,

    w_j  ->  p_pattern * w_j^gamma / sum_{j' in patterns} w_j'^gamma,

(the behaviours' weights as they are; ``gamma = 1`` is the model) and each case is scored
again: accuracy (per stratum), the Brier score of the weights against the correct candidate,
the ECE and the mixture NLL. This is an analysis of the test folds, not a setting: nothing is
chosen from it, and ``gamma`` is not a parameter of the model.

    python experiments/sharpness.py [OUT_DIR]

Writes ``OUT_DIR/sharpness.json`` (copy it to ``experiments/figures/``; `make_readme.py`
renders it). ``CI=1``: 24 synthetic tracks, light fits, 2 folds, 6 cases per fold.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

from bayes_casnsc import CASNSC
from bayes_casnsc.data.spec import load_data_spec
from bayes_casnsc.evaluation import cross_validate
from bayes_casnsc.evaluation import metrics as M
from bayes_casnsc.transitions import TransitionModelConfig

SMOKE = "CI" in os.environ
#: Fit sizes of the smoke run (``CI``), lighter than the quick ones: it checks that the script
#: runs end to end, not its numbers.
SMOKE_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20,
                 transition_config=TransitionModelConfig(svi_steps=60, num_samples=40))
REPO = Path(__file__).resolve().parents[1]
#: The powers on the pattern weights (1: the model's own).
GAMMAS = (0.75, 1.0, 1.1, 1.25, 1.5, 2.0, 3.0)


def sharpened(weights: np.ndarray, atoms: np.ndarray, gamma: float) -> np.ndarray:
    """``(J,)`` weights with the pattern candidates' (``atoms >= 0``) raised to ``gamma``
    inside their share (module docstring)."""
    w = np.asarray(weights, dtype=np.float64).copy()
    pat = (np.asarray(atoms) >= 0) & (w > 0)
    if pat.sum() > 1:
        share = w[pat].sum()
        q = np.exp(gamma * (np.log(w[pat]) - np.log(w[pat]).max()))
        w[pat] = share * q / q.sum()
    return w / w.sum()


def scores(cases: list[dict], gamma: float) -> dict:
    """Accuracy (all and per stratum), Brier, ECE and NLL of ``cases`` at ``gamma``."""
    acc, brier, nll, conf, hits = [], [], [], [], []
    by_stratum: dict[str, list[float]] = {}
    for c in cases:
        w = sharpened(c["weights"], c["atoms"], gamma)
        a = float(M.classification_accuracy(c["paths"], w, c["p0"], c["future"]))
        acc.append(a)
        by_stratum.setdefault(c["stratum"], []).append(a)
        brier.append(float(M.brier_score(w, c["correct"])))
        nll.append(float(M.mixture_nll(c["paths"], c["std"], w, c["future"])))
        hit = M.candidate_hits(w, c["correct"])
        conf += list(w[w > 0])
        hits += list(hit[w > 0])
    return {"gamma": gamma, "accuracy_pct": float(np.mean(acc)),
            "strata": {k: float(np.mean(v)) for k, v in sorted(by_stratum.items())},
            "brier": float(np.mean(brier)), "nll": float(np.mean(nll)),
            "ece": float(M.expected_calibration_error(conf, hits)), "n_cases": len(cases)}


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else REPO / "out" / "sharpness"
    out.mkdir(parents=True, exist_ok=True)
    data = load_data_spec("synthetic")
    tracks = data.tracks.subset(data.tracks.ids[:24]) if SMOKE else data.tracks
    kw = dict(SMOKE_FIT, seed=0) if SMOKE else dict(seed=0)
    cases: list[dict] = []

    def on_prediction(fold, method, case, pred):
        p0, fut = case.window.observed.xy[-1], case.window.future.xy
        paths, w = np.asarray(pred.paths), np.asarray(pred.weights)
        cases.append({"stratum": case.stratum, "paths": paths, "std": np.asarray(pred.std),
                      "weights": w, "atoms": np.asarray(pred.atoms), "p0": p0, "future": fut,
                      "correct": int(M.correct_candidate(paths, w, p0, fut))})

    cross_validate({"B-CASNSC-3": lambda: CASNSC(feature_set="casnsc3",
                                                 transition_model="bayes", **kw)},
                   tracks, data.scene, protocol="decision", folds=2 if SMOKE else 5, seed=0,
                   dataset=data.name, progress=not SMOKE,
                   max_cases_per_fold=6 if SMOKE else None, on_prediction=on_prediction)
    result = {"dataset": data.name, "protocol": "decision", "method": "B-CASNSC-3",
              "rows": [scores(cases, g) for g in GAMMAS]}
    (out / "sharpness.json").write_text(json.dumps(result, indent=1))
    for r in result["rows"]:
        print(f"gamma {r['gamma']:.2f}: accuracy {r['accuracy_pct']:.1f}%, Brier "
              f"{r['brier']:.3f}, ECE {r['ece']:.3f}, NLL {r['nll']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
