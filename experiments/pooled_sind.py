"""Pooling two SinD intersections: each recording's folds trained with the other recording's
tracks added.

Each recording is cross-validated as in Table I (5-fold track CV, sliding protocol, the same
folds, seed and test cases), but every training fold is pooled with all the tracks of the
other recording (``cross_validate(extra_train=...)``, :func:`bayes_casnsc.data.pooling.pool_scenes`:
the two intersections side by side in one scene). Rows: ``CVM``; ``B-CASNSC-3`` (the
project's model, its dictionary on a world grid over both intersections, so each keeps its
own atoms and only the GP patterns, the transition model and the behaviours pool);
``B-CASNSC-3 corner frame`` (``frame="corner"``: the atoms and transition counts pool over
the corners of both intersections too).

    python experiments/pooled_sind.py [OUT_DIR]

Writes ``OUT_DIR/pooled_<recording>_sliding.json`` (the Table I contract, with the paired
differences against CVM). Data root: ``$BAYES_CASNSC_SIND`` or ``../shared/data/sind``;
without it (or lanelet2) the script says so and exits 0. ``CI=1``: the synthetic
intersection's tracks split in two (pooled as two copies of its scene), one direction,
the corner-frame row only, light fits, two folds of ten cases.
"""

import json
import os
import sys
from pathlib import Path

from bayes_casnsc import CASNSC, ConstantVelocity
from bayes_casnsc.evaluation import cross_validate, table_markdown
from bayes_casnsc.transitions import TransitionModelConfig

SMOKE = "CI" in os.environ
REPO = Path(__file__).resolve().parents[1]
RECORDINGS = ("Chongqing/6_22_NR_1", "Changchun/changchun_pudong_507_009")
#: Worker processes of the cross-validation (the numbers do not depend on it).
JOBS = int(os.environ.get("BAYES_CASNSC_JOBS", "1" if SMOKE else "2"))


#: The smoke run's light fits (it checks the plumbing, not the numbers), with few SVI steps
#: and draws for the Pyro models (the transition model and the behaviour categoricals).
SMOKE_FIT = dict(n_atoms=4, gp_iters=5, max_points_per_gp=30, dict_max_iter=20,
                 transition_config=TransitionModelConfig(svi_steps=60, num_samples=40))


def methods(seed: int = 0) -> dict:
    kw = dict(SMOKE_FIT, seed=seed) if SMOKE else dict(seed=seed)
    b3 = dict(feature_set="casnsc3", transition_model="bayes", **kw)
    rows = {"CVM": ConstantVelocity,
            "B-CASNSC-3": lambda: CASNSC(**b3),
            "B-CASNSC-3 corner frame": lambda: CASNSC(frame="corner", **b3)}
    if SMOKE:  # one learned row
        rows.pop("B-CASNSC-3")
    return rows


def _smoke_parts():
    """Two 'intersections' from the synthetic one: its tracks split in two halves on the same
    scene (``pool_scenes`` lays the second copy beside the first)."""
    from bayes_casnsc.data.synthetic import make_dataset

    ds = make_dataset(seed=0, n_train=40, n_test=0)
    return [("synthetic-a", ds.train[:20], ds.scene), ("synthetic-b", ds.train[20:], ds.scene)]


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else REPO / "out" / "pooled_sind"
    if SMOKE:
        parts = _smoke_parts()
        protocol, folds = "decision", 2
    else:
        root = Path(os.environ.get("BAYES_CASNSC_SIND",
                                   REPO.parent / "shared" / "data" / "sind"))
        if not all((root / r).is_dir() for r in RECORDINGS):
            print(f"SinD recordings not found under {root}; nothing to do")
            return 0
        try:
            from bayes_casnsc.data.sind import load_recording

            recs = [load_recording(root / r) for r in RECORDINGS]
        except ImportError as exc:
            print(f"skipped: {exc}")
            return 0
        parts = [(r.name, r.tracks, r.scene) for r in recs]
        protocol, folds = "sliding", 5
    out.mkdir(parents=True, exist_ok=True)
    md = []
    for i, (name, tracks, scene) in enumerate(parts[:1] if SMOKE else parts):
        others = [(t, s) for j, (_, t, s) in enumerate(parts) if j != i]
        other_names = " + ".join(n for j, (n, _, _) in enumerate(parts) if j != i)
        res = cross_validate(methods(), tracks, scene, protocol=protocol, folds=folds, seed=0,
                             dataset=f"sind:{name} (training folds + {other_names})",
                             extra_train=others, jobs=JOBS, progress=not SMOKE,
                             max_cases_per_fold=10 if SMOKE else None)
        table = res.table()
        table["pooled_with"] = other_names
        (out / f"pooled_{name}_{protocol}.json").write_text(json.dumps(table, indent=1))
        md.append(table_markdown(table))
    text = "\n\n".join(md)
    (out / "pooled_sind.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
