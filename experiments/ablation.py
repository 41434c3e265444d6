"""Ablation of the project's model: each component of B-CASNSC-3 off in turn, beside CVM.

Rows: ``CVM``; ``Base rates`` (the training folds' intent class frequencies on CVM's path);
the paper's ``ASNSC`` and ``CASNSC-3`` (count weights, zero prior mean);
``ASNSC-CV`` (no map: ASNSC + constant-velocity prior mean + keep-going); ``B-CASNSC-3`` (the
project's model with its defaults: Bayesian transitions, keep-going and waiting as
categories, the prior mean, the rollout speed and the speed spread chosen on held-out
training tracks, ``prior_mean="auto"``, ``rollout_speed="auto"``, ``speed_spread="auto"``);
``B-CASNSC-3 mean speed`` (the same with the paper's mean speed and no speed spread fixed:
the default before 2026-12-17's second change, beside which the rows measured before it read);
``B-CASNSC-3 CV mean`` (the same with the constant-velocity prior mean fixed); and that with
one component off: ``-wait`` (keep-going only), ``-behaviours`` (neither keep-going nor
waiting), ``-prior-mean`` (the zero prior mean); ``motion-only behaviours``: the behaviour
categorical without the nearest corner's signals and curb distances
(``behaviour_context=()``, as ASNSC-CV's); ``corner frame``: the dictionary learned in the
corner frame (``frame="corner"``: the corners share atoms and transition counts); ``+turns``: two more
behaviours, turning left and right at constant speed (angle and time constant fitted on the
training windows that turn); ``corner behaviour context``: the behaviour categorical always
reads the corner's signals and curbs (``behaviour_context=("signals", "curbs")``; the default
reads them only where they predict held-out training tracks' labels); ``chord speed``: the
pattern candidates rolled out at the constant-velocity model's speed over the last 0.5 s
instead of the paper's mean observed speed, without a speed spread
(``rollout_speed="chord"``, ``speed_spread="none"``; SinD only); ``chord speed spread``: the
same, with the constant-velocity model's speed error on the training windows added to the
pattern candidates' std (``speed_spread="training"``; SinD only); ``chord speed observed
spread``: the same with the speed error read from each observation's mean and chord speeds
(``speed_spread="observed"``; SinD only); ``auto speed observed spread``: that spread always,
the speed chosen between the two on the inner split's held-out cases (``rollout_speed="auto"``,
``speed_spread="observed"``; SinD and synthetic); ``behaviours first``: the behaviour categorical's windows
labelled with a correct behaviour before any pattern candidate
(``behaviour_labels="behaviours first"``); ``merged duplicates``: every prediction set's
candidates that no step tells apart at the 95 % level merged into one, with their summed
weight and moments (``merge_duplicates=0.95``, :mod:`bayes_casnsc.reduction`);
``calibrated intent``: the sets' intent probabilities corrected by a temperature and class
offsets fitted on the held-out training windows (``calibrate_intent=True``,
:mod:`bayes_casnsc.casnsc.intent_calibration`); ``+turns calibrated intent``: that with the
turn behaviours (SinD only). Every row
fits with the estimator's
defaults otherwise (``n_atoms="auto"``) and the same folds and seed. On the synthetic
intersection, whose fits are 3-4 times slower, only ``CVM``, ``Oracle`` (the simulator's
route probabilities: the best any predictor can reach), ``ASNSC-CV``, ``B-CASNSC-3``,
``B-CASNSC-3 mean speed``, ``B-CASNSC-3 CV mean``, ``B-CASNSC-3 corner frame``,
``B-CASNSC-3 +turns``,
``B-CASNSC-3 corner behaviour context``, ``B-CASNSC-3 behaviours first`` and
``B-CASNSC-3 merged duplicates``. (The row ``B-CASNSC-3 pattern agreement`` of the committed
files was measured with an option since removed: it gave nothing, see
``experiments/README.md``.)

    python experiments/ablation.py [OUT_DIR] [--rows NAME,NAME]

Writes ``OUT_DIR/ablation_<dataset>_<protocol>.json`` (the Table I contract, with the paired
differences against CVM) for both SinD recordings (5-fold track CV, sliding protocol) and the
synthetic intersection (5-fold, decision protocol), and a Markdown summary. ``--rows`` runs
``CVM`` and the named rows only and merges them into the JSON files already in ``OUT_DIR``
(the other rows are kept as they are: same folds, seed and cases, so their paired
differences against CVM still hold). Data root:
``$BAYES_CASNSC_SIND`` or ``../shared/data/sind``; without it (or lanelet2) the SinD part is
skipped with a message. ``CI=1``: the synthetic part only, tiny, light fits, two folds, the
CVM and B-CASNSC-3 rows.
"""

import json
import os
import sys
from pathlib import Path

from bayes_casnsc import CASNSC, ConstantVelocity
from bayes_casnsc.baselines import BaseRates
from bayes_casnsc.data.spec import load_data_spec
from bayes_casnsc.data.synthetic import RouteOracle
from bayes_casnsc.evaluation import cross_validate, table_markdown
from bayes_casnsc.transitions import TransitionModelConfig

SMOKE = "CI" in os.environ
#: Fit sizes of the smoke run (``CI``), lighter than the quick ones: it checks that the script
#: runs end to end, not its numbers.
SMOKE_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20)
REPO = Path(__file__).resolve().parents[1]
RECORDINGS = ("Chongqing/6_22_NR_1", "Changchun/changchun_pudong_507_009")
#: The estimator defaults a row was measured with (``defaults`` of each row, so that a
#: merged file tells rows measured before a change of the defaults from those after it).
DEFAULTS = "2026-12-17: rollout_speed and speed_spread chosen on the inner split"
#: Worker processes of the cross-validation (the numbers do not depend on it).
JOBS = int(os.environ.get("BAYES_CASNSC_JOBS", "2"))


def methods(seed: int = 0, synthetic_tracks=None) -> dict:
    """The rows by name; ``synthetic_tracks``: the simulated tracks (their ``Oracle`` row and
    the headline rows only)."""
    kw = dict(SMOKE_FIT, seed=seed) if SMOKE else dict(seed=seed)
    b3 = dict(feature_set="casnsc3", transition_model="bayes", **kw,
              **(dict(transition_config=TransitionModelConfig(svi_steps=60, num_samples=40))
                 if SMOKE else {}))
    cv = dict(b3, prior_mean="constant_velocity")
    rows = {
        "CVM": ConstantVelocity,
        "Base rates": BaseRates,
        "ASNSC": lambda: CASNSC(**kw),
        "ASNSC-CV": lambda: CASNSC(prior_mean="constant_velocity", behaviours=("keep",), **kw),
        "CASNSC-3": lambda: CASNSC(feature_set="casnsc3", **kw),
        "B-CASNSC-3": lambda: CASNSC(**b3),
        "B-CASNSC-3 mean speed": lambda: CASNSC(rollout_speed="mean", speed_spread="none", **b3),
        "B-CASNSC-3 CV mean": lambda: CASNSC(**cv),
        "B-CASNSC-3 -wait": lambda: CASNSC(behaviours=("keep",), **cv),
        "B-CASNSC-3 -behaviours": lambda: CASNSC(behaviours=(), **cv),
        "B-CASNSC-3 patterns only": lambda: CASNSC(behaviours=(), **b3),
        "B-CASNSC-3 five held-out folds": lambda: CASNSC(held_out_folds=5, **b3),
        "B-CASNSC-3 -prior-mean": lambda: CASNSC(prior_mean="zero", **b3),
        "B-CASNSC-3 motion-only behaviours": lambda: CASNSC(behaviour_context=(), **b3),
        "B-CASNSC-3 corner frame": lambda: CASNSC(frame="corner", **b3),
        "B-CASNSC-3 +turns": lambda: CASNSC(behaviours=("keep", "wait", "left", "right"),
                                            **b3),
        "B-CASNSC-3 corner behaviour context": lambda: CASNSC(
            behaviour_context=("signals", "curbs"), **b3),
        "B-CASNSC-3 curb transitions": lambda: CASNSC(
            transition_features=("signals", "curbs"), **b3),
        "B-CASNSC-3 chord speed": lambda: CASNSC(rollout_speed="chord", speed_spread="none",
                                                 **b3),
        "B-CASNSC-3 chord speed spread": lambda: CASNSC(rollout_speed="chord",
                                                        speed_spread="training", **b3),
        "B-CASNSC-3 chord speed observed spread": lambda: CASNSC(
            rollout_speed="chord", speed_spread="observed", **b3),
        "B-CASNSC-3 auto speed observed spread": lambda: CASNSC(
            rollout_speed="auto", speed_spread="observed", **b3),
        "B-CASNSC-3 behaviours first": lambda: CASNSC(behaviour_labels="behaviours first",
                                                      **b3),
        "B-CASNSC-3 merged duplicates": lambda: CASNSC(merge_duplicates=0.95, **b3),
        "B-CASNSC-3 calibrated intent": lambda: CASNSC(calibrate_intent=True, **b3),
        "B-CASNSC-3 +turns calibrated intent": lambda: CASNSC(
            behaviours=("keep", "wait", "left", "right"), calibrate_intent=True, **b3),
    }
    if SMOKE or synthetic_tracks is not None:  # 3-4x slower fits: the headline rows only
        keep = ("CVM", "Base rates", "B-CASNSC-3") if SMOKE else (
            "CVM", "Base rates", "ASNSC-CV", "B-CASNSC-3", "B-CASNSC-3 mean speed", "B-CASNSC-3 CV mean",
            "B-CASNSC-3 corner frame", "B-CASNSC-3 +turns", "B-CASNSC-3 corner behaviour context",
            "B-CASNSC-3 curb transitions", "B-CASNSC-3 patterns only", "B-CASNSC-3 -prior-mean",
            "B-CASNSC-3 behaviours first",
            "B-CASNSC-3 auto speed observed spread", "B-CASNSC-3 merged duplicates")
        rows = {k: rows[k] for k in keep}
        if synthetic_tracks is not None:
            rows = {"CVM": rows.pop("CVM"),
                    "Oracle": lambda: RouteOracle(tracks=synthetic_tracks), **rows}
    return rows


def _merged(table: dict, path: Path, order: list) -> dict:
    """``table``'s rows put into the table already at ``path`` (same data, folds, seed and
    cases), in the row order ``order`` (rows it does not name last, rows ``order`` no longer
    has dropped); the new rows are stamped with :data:`DEFAULTS`."""
    old = json.loads(path.read_text())
    for key in ("dataset", "protocol", "n_cases", "folds", "seed"):
        if old.get(key) != table.get(key):
            raise SystemExit(f"{path}: {key} {old.get(key)!r} differs from this run's "
                             f"{table.get(key)!r}; run every row instead of --rows")
    new = {r["method"]: dict(r, defaults=DEFAULTS) for r in table["rows"]}
    rows = [new.pop(r["method"], r) for r in old["rows"] if r["method"] in order]
    rows += list(new.values())
    rank = {name: i for i, name in enumerate(order)}
    return dict(old, rows=sorted(rows, key=lambda r: rank.get(r["method"], len(rank))))


def _run(name: str, tracks, scene, protocol: str, out: Path, only=None) -> str:
    rows = methods(synthetic_tracks=tracks if name == "synthetic" else None)
    order = list(rows)
    if only is not None:  # the named rows this data set has
        rows = {k: v for k, v in rows.items() if k in ("CVM", "Base rates") or k in only}
    res = cross_validate(rows, tracks, scene,
                         protocol=protocol, folds=2 if SMOKE else 5, seed=0, dataset=name,
                         progress=not SMOKE, max_cases_per_fold=10 if SMOKE else None,
                         jobs=1 if SMOKE else JOBS)
    table = res.table()
    stem = name.split(":", 1)[-1].split(",")[0].replace("=", "")
    path = out / f"ablation_{stem}_{protocol}.json"
    if only is not None and path.exists():
        table = _merged(table, path, order)
    else:
        table["rows"] = [dict(r, defaults=DEFAULTS) for r in table["rows"]]
    path.write_text(json.dumps(table, indent=1))
    return table_markdown(table)


def main(argv: list[str]) -> int:
    only = None
    if "--rows" in argv:
        i = argv.index("--rows")
        only = [r.strip() for r in argv[i + 1].split(",") if r.strip()]
        argv = argv[:i] + argv[i + 2:]
        unknown = sorted(set(only) - set(methods()) - set(methods(synthetic_tracks=())))
        if unknown:
            raise SystemExit(f"--rows: unknown rows {unknown}")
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
                md.append(_run(f"sind:{rec.name}", rec.tracks, rec.scene, "sliding", out,
                               only))
    data = load_data_spec("synthetic:n_train=24,n_test=6" if SMOKE else "synthetic")
    md.append(_run("synthetic", data.tracks, data.scene, "decision", out, only))
    text = "\n\n".join(md)
    (out / "ablation.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
