"""Intent classes of futures and candidates, intent probabilities and their scores."""

import numpy as np
import pytest

from bayes_casnsc.data.tracks import Track
from bayes_casnsc.evaluation import intent as I
from bayes_casnsc.evaluation import metrics as M
from bayes_casnsc.evaluation.intent import INTENTS
from bayes_casnsc.evaluation.protocols import case_stratum, future_mean_speed

DT = 0.1
S, L, R, STOP = (INTENTS.index(k) for k in ("straight", "left", "right", "stop"))


def _walk(start, headings_deg, speed, dt=DT):
    """Positions after ``start``, one step per heading (degrees) at ``speed`` (m/s)."""
    a = np.radians(np.asarray(headings_deg, dtype=float))
    steps = speed * dt * np.stack([np.cos(a), np.sin(a)], -1)
    return np.asarray(start, dtype=float) + np.cumsum(steps, axis=0)


def _observed(n=26, speed=1.3):
    """``n`` observed positions walking east from the origin."""
    return np.vstack([np.zeros((1, 2)), _walk([0, 0], np.zeros(n - 1), speed)])


def _future(obs, heading_deg, speed, H=50):
    return _walk(obs[-1], np.full(H, heading_deg), speed)


def _rot(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


# ----------------------------------------------------------------------------------------
# classes
# ----------------------------------------------------------------------------------------


def test_hand_built_tracks_get_their_class():
    obs = _observed()
    futures = {
        S: _future(obs, 0.0, 1.3),
        L: _future(obs, 90.0, 1.3),  # a 90-degree left turn (counter-clockwise)
        R: _future(obs, -90.0, 1.3),
        STOP: obs[-1] + 0.02 * np.sin(np.arange(50))[:, None],  # standing, jittering
    }
    for want, fut in futures.items():
        assert I.intent_class(obs, fut, DT) == want, INTENTS[want]
    # a turn that starts after two seconds straight: the chord to the last point decides
    bend = np.vstack([_future(obs, 0.0, 1.3, H=20), _walk(obs[-1] + [2.6, 0], np.full(30, 90.0), 1.3)])
    assert I.intent_class(obs, bend, DT) == L
    batch = I.intent_class(np.stack([obs] * 4), np.stack([futures[k] for k in (S, L, R, STOP)]), DT)
    assert batch.dtype == np.int64 and batch.tolist() == [S, L, R, STOP]


@pytest.mark.parametrize("deg, want", [(25.0, S), (-25.0, S), (35.0, L), (-35.0, R),
                                       (150.0, L), (-150.0, R), (180.0, L)])
def test_the_30_degree_threshold_and_its_sign(deg, want):
    obs = _observed()
    assert I.intent_class(obs, _future(obs, deg, 1.3), DT) == want


@pytest.mark.parametrize("speed, want", [(0.25, STOP), (0.35, S), (0.0, STOP)])
def test_the_stop_speed_is_path_length_over_duration(speed, want):
    obs = _observed()
    fut = _future(obs, 0.0, speed)
    assert I.intent_class(obs, fut, DT) == want
    # the same number as the stratum's speed, from the last observed position
    path = np.vstack([obs[-1:], fut])
    assert future_mean_speed(path, 50 * DT) == pytest.approx(speed, abs=1e-12)
    # a slow future that turns is still a stop: the speed comes first
    assert I.intent_class(obs, _future(obs, 90.0, 0.25), DT) == STOP


def test_classes_match_the_strata():
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(60):
        heading = np.concatenate([np.zeros(20), np.full(5, rng.uniform(-60, 60))])
        fut_deg, speed = rng.uniform(-120, 120), rng.choice([0.2, 1.2])
        xy = np.vstack([np.zeros((1, 2)), _walk([0, 0], heading, 1.3)])
        xy = np.vstack([xy, _future(xy, fut_deg, speed)])
        xy += rng.normal(0, 0.003, xy.shape)
        win = Track("t", DT * np.arange(len(xy)), xy).window(2.5)
        cls = INTENTS[I.intent_class(win.observed.xy, win.future.xy, DT)]
        stratum = {"straight": "straight", "left": "turning", "right": "turning",
                   "stop": "stopping"}[cls]
        assert stratum == case_stratum(win)
        seen.add(cls)
    assert seen == set(INTENTS)


def test_chord_s_reads_only_the_last_seconds():
    # east for 2 s, then north for the last 0.5 s; the future goes north
    obs = np.vstack([np.zeros((1, 2)), _walk([0, 0], [0.0] * 20 + [90.0] * 5, 1.3)])
    fut = _future(obs, 90.0, 1.3)
    assert I.intent_class(obs, fut, DT) == L  # whole-observation chord: ~76 degrees left
    assert I.intent_class(obs, fut, DT, chord_s=0.5) == S
    # a chord longer than the observation is the whole observation
    assert I.intent_class(obs, fut, DT, chord_s=10.0) == L


def test_zero_chord_is_straight_unless_stopped():
    obs = np.zeros((26, 2))
    assert I.intent_class(obs, _future(obs, 123.0, 1.3), DT) == S
    assert I.intent_class(obs, _future(obs, 123.0, 0.1), DT) == STOP


def test_rotating_and_moving_the_scene_keeps_the_classes():
    rng = np.random.default_rng(0)
    N, J = 40, 6
    obs = np.cumsum(rng.normal(0.1, 0.1, (N, 26, 2)), axis=1)
    pace = rng.choice([0.1, 1.0], size=(N, J, 1, 1))  # some candidates stop
    cand = obs[:, None, -1:] + np.cumsum(rng.normal(0, 0.12, (N, J, 50, 2)) * pace, axis=2)
    base = I.intent_class(obs, cand, DT)
    assert set(np.unique(base)) == {S, L, R, STOP}
    for theta in (0.3, np.pi / 2, 2.0, -2.9):
        Q, shift = _rot(theta), rng.normal(0, 50, 2)
        assert np.array_equal(I.intent_class(obs @ Q.T + shift, cand @ Q.T + shift, DT), base)
    # a mirror swaps left and right
    mirror = np.array([1.0, -1.0])
    swapped = np.choose(base, [S, R, L, STOP])
    assert np.array_equal(I.intent_class(obs * mirror, cand * mirror, DT), swapped)


def test_candidates_are_classified_one_by_one():
    rng = np.random.default_rng(1)
    obs = np.cumsum(rng.normal(0.1, 0.1, (5, 26, 2)), axis=1)
    cand = obs[:, None, -1:] + np.cumsum(rng.normal(0, 0.12, (5, 4, 50, 2)), axis=2)
    got = I.intent_class(obs, cand, DT)
    assert got.shape == (5, 4)
    for i in range(5):
        for j in range(4):
            assert got[i, j] == I.intent_class(obs[i], cand[i, j], DT)


# ----------------------------------------------------------------------------------------
# probabilities
# ----------------------------------------------------------------------------------------


def _set():
    obs = _observed()
    paths = np.stack([_future(obs, 0.0, 1.3), _future(obs, 5.0, 1.2), _future(obs, 90.0, 1.3),
                      _future(obs, -80.0, 1.0), _future(obs, 0.0, 0.1)])
    weights = np.array([0.4, 0.2, 0.25, 0.1, 0.05])
    return obs, paths, weights


def test_probabilities_sum_the_weights_per_class():
    obs, paths, weights = _set()
    p = I.intent_probabilities(obs, paths, weights, DT)
    assert np.allclose(p, [0.6, 0.25, 0.1, 0.05], atol=1e-12)
    # a single candidate with all the weight (constant velocity) says its class with certainty
    assert np.array_equal(I.intent_probabilities(obs, paths[:1], [1.0], DT), [1.0, 0, 0, 0])


def test_probabilities_ignore_order_scale_and_padding():
    obs, paths, weights = _set()
    p = I.intent_probabilities(obs, paths, weights, DT)
    perm = np.array([3, 0, 4, 2, 1])
    assert np.allclose(I.intent_probabilities(obs, paths[perm], weights[perm], DT), p, atol=1e-15)
    assert np.allclose(I.intent_probabilities(obs, paths, 7.5 * weights, DT), p, atol=1e-15)
    pad_paths = np.concatenate([paths, np.zeros((3,) + paths.shape[1:])])
    pad_w = np.concatenate([weights, np.zeros(3)])
    assert np.allclose(I.intent_probabilities(obs, pad_paths, pad_w, DT), p, atol=1e-15)
    # batched, with one case padded
    batch = I.intent_probabilities(np.stack([obs, obs]), np.stack([pad_paths, pad_paths]),
                                 np.stack([pad_w, np.r_[1.0, np.zeros(7)]]), DT)
    assert batch.shape == (2, 4)
    assert np.allclose(batch[0], p) and np.array_equal(batch[1], [1.0, 0, 0, 0])


def test_probability_inputs_are_checked():
    obs, paths, weights = _set()
    with pytest.raises(ValueError, match="weights"):
        I.intent_probabilities(obs, paths, np.r_[np.nan, weights[1:]], DT)
    with pytest.raises(ValueError, match="weights"):
        I.intent_probabilities(obs, paths, weights[:3], DT)
    with pytest.raises(ValueError, match="weights"):
        I.intent_probabilities(obs, paths, -weights, DT)
    with pytest.raises(ValueError, match="paths"):
        I.intent_probabilities(obs, paths[..., :1], weights, DT)
    with pytest.raises(ValueError, match="paths"):
        I.intent_probabilities(np.stack([obs, obs]), paths, weights, DT)
    with pytest.raises(ValueError, match="observed_xy"):
        I.intent_class(obs[:1], paths[0], DT)
    with pytest.raises(ValueError, match="future_xy"):
        I.intent_class(obs, paths[0, :, :1], DT)
    with pytest.raises(ValueError, match="future_xy"):
        I.intent_class(np.stack([obs, obs]), paths[:3], DT)
    with pytest.raises(ValueError, match="dt"):
        I.intent_class(obs, paths[0], 0.0)
    with pytest.raises(ValueError, match="chord_s"):
        I.intent_class(obs, paths[0], DT, chord_s=0.01)
    with pytest.raises(ValueError, match="turn_deg"):
        I.intent_class(obs, paths[0], DT, turn_deg=200.0)


# ----------------------------------------------------------------------------------------
# scores
# ----------------------------------------------------------------------------------------


def test_log_score_and_brier_known_answers():
    proba = np.array([[0.7, 0.1, 0.2, 0.0], [0.7, 0.1, 0.2, 0.0], [1.0, 0, 0, 0],
                      [0.25, 0.25, 0.25, 0.25]])
    truth = np.array([S, STOP, S, R])
    assert np.allclose(I.intent_log_score(proba, truth),
                       [np.log(0.7), np.log(1e-3), 0.0, np.log(0.25)])
    assert I.intent_log_score(proba[1], STOP, floor=0.01) == pytest.approx(np.log(0.01))
    assert np.allclose(I.intent_brier(proba, truth),
                       [0.09 + 0.01 + 0.04, 0.49 + 0.01 + 0.04 + 1, 0.0, 0.75])
    assert I.intent_brier([0, 1.0, 0, 0], S) == pytest.approx(2.0)
    # class names are accepted for the truth
    assert np.array_equal(I.intent_brier(proba, [INTENTS[t] for t in truth]),
                          I.intent_brier(proba, truth))


def test_ece_and_reliability_are_the_top_class_pairs():
    rng = np.random.default_rng(2)
    proba = rng.dirichlet(np.ones(4), size=500)
    truth = np.array([rng.choice(4, p=p) for p in proba])  # calibrated by construction
    conf, hit = proba.max(1), proba.argmax(1) == truth
    assert I.intent_ece(proba, truth) == pytest.approx(M.expected_calibration_error(conf, hit))
    assert I.intent_ece(proba, truth) < 0.08
    bins = I.intent_reliability(proba, truth, n_bins=5)
    ref = M.calibration_bins(conf, hit, 5)
    assert bins.count.sum() == 500 and np.array_equal(bins.count, ref.count)
    assert np.allclose(bins.accuracy, ref.accuracy, equal_nan=True)
    # always "straight" with certainty: ECE = 1 - accuracy, every pair in the last bin
    certain = np.tile([1.0, 0, 0, 0], (500, 1))
    assert I.intent_ece(certain, truth) == pytest.approx(1 - np.mean(truth == S))
    assert I.intent_reliability(certain, truth).count[-1] == 500


def test_score_inputs_are_checked():
    good = np.array([[0.5, 0.5, 0.0, 0.0]])
    with pytest.raises(ValueError, match="proba"):
        I.intent_brier([[0.5, 0.5, 0.0]], [0])
    with pytest.raises(ValueError, match="proba"):
        I.intent_log_score([[0.5, 0.6, 0.0, 0.0]], [0])
    with pytest.raises(ValueError, match="proba"):
        I.intent_ece([[1.5, -0.5, 0.0, 0.0]], [0])
    with pytest.raises(ValueError, match="proba"):
        I.intent_brier([[np.nan, 0.5, 0.5, 0.0]], [0])
    with pytest.raises(ValueError, match="truth"):
        I.intent_brier(good, [4])
    with pytest.raises(ValueError, match="truth"):
        I.intent_brier(good, [0, 1])
    with pytest.raises(ValueError, match="truth"):
        I.intent_brier(good, ["turn"])
    with pytest.raises(ValueError, match="floor"):
        I.intent_log_score(good, [0], floor=0.0)
    with pytest.raises(ValueError, match="n_bins"):
        I.intent_reliability(good, [0], n_bins=0)


def test_probabilities_of_one_class_stay_in_the_unit_interval():
    """Seven weights whose normalised sum rounds a few ulps above 1 (found by a seeded search):
    the scores' check that probabilities lie in [0, 1] must accept the set."""
    from bayes_casnsc.evaluation.intent import intent_log_score, intent_probabilities

    obs = np.stack([np.arange(25) * 0.12, np.zeros(25)], 1)
    t = np.arange(1, 51) * 0.1
    paths = np.stack([obs[-1] + np.stack([1.2 * t, 0 * t], 1)] * 7)
    w = [0.450339366649287, 0.7963242702872942, 0.23064220899374743, 0.05202130106440961,
         0.4045518398215282, 0.19851304450925533, 0.0907530456191219]
    p = intent_probabilities(obs, paths, w, 0.1)
    assert p.max() <= 1.0 and p[0] == 1.0
    assert intent_log_score(p, 0) == 0.0
