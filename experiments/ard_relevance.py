"""ARD relevance across feature sets on the synthetic intersection.

Fits ASNSC and CASNSC-1/2/3 on the 218 training tracks and prints, per feature, the median
and inter-quartile range of the fitted length scales over every GP (both outputs), with the
median relevance 1 / l; writes a box-plot figure. Same as ``bayes-casnsc ard``.

    python experiments/ard_relevance.py [OUT_DIR]
"""

import os
import sys

from bayes_casnsc.cli import main

SMOKE = "CI" in os.environ

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "out/ard"
    args = ["ard", "--out", out, "--no-progress"]
    if SMOKE:
        args += ["--data", "synthetic:n_train=20,n_test=5", "--quick"]
    sys.exit(main(args))
