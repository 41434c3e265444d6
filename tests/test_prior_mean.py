"""The constant-velocity prior mean of the GP patterns (``prior_mean="constant_velocity"``)."""

import numpy as np
import pytest
from helpers import decision_windows
from reference import assert_predict_matches_loop

from bayes_casnsc import CASNSC, ParameterError, Track
from bayes_casnsc.casnsc.reference import gpytorch_reference_predict
from bayes_casnsc.kinematics import causal_heading, start_direction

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
