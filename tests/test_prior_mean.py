"""The constant-velocity prior mean of the GP patterns (``prior_mean="constant_velocity"``)."""

import numpy as np
import pytest
from helpers import decision_windows
from reference import assert_predict_matches_loop

from bayes_casnsc import CASNSC, ParameterError, Track
from bayes_casnsc.casnsc.reference import gpytorch_reference_predict
from bayes_casnsc.kinematics import (
    causal_heading,
    chord_velocity,
    observed_speed,
    rollout_speed,
    start_direction,
    unit_velocity,
)

SMALL = dict(n_atoms=12, gp_iters=20, max_points_per_gp=150, dict_max_iter=80)


@pytest.fixture(scope="module")
def cv_casnsc3(small_dataset):
    return CASNSC(feature_set="casnsc3", prior_mean="constant_velocity", **SMALL).fit(
        small_dataset.train, small_dataset.scene)


def test_far_from_the_data_every_pattern_keeps_the_observed_velocity(cv_casnsc3, small_dataset):
    """Known answer: 1 km away the GPs see no data, so every candidate is the straight line
    p_0 + s t d_0 at the observed speed and heading (the constant-velocity model)."""
    t = np.arange(26) * 0.1
    d = np.array([np.cos(0.4), np.sin(0.4)])
    xy = np.array([1000.0, -800.0]) + 1.3 * t[:, None] * d
    pred = cv_casnsc3.predict(Track("far", t, xy), small_dataset.scene, float(t[-1]))
    h = np.arange(1, 51) * 0.1
    straight = xy[-1] + 1.3 * h[:, None] * start_direction(xy)
    for path in pred.paths:
        np.testing.assert_allclose(path, straight, atol=1e-6)


def test_batched_path_equals_the_references(cv_casnsc3, small_dataset):
    for win in decision_windows(small_dataset, 3):
        pred = assert_predict_matches_loop(cv_casnsc3, win, small_dataset.scene)
    g = gpytorch_reference_predict(cv_casnsc3, win.observed, small_dataset.scene, win.t_now)
    np.testing.assert_allclose(pred.paths, g.paths, atol=1e-6)
    np.testing.assert_allclose(pred.weights, g.weights, atol=1e-6)


def test_patterns_are_fitted_on_residuals_from_the_heading(cv_casnsc3, small_dataset):
    """A straight walk along its own heading has residual ~0: the GP targets are small where
    the pedestrian keeps on, unlike the unit velocities of the zero-mean model."""
    Y = np.concatenate([gp.Y.T.numpy() for gp in cv_casnsc3.gps_.values()])  # (n, 2)
    assert np.median(np.linalg.norm(Y, axis=1)) < 0.3


def test_causal_heading_uses_no_later_sample():
    rng = np.random.default_rng(0)
    xy = np.cumsum(rng.normal(size=(40, 2)), 0)
    h = causal_heading(xy)
    later = xy.copy()
    later[21:] += 10.0
    np.testing.assert_array_equal(causal_heading(later)[:21], h[:21])


def test_unknown_prior_mean_is_refused(small_dataset):
    with pytest.raises(ParameterError, match="prior_mean must be one of"):
        CASNSC(prior_mean="cv").fit(small_dataset.train)


def _slowing_walk_far_away():
    """26 samples 1 km from the data, along one heading, slowing from 1.6 to 0.6 m/s."""
    t = np.arange(26) * 0.1
    d = np.array([np.cos(0.4), np.sin(0.4)])
    s = 1.6 * t - 0.2 * t ** 2  # speed 1.6 - 0.4 t
    return Track("slowing", t, np.array([1000.0, -800.0]) + s[:, None] * d), t


def test_rollout_speed_rules_have_known_answers():
    """``"chord"`` is the constant-velocity model's speed over the last 0.5 s, ``"mean"`` the
    mean speed of the moving samples (the paper's)."""
    tr, t = _slowing_walk_far_away()
    _, speed, moving = unit_velocity(tr.xy, 0.1, 0.2)
    chord = rollout_speed(tr.xy, 0.1, speed, moving, "chord")
    np.testing.assert_allclose(chord, 1.6 - 0.4 * (2.5 + 2.0) / 2, atol=1e-12)  # 0.7 m/s
    np.testing.assert_allclose(rollout_speed(tr.xy, 0.1, speed, moving, "mean"),
                               observed_speed(speed, moving))
    assert observed_speed(speed, moving) > 1.0 > chord
    with pytest.raises(ValueError, match="rollout speed rule"):
        rollout_speed(tr.xy, 0.1, speed, moving, "last")


def test_the_chord_speed_makes_a_slowing_pedestrian_keep_on_as_cvm(cv_casnsc3, small_dataset,
                                                                   tmp_path):
    """Known answer away from the data: with ``rollout_speed="chord"`` every candidate is the
    constant-velocity model's path; the default with the counts (``"auto"``: the paper's
    ``"mean"``) rolls out at the mean observed speed. The choice survives save and load."""
    tr, t = _slowing_walk_far_away()
    h = np.arange(1, 51)[:, None] * 0.1
    _, speed, moving = unit_velocity(tr.xy, 0.1, cv_casnsc3.min_speed)
    assert cv_casnsc3.rollout_rule == "mean"  # "auto" is the paper's with the counts
    default = cv_casnsc3.rollout_speed
    slow = cv_casnsc3.predict(tr, small_dataset.scene, float(t[-1]))
    step = float(observed_speed(speed, moving)) * 0.1
    np.testing.assert_allclose(np.linalg.norm(np.diff(slow.paths[0], axis=0), axis=1), step,
                               rtol=1e-9)
    try:
        chord = cv_casnsc3.set_params(rollout_speed="chord")
        pred = chord.predict(tr, small_dataset.scene, float(t[-1]))
        for path in pred.paths:
            np.testing.assert_allclose(path, tr.xy[-1] + h * chord_velocity(tr.xy, 0.1),
                                       atol=1e-6)
        assert CASNSC.load(chord.save(tmp_path / "m.pt")).rollout_speed == "chord"
        for win in decision_windows(small_dataset, 2):  # the reference follows the rule
            assert_predict_matches_loop(chord, win, small_dataset.scene)
    finally:
        cv_casnsc3.set_params(rollout_speed=default)
    with pytest.raises(ParameterError, match="rollout_speed must be one of"):
        CASNSC(rollout_speed="last").fit(small_dataset.train)
