import numpy as np
import pytest
import torch

from bayes_casnsc.patterns.gp import (
    GPConfig,
    GPPosterior,
    fit_motion_gp,
    fit_motion_gps,
    subsample_indices,
)


def flow_data(n=200, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-5, 5, size=(n, 2))
    ang = 0.2 * X[:, 0]
    U = np.c_[np.cos(ang), np.sin(ang)] + 0.05 * rng.normal(size=(n, 2))
    return X, U


def test_cached_posterior_matches_gpytorch():
    X, U = flow_data()
    post = fit_motion_gp(X, U, GPConfig(n_iter=30))
    model, lik = post.gpytorch_model()
    Xs = torch.from_numpy(np.random.default_rng(1).uniform(-6, 6, size=(40, 2)))
    mean, var = post.predict(Xs)
    with torch.no_grad():
        f = model(Xs.expand(1, 2, *Xs.shape))
    np.testing.assert_allclose(mean.numpy(), f.mean[0].T.numpy(), atol=1e-6)
    np.testing.assert_allclose(var.numpy(), f.variance[0].T.numpy(), atol=1e-6)


def test_batched_fit_equals_separate_fits():
    cfg = GPConfig(n_iter=15, max_points=100)
    data = [flow_data(150, seed=s) for s in range(3)] + [flow_data(60, seed=9)]
    together = fit_motion_gps(data, cfg)
    for (X, U), post in zip(data, together):
        alone = fit_motion_gp(X, U, cfg)
        np.testing.assert_allclose(post.lengthscale.numpy(), alone.lengthscale.numpy(), rtol=1e-6)
        np.testing.assert_allclose(post.noise.numpy(), alone.noise.numpy(), rtol=1e-6)
    assert [p.n for p in together] == [100, 100, 100, 60]


def test_fit_learns_the_flow_field():
    X, U = flow_data(300)
    post = fit_motion_gp(X, U, GPConfig(n_iter=60))
    Xs = np.array([[0.0, 0.0], [3.0, 1.0], [-4.0, -2.0]])
    mean, var = post.predict(torch.from_numpy(Xs))
    truth = np.c_[np.cos(0.2 * Xs[:, 0]), np.sin(0.2 * Xs[:, 0])]
    np.testing.assert_allclose(mean.numpy(), truth, atol=0.05)
    # far from the data the GP reverts to its prior (mean 0, variance = outputscale)
    m_far, v_far = post.predict(torch.tensor([[100.0, 100.0]], dtype=torch.float64))
    assert np.all(np.abs(m_far.numpy()) < 1e-6)
    np.testing.assert_allclose(v_far.numpy().ravel(), post.outputscale.numpy(), rtol=1e-6)
    # the likelihood prefers data that follow the field
    good = post.log_likelihood(torch.from_numpy(Xs), torch.from_numpy(truth))
    bad = post.log_likelihood(torch.from_numpy(Xs), torch.from_numpy(-truth))
    assert good > bad + 10


def test_points_are_capped_and_subsampling_is_deterministic():
    X, U = flow_data(1000)
    post = fit_motion_gp(X, U, GPConfig(max_points=120, n_iter=2))
    assert post.n == 120
    a = subsample_indices(1000, 120)
    b = subsample_indices(1000, 120)
    np.testing.assert_array_equal(a, b)
    assert a.size == 120 and np.all(np.diff(a) > 0)
    np.testing.assert_array_equal(subsample_indices(50, 120), np.arange(50))


def test_jitter_escalation_on_duplicate_points():
    # identical inputs make K rank one; a noise of -5e-5 (as if rounding had eaten the noise)
    # leaves K + noise I indefinite until the schedule reaches a jitter of 1e-4
    X = np.zeros((50, 2))
    Y = torch.ones(2, 50, dtype=torch.float64)
    post = GPPosterior.build(torch.from_numpy(X), Y, torch.ones(2, 2, dtype=torch.float64),
                             torch.ones(2, dtype=torch.float64),
                             torch.full((2,), -5e-5, dtype=torch.float64))
    assert post.jitter == 1e-4
    mean, _ = post.predict(torch.zeros(1, 2, dtype=torch.float64))
    assert torch.isfinite(mean).all()


def test_bad_training_data():
    with pytest.raises(ValueError, match="NaN"):
        fit_motion_gp(np.array([[0.0, np.nan], [1, 1]]), np.ones((2, 2)))
    with pytest.raises(ValueError, match="at least 2"):
        fit_motion_gp(np.zeros((1, 2)), np.ones((1, 2)))
    with pytest.raises(ValueError, match=r"X \(n, d\) and U \(n, 2\)"):
        fit_motion_gp(np.zeros((5, 2)), np.ones((4, 2)))
