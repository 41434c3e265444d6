"""How the dictionary size K and the L1 weight lambda were chosen.

For each (K, lambda) the ASNSC dictionary is learned on the synthetic intersection's 218
*training* tracks, the tracks are segmented, and the purity of the atom labels against the
simulator's 24 ground-truth route segments is printed with the mean number of runs per
track. No test track is used.

    python experiments/dictionary_scan.py
"""

import os
import time

from bayes_casnsc import CASNSC
from bayes_casnsc.data.synthetic import make_dataset
from bayes_casnsc.dictionary.segmentation import purity
from bayes_casnsc.kinematics import unit_velocity

SMOKE = "CI" in os.environ
GRID = [(16, 1.0), (24, 1.0), (24, 0.3), (24, 0.1), (32, 0.1), (24, 3.0)]
#: Dictionary-learning options beside (K, lambda): the estimator's defaults, and in the smoke
#: run (``CI``), which checks that the scan runs, not its numbers, 20 outer iterations.
LEARN = {}
if SMOKE:
    GRID = [(8, 0.1), (8, 1.0)]
    LEARN = dict(dict_max_iter=20)


def scan(tracks, scene, grid=GRID):
    rows = []
    mask = [unit_velocity(tr.xy, 0.1)[2] for tr in tracks]
    truth = [tr.labels for tr in tracks]
    for K, lam in grid:
        t0 = time.perf_counter()
        seg = CASNSC(n_atoms=K, lam=lam, **LEARN).learn_dictionary(tracks, scene).segmentation
        runs = sum(len(s) for s in seg.sequences()) / len(tracks)
        rows.append((K, lam, purity(seg.labels, truth, mask), runs, time.perf_counter() - t0))
    return rows


if __name__ == "__main__":
    ds = make_dataset(seed=0, n_train=40 if SMOKE else 218, n_test=5 if SMOKE else 55)
    print("| K | lambda | purity | runs per track | time (s) |\n|---|---|---|---|---|")
    for K, lam, p, r, s in scan(ds.train, ds.scene):
        print(f"| {K} | {lam} | {p:.3f} | {r:.2f} | {s:.1f} |")
