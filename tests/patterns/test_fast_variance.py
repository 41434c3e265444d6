"""Fast predictive variances of the GP bank (``variance="fast"``, low-rank caches of
``A^{-1}``) against the exact ones and against gpytorch's LOVE (``fast_pred_var``)."""

import gpytorch
import numpy as np
import pytest
import torch
from helpers import decision_windows

from bayes_casnsc.bench import fast_variance_figures
from bayes_casnsc.patterns import GPBank, GPPosterior, InputTransform, velocity_log_likelihood
from bayes_casnsc.patterns.bank import DEFAULT_FAST_RANKS
from bayes_casnsc.patterns.lowrank import (
    LOW_RANK_SCHEMES,
    deflated_inverse_root,
    lanczos_inverse_root,
    truncated_inverse_root,
)


def posterior(n=200, seed=0):
    """A GP pair of ``n`` points in a 20 m x 8 m area with a +-1 feature, hyper-parameters
    of the size of the bench model's patterns (length scales 1.5-3, noise 0.01-0.02)."""
    rng = np.random.default_rng(seed)
    X = torch.from_numpy(np.c_[rng.uniform(0, 20, n), rng.uniform(0, 8, n),
                               rng.choice([-1.0, 1.0], n)])
    Y = torch.from_numpy(np.stack([np.cos(0.2 * X[:, 0].numpy()), np.sin(0.3 * X[:, 1].numpy())])
                         + 0.05 * rng.normal(size=(2, n)))
    ls = torch.tensor([[3.0, 2.0, 1.9], [2.5, 1.5, 2.0]], dtype=torch.float64)
    return GPPosterior.build(X, Y, ls, torch.tensor([0.3, 0.4], dtype=torch.float64),
                             torch.tensor([0.01, 0.02], dtype=torch.float64),
                             InputTransform.centring(X))


def queries(post, seed=5, m=300):
    """Points near the training inputs and across (and beyond) the area: ``(n + m, 3)``."""
    rng = np.random.default_rng(seed)
    near = post.X + torch.from_numpy(rng.normal(scale=0.3, size=tuple(post.X.shape)))
    far = torch.from_numpy(np.c_[rng.uniform(-2, 22, m), rng.uniform(-2, 10, m),
                                 rng.choice([-1.0, 1.0], m)])
    return torch.cat([near, far])


def rel_error(var, exact, noise):
    """``max |s_f^2 - s_e^2| / (s_e^2 + sigma_n^2)``: relative to the predictive variance."""
    return float(((var - exact).abs() / (exact + noise)).max())


@pytest.mark.parametrize("scheme", ["eig", "truncated"])
def test_full_rank_equals_exact(scheme):
    """Stated tolerance: 1e-8 (absolute and relative to the predictive variance)."""
    post = posterior()
    Xs = queries(post)
    m0, v0 = GPBank([post]).predict(0, Xs)
    bank = GPBank([post], variance="fast", rank=post.n, scheme=scheme)
    assert bank.C.shape[-1] == post.n + 1 and bank.rank == post.n and bank.scheme == scheme
    m1, v1 = bank.predict(0, Xs)
    torch.testing.assert_close(m1, m0, atol=1e-12, rtol=1e-12)  # the same alpha
    assert float((v1 - v0).abs().max()) < 1e-8
    assert rel_error(v1, v0, post.noise) < 1e-8


def test_small_gps_are_exact_at_low_rank_in_a_padded_bank():
    """A GP with at most ``rank`` points is exact even when the bank is padded for a larger
    one (here ``N = 200``, ``rank = 64``, the small GP has 40 points)."""
    big, small = posterior(200, seed=0), posterior(40, seed=1)
    Xs = queries(small)
    _, v0 = GPBank([big, small]).predict(1, Xs)
    for scheme in LOW_RANK_SCHEMES:
        bank = GPBank([big, small], variance="fast", rank=64, scheme=scheme)
        assert bank.C.shape == (2, 2, 200, 65)
        _, v1 = bank.predict(1, Xs)
        assert rel_error(v1, v0, small.noise) < 1e-8, scheme


def test_default_rank_error_falls_with_rank():
    """On this GP (more spread out than the bench model's patterns, so a harder case) the
    default ``eig`` rank is within 1e-2 of the predictive variance; the error falls with the
    rank, and ``eig`` beats the plain truncation and LOVE at every rank (measured: 2.7e-3 at
    96; truncation 5.6e-2, LOVE 1.6e-1)."""
    post = posterior()
    Xs = queries(post)
    _, v0 = GPBank([post]).predict(0, Xs)
    err = {s: [rel_error(GPBank([post], variance="fast", rank=r, scheme=s).predict(0, Xs)[1],
                         v0, post.noise) for r in (32, 64, 96, 128)] for s in LOW_RANK_SCHEMES}
    for s, e in err.items():
        assert all(a > b for a, b in zip(e, e[1:])), (s, e)
    assert all(err["eig"][i] < min(err["truncated"][i], err["lanczos"][i]) for i in range(4))
    default = GPBank([post], variance="fast")
    assert default.rank == DEFAULT_FAST_RANKS["eig"] and default.scheme == "eig"
    assert rel_error(default.predict(0, Xs)[1], v0, post.noise) < 1e-2


@pytest.mark.parametrize("scheme", ["truncated", "lanczos"])
def test_galerkin_schemes_never_go_below_the_exact_variance(scheme):
    post = posterior()
    Xs = queries(post)
    _, v0 = GPBank([post]).predict(0, Xs)
    for r in (16, 64):
        _, v1 = GPBank([post], variance="fast", rank=r, scheme=scheme).predict(0, Xs)
        assert float((v1 - v0).min()) > -1e-12


@pytest.mark.parametrize("rank", [16, 40, 80])
def test_love_cache_matches_gpytorch_fast_pred_var(rank):
    """The Lanczos cache against gpytorch's own LOVE on one GP pair, with gpytorch's start
    vector (it draws ``randn(n, 1)``; the seed is set in a forked RNG) and Lanczos forced
    (``max_cholesky_size(0)``; gpytorch uses a Cholesky factor below 800 points).
    Stated tolerance: 1e-4 relative to the predictive variance (gpytorch adds a relative
    jitter of 1e-6 to the tridiagonal matrix; measured 4e-6)."""
    post = posterior()
    Xs = queries(post, m=50)[::4]
    model, _ = post.gpytorch_model()
    with torch.random.fork_rng():
        torch.manual_seed(0)
        with torch.no_grad(), gpytorch.settings.fast_pred_var(True), \
                gpytorch.settings.max_cholesky_size(0), \
                gpytorch.settings.max_root_decomposition_size(rank):
            ref = model(Xs.expand(1, 2, *Xs.shape)).variance[0].T  # (m, 2)
        torch.manual_seed(0)
        init = torch.randn(post.n, 1, dtype=torch.float64)[:, 0]
    R = lanczos_inverse_root(post.L @ post.L.mT, rank, init)  # (2, n, rank)
    bank = GPBank([post], variance="fast", rank=rank, scheme="lanczos")
    bank.C[0, :, :post.n, 1:] = R  # the bank with gpytorch's start vector
    _, var = bank.predict(0, Xs)
    assert rel_error(var, ref, post.noise) < 1e-4
    # and the LOVE variance is an approximation: far from exact at low rank
    _, exact = GPBank([post]).predict(0, Xs)
    if rank == 16:
        assert rel_error(ref, exact, post.noise) > 1.0


def test_cache_algebra():
    """``R R^T`` and ``c I - W W^T`` are ``A^{-1}`` at full rank; low-rank ``R`` are
    ``(2, n, r)``; LOVE is deterministic (its start vector comes from a local generator)."""
    post = posterior(60)
    A = post.L @ post.L.mT
    Ainv = torch.cholesky_inverse(post.L)
    R = truncated_inverse_root(A, 60)
    torch.testing.assert_close(R @ R.mT, Ainv, rtol=1e-8, atol=1e-8)
    W, c = deflated_inverse_root(A, 60, post.noise)
    torch.testing.assert_close(c[:, None, None] * torch.eye(60, dtype=A.dtype) - W @ W.mT, Ainv,
                               rtol=1e-8, atol=1e-8)
    R = lanczos_inverse_root(A, 60)
    torch.testing.assert_close(R @ R.mT, Ainv, rtol=1e-6, atol=1e-6)
    assert lanczos_inverse_root(A, 20).shape == (2, 60, 20)
    torch.testing.assert_close(lanczos_inverse_root(A, 20), lanczos_inverse_root(A, 20),
                               rtol=0, atol=0)
    W, c = deflated_inverse_root(A, 20, post.noise)
    lam = torch.linalg.eigvalsh(A)
    assert W.shape == (2, 60, 20)
    # 1 / lambda_bar between the dropped eigenvalues
    assert bool((c >= 1 / lam[:, 39]).all() and (c <= 1 / lam[:, 0]).all())


def test_entries_carry_the_cache():
    """``subset`` and slicing keep the deflation; the log likelihood uses the fast
    variance; chunks hold more entries with the narrower cache."""
    posts = [posterior(200, 0), posterior(120, 1)]
    exact, fast = GPBank(posts), GPBank(posts, variance="fast", rank=32)
    assert exact.deflation is None and fast.deflation.shape == (2, 2)
    ent = fast.subset([1, 0, 1])
    assert torch.equal(ent.deflation, fast.deflation[[1, 0, 1]])
    assert torch.equal(ent[1:].deflation, fast.deflation[[0, 1]])
    X = torch.stack([queries(posts[1])[:20], queries(posts[0])[:20], queries(posts[1])[:20]])
    U = torch.randn(3, 20, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    mask = torch.ones(3, 20, dtype=torch.bool)
    mean, var = ent.predict(X)
    for e, g in enumerate([1, 0, 1]):
        torch.testing.assert_close(var[e], fast.predict(g, X[e])[1], rtol=1e-12, atol=1e-14)
    torch.testing.assert_close(ent.log_likelihood(X, U, mask),
                               velocity_log_likelihood(U, mean, var, ent.noise[:, None, :]))
    assert fast.subset([0]).rows_per_chunk(100, 8.0) > exact.subset([0]).rows_per_chunk(100, 8.0)


@pytest.mark.parametrize("variance", ["exact", "fast"])
def test_entries_without_gathered_cache_are_the_same(variance):
    """``subset(..., gather=False)`` reads the bank's ``C`` in place (one product per entry):
    the same means, variances and log likelihoods as the gathered entries, sliced too."""
    posts = [posterior(200, 0), posterior(120, 1), posterior(60, 2)]
    kw = {"rank": 32} if variance == "fast" else {}
    bank = GPBank(posts, variance=variance, **kw)
    idx = [2, 0, 1, 0]
    a, b = bank.subset(idx), bank.subset(idx, gather=False)
    assert a.gp is None and b.C is bank.C and b.gp.tolist() == idx
    X = torch.stack([queries(posts[g])[:15] for g in idx])
    for x, y in ((a, b), (a[1:3], b[1:3])):
        Xs = X[1:3] if len(x) == 2 else X
        for u, v in zip(x.predict(Xs), y.predict(Xs)):
            torch.testing.assert_close(u, v, rtol=1e-13, atol=1e-15)
        torch.testing.assert_close(x.alpha, y.alpha, rtol=0, atol=0)


def test_float32_defaults_to_the_truncated_cache():
    post = posterior()
    bank = GPBank([post], dtype=torch.float32, variance="fast")
    assert bank.scheme == "truncated" and bank.rank == DEFAULT_FAST_RANKS["truncated"]
    assert bank.C.dtype == torch.float32 and bank.deflation is None
    with pytest.raises(ValueError, match="float64"):
        GPBank([post], dtype=torch.float32, variance="fast", scheme="eig")


@pytest.mark.parametrize("kw, match", [
    (dict(variance="approx"), "variance"),
    (dict(variance="fast", rank=0), "rank"),
    (dict(variance="fast", rank=True), "rank"),
    (dict(variance="fast", rank=2.5), "rank"),
    (dict(variance="fast", scheme="svd"), "scheme"),
    (dict(rank=16), "variance='fast'"),
    (dict(scheme="eig"), "variance='fast'"),
])
def test_options_are_validated(kw, match):
    with pytest.raises(ValueError, match=match):
        GPBank([posterior(20)], **kw)


def test_predictions_at_the_default_rank_match_exact(fitted_casnsc3, small_dataset):
    """On the fitted test model (patterns of up to 150 points) and its decision windows: the
    targets of the fast variances (paths within 1e-2 m, weights within 1e-3; measured 0 m
    and 7e-10 at the default rank) and exactness at full rank (1e-8)."""
    wins = decision_windows(small_dataset, 8)
    N = max(gp.n for gp in fitted_casnsc3.gps_.values())
    fig = fast_variance_figures(fitted_casnsc3, wins, small_dataset.scene,
                                ranks=(DEFAULT_FAST_RANKS["eig"], N), batch=8, reps=1)
    assert fig["n_windows"] == 8 and fig["scheme"] == "eig"
    at_default, full = fig["ranks"][str(DEFAULT_FAST_RANKS["eig"])], fig["ranks"][str(N)]
    assert at_default["source_changes"] == 0 and at_default["candidate_changes"] == 0
    assert at_default["path_max_m"] <= 1e-2 and at_default["weight_max"] <= 1e-3
    assert at_default["var_rel_max"] < 1e-4
    for key in ("var_rel_max", "weight_max", "std_rel_max", "nll_max_abs_diff"):
        assert full[key] < 1e-8, key
    assert full["path_max_m"] == 0.0
    assert all(v > 0 for v in (fig["source_ms_per_ped_exact"], full["source_ms_per_ped"],
                               full["bank_build_s"]))


def test_predict_batch_with_fast_variances(fitted_casnsc3, small_dataset):
    """``predict_batch(variance="fast")`` is the estimator's door to the same cache: at the
    default rank it keeps the targets, and the exact default is untouched by it."""
    m, ds = fitted_casnsc3, small_dataset
    wins = decision_windows(ds, 8)
    obs, t = [w.observed for w in wins], [w.t_now for w in wins]
    exact = m.predict_batch(obs, ds.scene, t)
    fast = m.predict_batch(obs, ds.scene, t, variance="fast")
    assert torch.equal(fast.mask, exact.mask)
    assert (fast.paths - exact.paths).abs().max() <= 1e-2
    assert (fast.weights - exact.weights).abs().max() <= 1e-3
    assert m.gp_bank(variance="fast").variance == "fast"
    assert torch.equal(m.predict_batch(obs, ds.scene, t).weights, exact.weights)
