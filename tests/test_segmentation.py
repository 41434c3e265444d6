import numpy as np
import pytest
import torch

from bayes_casnsc.casnsc import CASNSC
from bayes_casnsc.casnsc.fitting import seed_pieces
from bayes_casnsc.data import Track
from bayes_casnsc.dictionary.grid import GridSpec, encode_tracks
from bayes_casnsc.dictionary.segmentation import _merge_short_runs, purity, runs, segment_tracks
from bayes_casnsc.dictionary.sparse_coding import DictionaryConfig, SparseDictionary
from bayes_casnsc.kinematics import unit_velocity


def test_runs():
    assert runs(np.array([3, 3, 1, 1, 1, 3])) == [(3, 0, 2), (1, 2, 5), (3, 5, 6)]
    assert runs(np.array([], dtype=int)) == []


def test_purity_by_hand():
    # atom 0 covers true {a, a, b}: majority 2; atom 1 covers {b, b}: majority 2 -> 4 / 5
    assert purity([np.array([0, 0, 0, 1, 1])], [np.array([7, 7, 8, 8, 8])]) == pytest.approx(0.8)
    # the mask drops the third sample -> (2 + 2) / 4
    assert purity([np.array([0, 0, 0, 1, 1])], [np.array([7, 7, 8, 8, 8])],
                  [np.array([1, 1, 0, 1, 1], bool)]) == pytest.approx(1.0)


def test_short_runs_merge_into_the_better_neighbour():
    lab = np.array([0] * 10 + [1] * 2 + [2] * 10)
    scores = np.zeros((22, 3))
    scores[10:12, 2] = 1.0  # the short run of atom 1 scores better under atom 2
    np.testing.assert_array_equal(_merge_short_runs(lab, scores, 5), [0] * 10 + [2] * 12)


def _walks(dt=0.1, reps=3):
    """Three approaches into a centre (from W, S, SW) times three departures (to E, N, NE):
    nine routes built from six parts, so parts explain the data better than whole routes."""
    dirs = {"W": np.array([1.0, 0.0]), "S": np.array([0.0, 1.0]),
            "SW": np.array([1.0, 1.0]) / np.sqrt(2)}
    out = {"E": np.array([1.0, 0.0]), "N": np.array([0.0, 1.0]),
           "NE": np.array([1.0, 1.0]) / np.sqrt(2)}
    t = np.arange(0, 20, dt)
    tracks, routes = [], []
    for a, da in dirs.items():
        for b, db in out.items():
            for r in range(reps):
                s = 1.2 * t
                p = np.where((t < 10)[:, None], (s[:, None] - 12.0) * da, (s[:, None] - 12.0) * db)
                p = p + 0.05 * np.sin(0.7 * t + 3 * r)[:, None] + np.array([0.3, 0.3])
                tracks.append(Track(f"{a}-{b}-{r}", t, p))
                routes.append((a, b))
    return tracks, routes


def test_transition_counts_on_recombined_walks():
    dt = 0.1
    tracks, routes = _walks(dt)
    grid = GridSpec.from_bounds((-14, -14, 14, 14), 2.0)
    Z = encode_tracks(tracks, grid, dt)
    pieces = encode_tracks(seed_pieces(tracks, n_pieces=2, seed=0), grid, dt)
    dic = SparseDictionary(DictionaryConfig(n_atoms=6, lam=0.1)).fit(Z, init_candidates=pieces)
    seg = segment_tracks(tracks, dic.atoms_, dic.codes_, grid, dt, min_length=15)
    seqs = seg.sequences()
    assert all(len(s) == 2 for s in seqs), seqs
    # one atom per approach and one per departure, shared across the routes that use them
    first = {a: {s[0] for s, r in zip(seqs, routes) if r[0] == a} for a in ("W", "S", "SW")}
    second = {b: {s[1] for s, r in zip(seqs, routes) if r[1] == b} for b in ("E", "N", "NE")}
    assert all(len(v) == 1 for v in (*first.values(), *second.values()))
    atoms = [next(iter(v)) for v in (*first.values(), *second.values())]
    assert len(set(atoms)) == 6
    T = seg.transitions
    for a in first.values():
        i = next(iter(a))
        assert T[i, i] == 9  # three departures x three repetitions use this approach
        for b in second.values():
            assert T[i, next(iter(b))] == 3
    assert seg.ends.sum() == len(tracks)


@pytest.mark.slow
def test_segmentation_recovers_simulator_segments():
    """On the default synthetic intersection (218 training tracks) the default dictionary
    segments moving samples into atoms that match the simulator's 24 route segments."""
    from bayes_casnsc.data.synthetic import make_dataset

    ds = make_dataset(seed=0)
    m = CASNSC()  # defaults: K = 24, lambda = 0.1, 2 m cells, min_segment = 15
    stage = m.learn_dictionary(ds.train, ds.scene)
    dic, seg = stage.dictionary, stage.segmentation
    mask = [unit_velocity(tr.xy, m.dt)[2] for tr in ds.train]
    p = purity(seg.labels, [tr.labels for tr in ds.train], mask)
    print(f"segmentation purity on the default synthetic dataset: {p:.3f}")
    assert p >= 0.78
    # whole-route atoms would give one run per track; parts give several
    assert np.mean([len(s) for s in seg.sequences()]) > 2.5
    assert torch.isfinite(dic.atoms_).all()
