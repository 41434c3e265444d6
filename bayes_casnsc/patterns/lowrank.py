"""Low-rank caches of ``A^{-1}`` for fast GP predictive variances.

The latent predictive variance of a GP at a test point ``x*`` is

.. math:: s^2(x_*) = k_{**} - k_*^\\top A^{-1} k_*, \\qquad A = K + (\\sigma_n^2 + j) I,

with ``k_* = k(X, x_*)`` (``n``) and ``k_** = \\sigma_f^2``. The exact path of the GP bank
evaluates the quadratic form as ``|L^{-1} k_*|^2`` (``O(n^2)`` per point). A cache of
``r < n`` columns makes it ``O(n r)``. Three schemes, each computed once per GP in float64
when the bank is built (:class:`~bayes_casnsc.patterns.GPBank` with ``variance="fast"``):

``"lanczos"`` (LOVE; Pleiss, Gardner, Weinberger and Wilson, "Constant-time predictive
    distributions for Gaussian processes", ICML 2018; gpytorch's
    ``gpytorch.settings.fast_pred_var``): ``r`` Lanczos iterations on ``A`` with full
    reorthogonalisation give ``A Q ~ Q T`` (``Q`` ``n x r`` orthonormal, ``T`` tridiagonal);
    with ``T = V diag(theta) V^T`` the cache is ``R = Q V diag(theta)^{-1/2}``,
    ``R R^T ~ A^{-1}``, and

    .. math:: s^2(x_*) \\approx k_{**} - |R^\\top k_*|^2 .

    This is gpytorch's ``root_inv_decomposition`` (``max_root_decomposition_size``
    iterations). gpytorch takes that path only above ``max_cholesky_size = 800`` training
    points and starts from a random vector of the global generator; here the start vector
    is an argument, by default a fixed one, so the cache is deterministic.

``"truncated"``: the ``r`` largest eigenpairs of the exact eigendecomposition
    ``A = U diag(lambda) U^T``, ``R = U_r Lambda_r^{-1/2}`` (what LOVE approximates: Lanczos
    converges to the extreme eigenpairs first).

``"eig"`` (the float64 default): the truncation plus a *deflation* of the dropped spectrum,
    which is replaced by one value ``lambda_bar``:

    .. math:: A^{-1} \\approx U_r \\Lambda_r^{-1} U_r^\\top
              + \\lambda_{bar}^{-1} (I - U_r U_r^\\top)
              = c I - W W^\\top, \\quad c = \\lambda_{bar}^{-1}, \\quad
              W = U_r (c - \\Lambda_r^{-1})^{1/2},

    .. math:: s^2(x_*) \\approx k_{**} - c |k_*|^2 + |W^\\top k_*|^2 .

    ``1 / lambda_bar`` is the mean of ``1 / lambda_i`` over the dropped eigenvalues weighted
    by ``(lambda_i - sigma^2)^2``, the squared eigenvalues of the noise-free ``K``: the
    weights with which the dropped modes enter ``k_*`` when ``x*`` is a training input, so
    the deflated form is exact on average over the training inputs. ``lambda_bar`` lies
    between the dropped eigenvalues, below every kept one, so ``c - 1/lambda_i >= 0``.

Which is better (measured on a CASNSC-3 model of the synthetic data, 120 training tracks,
patterns of up to 200 points, 200 sliding windows of the test tracks:
:func:`bayes_casnsc.bench.fast_variance_figures`): ``k_*`` lies in the span of ``K``, so the
quadratic form is dominated by the modes of largest ``lambda``. The truncation and LOVE are
*Galerkin* approximations (``v^T P (P^T A P)^{-1} P^T v <= v^T A^{-1} v``: variances too
large, never below the exact ones) and need the modes down to the noise level: the largest
weight error is 4e-3 at rank 96 for both, 2e-6 (truncation) and 1e-5 (LOVE) at 128. The
patterns' spectra flatten at the noise level, where one ``lambda_bar`` describes the dropped
modes well: the deflated form reaches 3e-4 at rank 80 and 8e-6 at 96, i.e. the rank of a
given accuracy is about 30 lower. Truncating ``A^{-1}`` to *its* largest eigenvalues (the
smallest of ``A``, the noise modes, orthogonal to every smooth ``k_*``) would be useless.

Numerics: the deflated form subtracts two terms of size ``c |k_*|^2`` (``c ~ 1 /
sigma_n^2``), so its rounding error is ``~ eps c |k_*|^2``: 1e-11 in float64, but in
float32 up to half of the predictive variance (measured), so it needs float64; the
truncation and LOVE have no cancellation (float32 truncation at rank 128: the error of the
exact float32 path, 1e-3).
"""

from __future__ import annotations

import torch

__all__ = ["LOW_RANK_SCHEMES", "deflated_inverse_root", "lanczos_inverse_root",
           "truncated_inverse_root"]

#: The low-rank schemes of the fast variances.
LOW_RANK_SCHEMES = ("eig", "truncated", "lanczos")


def truncated_inverse_root(A: torch.Tensor, rank: int) -> torch.Tensor:
    """The ``"truncated"`` cache: ``R = U_r Lambda_r^{-1/2}`` of the ``r`` largest eigenpairs.

    Parameters
    ----------
    A : (..., n, n) symmetric positive definite (float64)
    rank : kept eigenpairs ``r``; ``r >= n`` is exact

    Returns
    -------
    (..., n, min(r, n)) tensor with ``R R^T ~ A^{-1}`` (columns by decreasing eigenvalue)
    """
    n = A.shape[-1]
    r = max(1, min(int(rank), n))
    lam, U = torch.linalg.eigh(A)  # ascending
    lam = lam[..., n - r:].flip(-1).clamp_min(torch.finfo(A.dtype).tiny)
    return U[..., n - r:].flip(-1) * lam.rsqrt()[..., None, :]


def lanczos_inverse_root(A: torch.Tensor, rank: int, init: torch.Tensor | None = None,
                         tol: float = 1e-10) -> torch.Tensor:
    """LOVE's cache: ``R (..., n, r)`` with ``R R^T ~ A^{-1}`` from ``r`` Lanczos steps.

    Parameters
    ----------
    A : (..., n, n) symmetric positive definite (float64)
    rank : number of Lanczos iterations ``r`` (at most ``n``)
    init : (..., n) or (n,) start vector (default: a standard normal vector drawn from a
        local generator seeded with 0, the same for every call)
    tol : breakdown threshold on ``beta_j / |A|_F``: a Krylov space that is exhausted (an
        invariant subspace, on which ``T`` is exact) ends that batch element's iteration,
        and its remaining columns of ``R`` are zero

    Returns
    -------
    (..., n, min(rank, n)) tensor ``R = Q V diag(theta)^{-1/2}``, ``T = V diag(theta) V^T``
    the Lanczos tridiagonal matrix (Ritz values ``theta <= eps max(theta)``, the zero block
    of a breakdown, give zero columns).
    """
    n = A.shape[-1]
    r = max(1, min(int(rank), n))
    batch = A.shape[:-2]
    if init is None:
        init = torch.randn(n, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    v = torch.as_tensor(init, dtype=A.dtype, device=A.device).expand(*batch, n)
    Q = torch.zeros(*batch, n, r, dtype=A.dtype, device=A.device)
    alpha = torch.zeros(*batch, r, dtype=A.dtype, device=A.device)
    beta = torch.zeros(*batch, r, dtype=A.dtype, device=A.device)
    floor = tol * torch.linalg.matrix_norm(A, ord="fro")  # (...)
    q = v / torch.linalg.vector_norm(v, dim=-1, keepdim=True)
    for j in range(r):
        Q[..., j] = q
        w = (A @ q[..., None])[..., 0]
        alpha[..., j] = (w * q).sum(-1)
        Qj = Q[..., :j + 1]
        for _ in range(2):  # full reorthogonalisation, twice (classical Gram-Schmidt)
            w = w - (Qj @ (Qj.transpose(-1, -2) @ w[..., None]))[..., 0]
        if j + 1 == r:
            break
        b = torch.linalg.vector_norm(w, dim=-1)
        # breakdown (an invariant subspace: T is exact on it): the rest of that element's
        # Q and T stay zero, and so do the columns of R they give
        ok = b > floor
        beta[..., j] = torch.where(ok, b, torch.zeros_like(b))
        q = torch.where(ok[..., None], w / b.clamp_min(1e-300)[..., None], torch.zeros_like(w))
    T = (torch.diag_embed(alpha) + torch.diag_embed(beta[..., :-1], 1)
         + torch.diag_embed(beta[..., :-1], -1))
    theta, V = torch.linalg.eigh(T)
    keep = theta > torch.finfo(A.dtype).eps * theta.amax(-1, keepdim=True)
    scale = torch.where(keep, theta.clamp_min(1e-300).rsqrt(), torch.zeros_like(theta))
    return (Q @ V) * scale[..., None, :]


def deflated_inverse_root(A: torch.Tensor, rank: int, noise: torch.Tensor
                          ) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``"eig"`` cache: ``A^{-1} ~ c I - W W^T`` (see the module docstring).

    Parameters
    ----------
    A : (..., n, n) symmetric positive definite (float64), ``K + noise I``
    rank : kept eigenpairs ``r``; ``r >= n`` is exact
    noise : (...) the diagonal added to the noise-free kernel matrix (``sigma_n^2 + jitter``),
        for the weights ``(lambda_i - noise)^2`` of the dropped eigenvalues

    Returns
    -------
    W : (..., n, min(r, n)), columns ordered by decreasing eigenvalue
    c : (...) the deflation ``1 / lambda_bar``
    """
    n = A.shape[-1]
    r = max(1, min(int(rank), n))
    lam, U = torch.linalg.eigh(A)  # ascending
    lam = lam.clamp_min(torch.finfo(A.dtype).tiny)
    kept, Uk = lam[..., n - r:].flip(-1), U[..., n - r:].flip(-1)
    if r == n:
        c = 1.0 / lam[..., 0]  # exact: A^{-1} = c I - U (c - 1/lambda) U^T
    else:
        drop = lam[..., :n - r]
        w = (drop - torch.as_tensor(noise, dtype=A.dtype, device=A.device)[..., None]
             ).clamp_min(0.0).square()
        wsum = w.sum(-1)
        # no weight left (the dropped spectrum is the noise floor): the largest dropped value
        c = torch.where(wsum > 0, (w / drop).sum(-1) / wsum.clamp_min(1e-300),
                        1.0 / drop[..., -1])
    W = Uk * (c[..., None] - 1.0 / kept).clamp_min(0.0).sqrt()[..., None, :]
    return W, c
