"""The route oracle beside CVM on the synthetic intersection (decision protocol, Table I folds).

``Oracle`` (:class:`~bayes_casnsc.data.synthetic.RouteOracle`) weights one candidate per
first-decision route by the simulator's true choice probabilities (the route taken is its
true future, the others walk their nominal centre lines): the best a predictor of the route
can reach in expectation. Same data, folds and seed as Table I and the ablation, so its
cases are theirs.

    python experiments/oracle_synthetic.py [OUT_DIR]

Writes ``OUT_DIR/oracle_synthetic_decision.json`` (the Table I contract) and prints its
Markdown. ``CI=1``: a tiny data set, two folds.
"""

import json
import os
import sys
from pathlib import Path

from bayes_casnsc import ConstantVelocity
from bayes_casnsc.data.spec import load_data_spec
from bayes_casnsc.data.synthetic import RouteOracle
from bayes_casnsc.evaluation import cross_validate, table_markdown

SMOKE = "CI" in os.environ
REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else REPO / "out" / "oracle_synthetic"
    out.mkdir(parents=True, exist_ok=True)
    data = load_data_spec("synthetic:n_train=40,n_test=10" if SMOKE else "synthetic")
    methods = {"CVM": ConstantVelocity, "Oracle": lambda: RouteOracle(tracks=data.tracks)}
    res = cross_validate(methods, data.tracks, data.scene, protocol="decision",
                         folds=2 if SMOKE else 5, seed=0, dataset="synthetic")
    table = res.table()
    (out / "oracle_synthetic_decision.json").write_text(json.dumps(table, indent=1))
    print(table_markdown(table))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
