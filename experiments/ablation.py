"""Ablation of the project's model: each component of B-CASNSC-3 off in turn, beside CVM.

Rows: ``CVM``; the paper's ``ASNSC`` and ``CASNSC-3`` (count weights, zero prior mean);
``ASNSC-CV`` (no map: ASNSC + constant-velocity prior mean + keep-going); ``B-CASNSC-3`` (all
on: Bayesian transitions, constant-velocity prior mean, keep-going and waiting as categories);
and B-CASNSC-3 with one component off: ``-wait`` (keep-going only), ``-behaviours`` (neither
keep-going nor waiting), ``-prior-mean`` (the zero prior mean). Every row fits with the
estimator's defaults (``n_atoms="auto"``) and the same folds and seed. On the synthetic
intersection, whose fits are 3-4 times slower, only ``CVM``, ``ASNSC-CV`` and ``B-CASNSC-3``.

    python experiments/ablation.py [OUT_DIR]

Writes ``OUT_DIR/ablation_<dataset>_<protocol>.json`` (the Table I contract, with the paired
differences against CVM) for both SinD recordings (5-fold track CV, sliding protocol) and the
synthetic intersection (5-fold, decision protocol), and a Markdown summary. Data root:
``$BAYES_CASNSC_SIND`` or ``../shared/data/sind``; without it (or lanelet2) the SinD part is
skipped with a message. ``CI=1``: the synthetic part only, tiny, light fits, two folds.
"""

import json
import os
import sys
from pathlib import Path

from bayes_casnsc import CASNSC, ConstantVelocity
from bayes_casnsc.data.spec import load_data_spec
from bayes_casnsc.evaluation import cross_validate, table_markdown
from bayes_casnsc.methods import QUICK

SMOKE = "CI" in os.environ
REPO = Path(__file__).resolve().parents[1]
RECORDINGS = ("Chongqing/6_22_NR_1", "Changchun/changchun_pudong_507_009")
#: Worker processes of the cross-validation (the numbers do not depend on it).
JOBS = int(os.environ.get("BAYES_CASNSC_JOBS", "2"))


def methods(seed: int = 0, synthetic: bool = False) -> dict:
    kw = dict(QUICK, seed=seed) if SMOKE else dict(seed=seed)
    b3 = dict(feature_set="casnsc3", transition_model="bayes", **kw)
    rows = {
        "CVM": ConstantVelocity,
        "ASNSC": lambda: CASNSC(**kw),
        "ASNSC-CV": lambda: CASNSC(prior_mean="constant_velocity", behaviours=("keep",), **kw),
        "CASNSC-3": lambda: CASNSC(feature_set="casnsc3", **kw),
        "B-CASNSC-3": lambda: CASNSC(**b3),
        "B-CASNSC-3 -wait": lambda: CASNSC(behaviours=("keep",), **b3),
        "B-CASNSC-3 -behaviours": lambda: CASNSC(behaviours=(), **b3),
        "B-CASNSC-3 -prior-mean": lambda: CASNSC(prior_mean="zero", **b3),
    }
    if SMOKE or synthetic:  # the synthetic fits are 3-4x slower: the headline rows only
        rows = {k: rows[k] for k in ("CVM", "ASNSC-CV", "B-CASNSC-3")}
    return rows


def _run(name: str, tracks, scene, protocol: str, out: Path) -> str:
    res = cross_validate(methods(synthetic=name == "synthetic"), tracks, scene,
                         protocol=protocol, folds=2 if SMOKE else 5, seed=0, dataset=name,
                         progress=not SMOKE, max_cases_per_fold=10 if SMOKE else None,
                         jobs=1 if SMOKE else JOBS)
    table = res.table()
    stem = name.split(":", 1)[-1].split(",")[0].replace("=", "")
    (out / f"ablation_{stem}_{protocol}.json").write_text(json.dumps(table, indent=1))
    return table_markdown(table)


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else REPO / "out" / "ablation"
    out.mkdir(parents=True, exist_ok=True)
    md = []
    root = Path(os.environ.get("BAYES_CASNSC_SIND", REPO.parent / "shared" / "data" / "sind"))
    if SMOKE:
        print("CI: the synthetic part only")
    elif not all((root / r).is_dir() for r in RECORDINGS):
        print(f"SinD recordings not found under {root}; the SinD part is skipped")
    else:
        try:
            from bayes_casnsc.data.sind import load_recording
        except ImportError as exc:
            print(f"SinD part skipped: {exc}")
        else:
            for rec_path in RECORDINGS:
                rec = load_recording(root / rec_path)
                md.append(_run(f"sind:{rec.name}", rec.tracks, rec.scene, "sliding", out))
    data = load_data_spec("synthetic:n_train=40,n_test=10" if SMOKE else "synthetic")
    md.append(_run("synthetic", data.tracks, data.scene, "decision", out))
    text = "\n\n".join(md)
    (out / "ablation.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
