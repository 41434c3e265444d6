"""Table I on the built-in synthetic intersection (decision protocol), as the CLI runs it.

    python experiments/table1_synthetic.py [OUT_DIR]

With ``CI`` in the environment (the test suite) it runs the ``--quick`` configuration on a
tiny data set with two folds.
"""

import os
import sys

from bayes_casnsc.cli import main

SMOKE = "CI" in os.environ

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "out/table1_synthetic"
    args = ["reproduce", "--data", "synthetic", "--protocol", "decision", "--out", out]
    if SMOKE:
        args = ["reproduce", "--data", "synthetic:n_train=40,n_test=10", "--quick", "--folds",
                "2", "--methods", "CVM,ASNSC", "--no-progress", "--out", out]
    sys.exit(main(args))
