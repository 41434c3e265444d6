"""Across SinD recordings: fit on one city's intersection, predict the other's pedestrians.

(Training on both recordings pooled is ``experiments/pooled_sind.py``.) CASNSC-3 predicts
from scene-relative features only (curb distances to the nearest corner, its signals, corner-frame velocities),
so a model fitted on one intersection can be *applied* to the other; this script measures
how well that carries over, beside constant velocity (which needs no training) and ASNSC-CV
(no map: world-position GPs with the constant-velocity prior mean and keep-going, so on
another intersection only its keep-going and its prior mean carry over).

    python experiments/transfer_sind.py [OUT_DIR] [--protocol sliding|decision]

Data root: ``$BAYES_CASNSC_SIND`` or ``../shared/data/sind`` beside the repository; the
script says so and exits 0 when the data or lanelet2 is missing. ``CI=1``: one direction,
24 training and 12 target tracks, light fits.
"""

import functools
import json
import os
import sys
from pathlib import Path

from bayes_casnsc import CASNSC
from bayes_casnsc.evaluation import evaluate_transfer, table_markdown
from bayes_casnsc.methods import standard_methods

SMOKE = "CI" in os.environ
#: Fit sizes of the smoke run (``CI``), lighter than the quick ones: it checks that the script
#: runs end to end, not its numbers.
SMOKE_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20)
REPO = Path(__file__).resolve().parents[1]
RECORDINGS = ("Chongqing/6_22_NR_1", "Changchun/changchun_pudong_507_009")


def main(argv: list[str]) -> int:
    protocol = "sliding"
    if "--protocol" in argv:
        protocol = argv[argv.index("--protocol") + 1]
        argv = [a for a in argv if a not in ("--protocol", protocol)]
    out = Path(argv[0]) if argv else REPO / "out" / "transfer_sind"
    root = Path(os.environ.get("BAYES_CASNSC_SIND", REPO.parent / "shared" / "data" / "sind"))
    if not all((root / r).is_dir() for r in RECORDINGS):
        print(f"SinD recordings not found under {root}; nothing to do")
        return 0
    try:
        from bayes_casnsc.data.sind import load_recording

        recs = [load_recording(root / r) for r in RECORDINGS]
    except ImportError as exc:
        print(f"skipped: {exc}")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    methods, _ = standard_methods(quick=SMOKE)
    # ASNSC-CV reads no map: its GPs see world positions of the other intersection, so only
    # its keep-going behaviour carries over
    names = ("CVM", "CASNSC-3") if SMOKE else ("CVM", "ASNSC-CV", "CASNSC-3", "B-CASNSC-3")
    methods = {k: methods[k] for k in names}
    if SMOKE:
        methods = {k: f if k == "CVM" else (lambda f=f: f().set_params(**SMOKE_FIT))
                   for k, f in methods.items()}
    if not SMOKE:  # B-CASNSC-3 with one option changed (the ablation's rows of these names):
        # the behaviour categorical without the scene context (as ASNSC-CV's) or always with
        # it (the default chooses on its labelled windows), the paper's mean speed without a
        # speed spread (the default before the speed and spread were chosen), the patterns
        # rolled out at the constant-velocity model's speed (and its speed error in the std),
        # the label windows labelled behaviours first
        variants = {"mean speed": dict(rollout_speed="mean", speed_spread="none"),
                    "motion-only behaviours": dict(behaviour_context=()),
                    "corner behaviour context": dict(behaviour_context=("signals", "curbs")),
                    "chord speed": dict(rollout_speed="chord", speed_spread="none"),
                    "chord speed spread": dict(rollout_speed="chord", speed_spread="training"),
                    "chord speed observed spread": dict(rollout_speed="chord",
                                                        speed_spread="observed"),
                    "auto speed observed spread": dict(rollout_speed="auto",
                                                       speed_spread="observed"),
                    "behaviours first": dict(behaviour_labels="behaviours first")}
        for name, over in variants.items():
            methods[f"B-CASNSC-3 {name}"] = functools.partial(
                CASNSC, feature_set="casnsc3", transition_model="bayes", **over)
    pairs = [(0, 1)] if SMOKE else [(0, 1), (1, 0)]
    md = []
    for a, b in pairs:
        src, dst = recs[a], recs[b]
        src_tracks, dst_tracks = src.tracks, dst.tracks
        if SMOKE:
            src_tracks = src_tracks.subset(src_tracks.ids[:24])
            dst_tracks = dst_tracks.subset(dst_tracks.ids[:12])
        res = evaluate_transfer(methods, src_tracks, src.scene, dst_tracks, dst.scene,
                                protocol=protocol, dataset=f"SinD {src.name} -> {dst.name}")
        table = res.table()
        (out / f"transfer_{src.name}_to_{dst.name}_{protocol}.json").write_text(
            json.dumps(table, indent=1))
        md.append(table_markdown(table))
    text = "\n\n".join(md)
    (out / f"transfer_sind_{protocol}.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
