"""Highest-density-region coverage and the energy score of the predictive mixture."""

import numpy as np
import pytest

from bayes_casnsc.evaluation.spatial import energy_score, hdr_coverage

LEVELS = (0.5, 0.8, 0.95)


def _mixture(rng, N=1, J=3, H=4):
    paths = rng.normal(0, 2, (N, J, H, 2))
    std = rng.uniform(0.3, 1.5, (N, J, H))
    weights = rng.dirichlet(np.ones(J), size=N)
    return paths, std, weights


def _draw(rng, paths, std, weights, n):
    """``n`` draws of case 0's mixture, each step independently: ``(n, H, 2)``."""
    comp = rng.choice(weights.shape[-1], size=n, p=weights[0])
    return paths[0, comp] + std[0, comp][..., None] * rng.standard_normal((n,) + paths.shape[2:])


# ----------------------------------------------------------------------------------------
# HDR coverage
# ----------------------------------------------------------------------------------------


def test_one_gaussian_has_the_chi2_disc():
    rng = np.random.default_rng(0)
    N, H = 400, 3
    mu = rng.normal(0, 5, (N, 1, H, 2))
    sigma = rng.uniform(0.2, 2.0, (N, 1, H))
    dist = sigma[:, 0] * rng.uniform(0, 3, (N, H))  # |y - mu| in units of sigma up to 3
    ang = rng.uniform(0, 2 * np.pi, (N, H))
    y = mu[:, 0] + dist[..., None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    got = hdr_coverage(mu, sigma, np.ones((N, 1)), y, LEVELS, n_samples=2000, seed=0)
    assert got.shape == (N, 3, H) and got.dtype == bool
    for k, level in enumerate(LEVELS):
        radius = sigma[:, 0] * np.sqrt(-2 * np.log(1 - level))
        exact = dist <= radius
        assert np.mean(got[:, k] == exact) > 0.98
        # the estimate differs from the disc only near its edge
        off = got[:, k] != exact
        assert np.all(np.abs(dist[off] / radius[off] - 1) < 0.05)


def test_coverage_of_draws_from_the_mixtures_is_nominal():
    # 1500 different mixtures, the truth of each drawn from its own: a calibrated predictor
    rng = np.random.default_rng(1)
    N, J, H = 1500, 3, 2
    paths, std, weights = _mixture(rng, N=N, J=J, H=H)
    comp = np.array([rng.choice(J, p=p) for p in weights])
    rows = np.arange(N)
    y = paths[rows, comp] + std[rows, comp][..., None] * rng.standard_normal((N, H, 2))
    cov = hdr_coverage(paths, std, weights, y, LEVELS, n_samples=1000, seed=5).mean(axis=0)
    assert cov.shape == (3, H)
    # tolerance 0.04: 3 standard errors of 1500 draws at the 50% level
    assert np.all(np.abs(cov - np.asarray(LEVELS)[:, None]) < 0.04), cov
    # an over-confident mixture (std / 2) covers far less
    narrow = hdr_coverage(paths, std / 2, weights, y, LEVELS, n_samples=1000, seed=5)
    assert np.all(narrow.mean(axis=0) < np.asarray(LEVELS)[:, None] - 0.1)


def test_coverage_is_per_case_padded_and_stepwise():
    rng = np.random.default_rng(2)
    paths, std, weights = _mixture(rng, N=6, J=3, H=5)
    future = paths[:, 0] + rng.normal(0, 1.5, (6, 5, 2))
    full = hdr_coverage(paths, std, weights, future, seed=3, n_samples=500)
    # a case's result does not depend on the rest of the batch
    for i in range(6):
        assert np.array_equal(hdr_coverage(paths[i], std[i], weights[i], future[i], seed=3,
                                           n_samples=500), full[i])
    # padding (weight 0, anywhere) changes nothing; nor does the weights' scale
    pp = np.concatenate([paths[:, :1], np.zeros_like(paths[:, :2]), paths[:, 1:]], axis=1)
    ps = np.concatenate([std[:, :1], np.ones_like(std[:, :2]), std[:, 1:]], axis=1)
    pw = np.concatenate([weights[:, :1], np.zeros((6, 2)), weights[:, 1:]], axis=1)
    assert np.array_equal(hdr_coverage(pp, ps, 4.0 * pw, future, seed=3, n_samples=500), full)
    # a subset of steps is the same columns
    sub = hdr_coverage(paths, std, weights, future, seed=3, n_samples=500, steps=[-1, 1])
    assert np.array_equal(sub, full[..., [4, 1]])
    # a seed and a Generator seeded alike agree
    gen = hdr_coverage(paths, std, weights, future, seed=np.random.default_rng(3),
                       n_samples=500)
    assert np.array_equal(gen, full)


def test_far_truth_is_outside_and_centre_inside():
    paths = np.zeros((2, 1, 1, 2))
    std = np.full((2, 1, 1), 0.5)
    future = np.array([[[0.0, 0.0]], [[1e3, 0.0]]])
    got = hdr_coverage(paths, std, np.ones((2, 1)), future)
    assert got[0].all() and not got[1].any()


# ----------------------------------------------------------------------------------------
# energy score
# ----------------------------------------------------------------------------------------


def test_point_mass_energy_score_is_the_euclidean_error():
    rng = np.random.default_rng(4)
    paths = rng.normal(0, 3, (7, 1, 6, 2))
    future = rng.normal(0, 3, (7, 6, 2))
    err = np.linalg.norm(paths[:, 0] - future, axis=-1)  # (7, 6)
    kw = dict(min_std=0.0, n_samples=50)
    std0 = np.zeros((7, 1, 6))
    assert np.allclose(energy_score(paths, std0, np.ones((7, 1)), future, **kw), err.mean(1))
    assert np.allclose(energy_score(paths, std0, np.ones((7, 1)), future, step=-1, **kw),
                       err[:, -1])
    assert np.allclose(energy_score(paths, std0, np.ones((7, 1)), future, step=2, **kw),
                       err[:, 2])
    # two point masses: E|X - y| - |a - b| w (1 - w)
    a, b, y, w = np.array([0.0, 0]), np.array([2.0, 0]), np.array([0.5, 1.0]), 0.3
    two = np.stack([a, b])[None, :, None]
    want = w * np.linalg.norm(a - y) + (1 - w) * np.linalg.norm(b - y) - 2.0 * w * (1 - w)
    es = energy_score(two, np.zeros((1, 2, 1)), [[w, 1 - w]], y[None, None], min_std=0.0,
                      n_samples=20000)
    assert es[0] == pytest.approx(want, abs=0.02)


def test_gaussian_centred_on_the_truth_known_answer():
    sigma = 0.8
    es = energy_score(np.zeros((1, 1, 1, 2)), np.full((1, 1, 1), sigma), [[1.0]],
                      np.zeros((1, 1, 2)), n_samples=20000)
    want = sigma * np.sqrt(np.pi) * (1 / np.sqrt(2) - 0.5)  # E|X - mu| - E|X - X'| / 2
    assert es[0] == pytest.approx(want, abs=0.02 * sigma)
    fair = energy_score(np.zeros((1, 1, 1, 2)), np.full((1, 1, 1), sigma), [[1.0]],
                        np.zeros((1, 1, 2)), n_samples=1500, estimator="fair")
    assert fair[0] == pytest.approx(want, abs=0.04 * sigma)


def test_the_true_mixture_scores_best_on_average():
    rng = np.random.default_rng(6)
    paths, std, weights = _mixture(rng, N=1, J=3, H=3)
    n = 400
    y = _draw(rng, paths, std, weights, n)
    rep = lambda a: np.repeat(a, n, axis=0)  # noqa: E731
    kw = dict(n_samples=400, seed=1)
    true = energy_score(rep(paths), rep(std), rep(weights), y, **kw)
    assert true.shape == (n,)
    shifted = energy_score(rep(paths) + [0.7, 0.0], rep(std), rep(weights), y, **kw)
    narrow = energy_score(rep(paths), rep(std) / 3, rep(weights), y, **kw)
    wide = energy_score(rep(paths), rep(std) * 2, rep(weights), y, **kw)
    for other in (shifted, narrow, wide):
        assert true.mean() < other.mean()
    # per case, independent of the batch; padding and scale change nothing
    one = energy_score(paths[0], std[0], weights[0], y[0], **kw)
    assert one == pytest.approx(true[0], rel=1e-12)
    pp = np.concatenate([paths, np.zeros_like(paths[:, :1])], axis=1)
    ps = np.concatenate([std, np.ones_like(std[:, :1])], axis=1)
    pw = np.concatenate([weights * 3.0, np.zeros((1, 1))], axis=1)
    assert energy_score(pp[0], ps[0], pw[0], y[0], **kw) == pytest.approx(one, rel=1e-12)


# ----------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("fn", [hdr_coverage, energy_score])
def test_bad_inputs_name_the_argument(fn):
    rng = np.random.default_rng(7)
    paths, std, weights = _mixture(rng, N=2, J=3, H=4)
    fut = paths[:, 0]
    with pytest.raises(ValueError, match="std"):
        fn(paths, -std, weights, fut)
    with pytest.raises(ValueError, match="std"):
        fn(paths, std[..., :2], weights, fut)
    with pytest.raises(ValueError, match="weights"):
        fn(paths, std, np.where(weights > 0.3, np.nan, weights), fut)
    with pytest.raises(ValueError, match="weights"):
        fn(paths, std, np.zeros_like(weights), fut)
    with pytest.raises(ValueError, match="weights"):
        fn(paths, std, weights[:, :2], fut)
    with pytest.raises(ValueError, match="future"):
        fn(paths, std, weights, fut[:, :3])
    with pytest.raises(ValueError, match="paths"):
        fn(paths[..., :1], std, weights, fut)
    with pytest.raises(ValueError, match="n_samples"):
        fn(paths, std, weights, fut, n_samples=1)
    with pytest.raises(ValueError, match="seed"):
        fn(paths, std, weights, fut, seed=-1)
    with pytest.raises(ValueError, match="min_std"):
        fn(paths, std, weights, fut, min_std=-0.1)


def test_bad_parameters_name_the_argument():
    rng = np.random.default_rng(8)
    paths, std, weights = _mixture(rng, N=2, J=3, H=4)
    fut = paths[:, 0]
    for levels in ((0.5, 1.0), (), 0.8, ("a",)):
        with pytest.raises(ValueError, match="levels"):
            hdr_coverage(paths, std, weights, fut, levels=levels)
    with pytest.raises(ValueError, match="min_std"):
        hdr_coverage(paths, std, weights, fut, min_std=0.0)  # a density needs a spread
    with pytest.raises(ValueError, match="steps"):
        hdr_coverage(paths, std, weights, fut, steps=[4])
    for step in (4, -5, 1.0, [0, 1]):
        with pytest.raises(ValueError, match="step"):
            energy_score(paths, std, weights, fut, step=step)
    with pytest.raises(ValueError, match="estimator"):
        energy_score(paths, std, weights, fut, estimator="crps")
