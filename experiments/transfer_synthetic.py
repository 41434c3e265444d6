"""Transfer to a new intersection: train on the default synthetic geometry, test on the
second geometry (other road and sidewalk widths, corner radius, rotation and offset).

Probes the paper's claim that curb-relative features (CASNSC-3) carry over to new
intersections; ASNSC (world positions) and constant velocity are the references, the project's
model (B-CASNSC-3) and ASNSC-CV the map-free variant (both full size only), and ``Oracle`` (the
simulator's true route probabilities on the target) the best any predictor can reach there.

    python experiments/transfer_synthetic.py [OUT_DIR]
"""

import json
import os
import sys
from pathlib import Path

from bayes_casnsc.data.synthetic import TRANSFER_GEOMETRY, RouteOracle, make_dataset
from bayes_casnsc.evaluation import evaluate_transfer, table_markdown
from bayes_casnsc.methods import standard_methods

SMOKE = "CI" in os.environ
#: Fit sizes of the smoke run (``CI``), lighter than the quick ones: it checks that the script
#: runs end to end, not its numbers.
SMOKE_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20)

if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/transfer")
    out.mkdir(parents=True, exist_ok=True)
    src = make_dataset(seed=0, n_train=40 if SMOKE else 218, n_test=5 if SMOKE else 55)
    dst = make_dataset(seed=1, n_train=20 if SMOKE else 150, n_test=5 if SMOKE else 50,
                       geometry=TRANSFER_GEOMETRY)
    test = dst.train.concat(dst.test)
    methods, _ = standard_methods(quick=SMOKE)
    rows = ("CVM", "ASNSC", "CASNSC-3") + (() if SMOKE else ("ASNSC-CV", "B-CASNSC-3"))
    methods = {k: methods[k] for k in rows}
    if SMOKE:
        methods = {k: f if k == "CVM" else (lambda f=f: f().set_params(**SMOKE_FIT))
                   for k, f in methods.items()}
    # the best any predictor can reach on the target: the simulator's route probabilities
    methods = {"CVM": methods.pop("CVM"),
               "Oracle": lambda: RouteOracle(tracks=test, geometry=TRANSFER_GEOMETRY),
               **methods}
    res = evaluate_transfer(methods, src.train, src.scene, test, dst.scene,
                            dataset="synthetic default -> synthetic TRANSFER_GEOMETRY")
    table = res.table()
    (out / "transfer.json").write_text(json.dumps(table, indent=1))
    md = table_markdown(table)
    (out / "transfer.md").write_text(md)
    print(md)
