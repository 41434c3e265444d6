"""The marginal likelihood's closed-form gradient: the same loss and gradient as autograd
through gpytorch's ``ExactMarginalLogLikelihood``, the same fitted GPs, and gpytorch's jitter
schedule where the kernel matrix is singular."""

import gpytorch
import numpy as np
import pytest
import torch
from linear_operator.utils.warnings import NumericalWarning

from bayes_casnsc.patterns import GPConfig, fit_motion_gps
from bayes_casnsc.patterns.gp import _autograd_step, _closed_form_step, _make_model
from bayes_casnsc.patterns.mll import neg_mll_and_grad

#: Agreement of the closed form with autograd (relative, float64).
TOL = 1e-10


def _model(B=3, n=40, d=4, seed=0, duplicate=False, noise_floor=1e-4):
    g = torch.Generator().manual_seed(seed)
    Z = torch.randn(B, n, d, generator=g, dtype=torch.float64) * torch.linspace(0.5, 3, d,
                                                                                dtype=torch.float64)
    if duplicate:
        Z[:, n // 2:] = Z[:, :n - n // 2]  # every point twice: K_f is singular
    Y = torch.randn(B, 2, n, generator=g, dtype=torch.float64)
    model, lik = _make_model(Z, Y, noise_floor)
    model.covar_module.base_kernel.lengthscale = (
        0.5 + torch.rand(B, 2, 1, d, generator=g, dtype=torch.float64) * 2)
    model.covar_module.outputscale = 0.2 + torch.rand(B, 2, generator=g, dtype=torch.float64)
    lik.noise = 1e-3 + 0.1 * torch.rand(B, 2, 1, generator=g, dtype=torch.float64)
    model.train()
    lik.train()
    return model, lik


def _values(model, lik):
    return (model.covar_module.base_kernel.lengthscale, model.covar_module.outputscale,
            lik.noise)


def test_loss_and_gradient_equal_autograd_through_gpytorch():
    """The loss, and the gradients of the raw (constrained) parameters a fit's Adam sees."""
    model, lik = _model()
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
    loss = -mll(model(*model.train_inputs), model.train_targets).sum()
    x = model.train_inputs[0]
    ls, os_, noise = _values(model, lik)
    with torch.no_grad():
        got, *_ = neg_mll_and_grad(x, model.train_targets, model.covar_module(x).to_dense(),
                                   ls[..., 0, :], os_, noise[..., 0])
    assert float(got) == pytest.approx(float(loss.detach()), rel=TOL)
    grads = {}
    for name, step in (("autograd", _autograd_step), ("closed", _closed_form_step)):
        for p in model.parameters():
            p.grad = None
        step(model, lik)
        grads[name] = [p.grad.clone() for p in model.parameters()]
    assert len(grads["closed"]) == 3  # lengthscale, outputscale, noise
    for e, g in zip(grads["autograd"], grads["closed"]):
        assert float((e - g).abs().max()) <= TOL * float(e.abs().max())


def test_the_lengthscale_gradient_is_eq_5_9_term_by_term():
    """One GP by the textbook formula: ``1/(2n) tr(W dK/dl_i)`` with ``dK/dl_i`` formed."""
    model, lik = _model(B=1, n=25, d=3, seed=3)
    ls, os_, noise = (v.detach() for v in _values(model, lik))
    Z = model.train_inputs[0][0, 0]
    y = model.train_targets[0, 0]
    ell, s, sn = ls[0, 0, 0], os_[0, 0], noise[0, 0, 0]
    diff2 = (Z[:, None, :] - Z[None, :, :]) ** 2  # (n, n, d)
    Kf = s * torch.exp(-0.5 * (diff2 / ell ** 2).sum(-1))
    K = Kf + sn * torch.eye(len(y), dtype=torch.float64)
    Kinv = torch.linalg.inv(K)
    a = Kinv @ y
    W = torch.outer(a, a) - Kinv
    n = len(y)
    expected = torch.stack([0.5 * torch.trace(W @ (Kf * diff2[..., i] / ell[i] ** 3)) / n
                            for i in range(3)])
    _, g_ls, g_os, g_noise = neg_mll_and_grad(Z, y, Kf, ell, s, sn)
    torch.testing.assert_close(-g_ls, expected, rtol=1e-9, atol=0)
    torch.testing.assert_close(-g_os, 0.5 * torch.trace(W @ Kf) / (n * s), rtol=1e-9, atol=0)
    torch.testing.assert_close(-g_noise, 0.5 * torch.trace(W) / n, rtol=1e-9, atol=0)


def test_closed_form_and_autograd_fit_the_same_gps():
    rng = np.random.default_rng(1)
    data = []
    for n in (60, 60, 60, 35):  # one batch of three and one alone
        X = rng.normal(size=(n, 3)) * [2.0, 1.0, 0.5]
        U = np.c_[np.cos(X[:, 0] / 2), np.sin(X[:, 1])] + 0.1 * rng.normal(size=(n, 2))
        data.append((X, U))
    fits = {g: fit_motion_gps(data, GPConfig(n_iter=25, gradient=g))
            for g in ("closed", "autograd")}
    for a, b in zip(fits["closed"], fits["autograd"]):
        for name in ("lengthscale", "outputscale", "noise"):
            torch.testing.assert_close(getattr(a, name), getattr(b, name), rtol=TOL, atol=0)


def test_a_singular_kernel_gets_gpytorchs_jitter():
    """Every point twice and no noise: the factorisation fails without jitter, and
    gpytorch's ``psd_safe_cholesky`` adds its jitter in both paths (the same loss). The
    gradients are not compared here: at a kernel jittered to eigenvalues of 1e-8 they are
    differences of terms near 1e16, and neither path gets them to better than O(1)."""
    model, lik = _model(duplicate=True, noise_floor=0.0)
    lik.noise = torch.full((3, 2, 1), 1e-30, dtype=torch.float64)
    x = model.train_inputs[0]
    ls, os_, noise = (v.detach() for v in _values(model, lik))
    with torch.no_grad(), pytest.warns(NumericalWarning, match="added jitter"):
        Kf = model.covar_module(x).to_dense()
        assert int(torch.linalg.cholesky_ex(Kf)[1].max()) > 0  # the noise is 1e-30
        got, *grads = neg_mll_and_grad(x, model.train_targets, Kf, ls[..., 0, :], os_,
                                       noise[..., 0])
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
    with pytest.warns(NumericalWarning, match="added jitter"):
        loss = -mll(model(*model.train_inputs), model.train_targets).sum()
    assert all(bool(torch.isfinite(g).all()) for g in grads)
    assert float(got) == pytest.approx(float(loss.detach()), rel=1e-6)


def test_gradient_option_is_checked():
    with pytest.raises(ValueError, match="gradient must be"):
        GPConfig(gradient="finite differences")
