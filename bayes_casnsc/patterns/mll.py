r"""The exact marginal log likelihood of batched GP pairs and its gradient in closed form.

For one GP with training inputs ``z`` (``n`` points), targets ``y``, the ARD-RBF kernel
``K_f = s exp(-1/2 sum_i (z_i - z'_i)^2 / l_i^2)`` and ``K = K_f + sigma^2 I``, gpytorch's
``ExactMarginalLogLikelihood`` divides the log evidence by ``n``:

.. math::

    \mathcal{L} = \frac1n\Big(-\tfrac12 y^\top \alpha - \sum_a \log L_{aa}
        - \tfrac n2 \log 2\pi\Big), \qquad \alpha = K^{-1} y,\ K = L L^\top,

and its gradient is (Rasmussen & Williams 2006, eq. 5.9)

.. math::

    \frac{\partial \mathcal{L}}{\partial \theta} = \frac1{2n}
        \operatorname{tr}\Big(W \frac{\partial K}{\partial \theta}\Big),
        \qquad W = \alpha\alpha^\top - K^{-1},

so that, with ``M = W * K_f`` (elementwise; computed without forming ``W`` or ``M``),

.. math::

    \frac{\partial \mathcal{L}}{\partial s} = \frac{\sum M}{2 n s}, \qquad
    \frac{\partial \mathcal{L}}{\partial \sigma^2} = \frac{\operatorname{tr} W}{2n}, \qquad
    \frac{\partial \mathcal{L}}{\partial l_i} = \frac{1}{2 n l_i^3}
        \sum_{ab} M_{ab} (z_{ai} - z_{bi})^2
        = \frac{1}{n l_i^3}\Big(\sum_a z_{ai}^2 (M 1)_a - (z^\top M z)_{ii}\Big).

Why by hand: autograd through the Cholesky factor is most of the cost of a GP fit; the closed
form needs one factorisation and one inverse, ``O(n^3)`` in all, and gives the same gradient
to rounding (``tests/patterns/test_mll.py`` compares it with autograd through gpytorch's own
marginal likelihood; the fit times are in ``experiments/README.md``, "Fit time"). The kernel matrix is
gpytorch's (the model's ``covar_module``), and the Cholesky factorisation is gpytorch's
``psd_safe_cholesky`` with its jitter schedule, as in the stock loss.
"""

from __future__ import annotations

import math

import torch
from linear_operator.utils.cholesky import psd_safe_cholesky

__all__ = ["neg_mll_and_grad"]


def neg_mll_and_grad(Z: torch.Tensor, Y: torch.Tensor, Kf: torch.Tensor,
                     lengthscale: torch.Tensor, outputscale: torch.Tensor, noise: torch.Tensor
                     ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The loss ``-sum L`` over a batch of GPs and its gradient with respect to the
    hyper-parameters' values (not their raw, constrained parameters).

    The inputs must not require gradients (the fit calls it under ``torch.no_grad()``; it
    works in place on its own temporaries). The stock loss factorises ``K`` by Cholesky up to
    gpytorch's ``max_cholesky_size`` (800 points) and turns to iterative solvers above it;
    this one stays exact, so the two agree to rounding up to 800 points per GP (the fit's
    default cap is 200).

    Parameters
    ----------
    Z : (..., n, d) kernel inputs (broadcastable against the batch of ``Kf``)
    Y : (..., n) targets
    Kf : (..., n, n) the noise-free kernel matrix at ``Z`` (outputscale included)
    lengthscale : (..., d); outputscale : (...); noise : (...) noise variances

    Returns
    -------
    loss : scalar tensor, ``-sum L`` over the batch
    grad_lengthscale : (..., d); grad_outputscale : (...); grad_noise : (...), the gradients
        of ``loss``

    Raises
    ------
    linear_operator.utils.errors.NotPSDError
        When ``K`` cannot be factorised even after gpytorch's jitter escalation.
    """
    n = Y.shape[-1]
    K = Kf.clone()  # (..., n, n)
    K.diagonal(dim1=-2, dim2=-1).add_(noise[..., None])
    L = psd_safe_cholesky(K)
    alpha = torch.cholesky_solve(Y.unsqueeze(-1), L).squeeze(-1)  # (..., n)
    logdet_half = torch.log(torch.diagonal(L, dim1=-2, dim2=-1)).sum(-1)
    mll = (-0.5 * (Y * alpha).sum(-1) - logdet_half - 0.5 * n * math.log(2 * math.pi)) / n
    # W = alpha alpha^T - K^{-1} is never formed: with P = K^{-1} * K_f (elementwise) and
    # A = alpha z_i, M 1 = alpha (K_f alpha) - P 1 and (z^T M z)_ii = A_i^T K_f A_i - z_i^T P z_i
    Kinv = torch.cholesky_inverse(L)  # (..., n, n)
    g_noise = 0.5 * ((alpha * alpha).sum(-1)
                     - torch.diagonal(Kinv, dim1=-2, dim2=-1).sum(-1)) / n
    P = Kinv.mul_(Kf)  # (..., n, n)
    Z = Z.expand(*P.shape[:-1], Z.shape[-1])  # (..., n, d)
    A = alpha[..., None] * Z  # (..., n, d)
    KA = Kf @ torch.cat([alpha[..., None], A], -1)  # (..., n, 1 + d)
    PZ = P @ torch.cat([torch.ones_like(alpha[..., None]), Z], -1)  # (..., n, 1 + d)
    r = alpha * KA[..., 0] - PZ[..., 0]  # (..., n): M 1
    g_outputscale = 0.5 * r.sum(-1) / (n * outputscale)
    quad = (A * KA[..., 1:]).sum(-2) - (Z * PZ[..., 1:]).sum(-2)  # (..., d): (z^T M z)_ii
    spread = (Z * Z * r[..., None]).sum(-2) - quad  # (..., d)
    g_lengthscale = spread / (n * lengthscale ** 3)
    return -mll.sum(), -g_lengthscale, -g_outputscale, -g_noise
