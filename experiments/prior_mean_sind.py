"""The constant-velocity prior mean on SinD: CASNSC-3 with and without it, beside CVM.

Each SinD recording is compared by 5-fold track cross-validation on sliding windows (the
project's protocol and folds): ``CASNSC-3`` (the paper's zero-mean GP patterns) against
``CASNSC-3-CV`` (``prior_mean="constant_velocity"``: the patterns model residuals from the
observed heading, so they keep on where their data end), with the count transition model, and
the same pair with the Bayesian transition model and its tempering (``B-CASNSC-3``,
``B-CASNSC-3-CV``; full size only).

    python experiments/prior_mean_sind.py [OUT_DIR]

Writes ``OUT_DIR/prior_mean_<recording>_sliding.json`` (the Table I contract) and a Markdown
summary. Data root: ``$BAYES_CASNSC_SIND`` or ``../shared/data/sind`` beside the repository;
the script says so and exits 0 when the data or lanelet2 is missing. ``CI=1``: one
recording (its first 24 tracks), light fits, two folds, a few cases per fold.
"""

import json
import os
import sys
from pathlib import Path

from bayes_casnsc import CASNSC, ConstantVelocity
from bayes_casnsc.evaluation import cross_validate, table_markdown

SMOKE = "CI" in os.environ
#: Fit sizes of the smoke run (``CI``), lighter than the quick ones: it checks that the script
#: runs end to end, not its numbers.
SMOKE_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20)
#: Tracks of the first recording in the smoke run.
SMOKE_TRACKS = 24
REPO = Path(__file__).resolve().parents[1]
RECORDINGS = ("Chongqing/6_22_NR_1", "Changchun/changchun_pudong_507_009")


def methods(seed: int = 0) -> dict:
    kw = dict(SMOKE_FIT, seed=seed) if SMOKE else dict(seed=seed)
    cv = dict(prior_mean="constant_velocity")
    bayes = dict(transition_model="bayes")
    rows = {
        "CVM": ConstantVelocity,
        "CASNSC-3": lambda: CASNSC(feature_set="casnsc3", **kw),
        "CASNSC-3-CV": lambda: CASNSC(feature_set="casnsc3", **cv, **kw),
    }
    if not SMOKE:
        rows["B-CASNSC-3"] = lambda: CASNSC(feature_set="casnsc3", **bayes, **kw)
        rows["B-CASNSC-3-CV"] = lambda: CASNSC(feature_set="casnsc3", **bayes, **cv, **kw)
    return rows


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else REPO / "out" / "prior_mean_sind"
    root = Path(os.environ.get("BAYES_CASNSC_SIND", REPO.parent / "shared" / "data" / "sind"))
    if not all((root / r).is_dir() for r in RECORDINGS):
        print(f"SinD recordings not found under {root}; nothing to do")
        return 0
    try:
        from bayes_casnsc.data.sind import load_recording
    except ImportError as exc:
        print(f"skipped: {exc}")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    md = []
    for rec_path in RECORDINGS[:1] if SMOKE else RECORDINGS:
        rec = load_recording(root / rec_path)
        tracks = rec.tracks.subset(rec.tracks.ids[:SMOKE_TRACKS]) if SMOKE else rec.tracks
        res = cross_validate(methods(), tracks, rec.scene, protocol="sliding",
                             folds=2 if SMOKE else 5, seed=0, dataset=f"sind:{rec.name}",
                             progress=not SMOKE, max_cases_per_fold=20 if SMOKE else None)
        table = res.table()
        (out / f"prior_mean_{rec.name}_sliding.json").write_text(json.dumps(table, indent=1))
        md.append(table_markdown(table))
    text = "\n\n".join(md)
    (out / "prior_mean_sind.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
