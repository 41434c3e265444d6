"""GP motion patterns: pairs of GPs from transition features to unit velocity.

For a transition (or unitary) pattern, two independent GPs ``GP_x: X -> v_x`` and
``GP_y: X -> v_y`` (Habibi et al., eq. 2) with ARD squared-exponential kernels

.. math:: k(X, X') = \\sigma_f^2 \\exp\\Big(-\\sum_i \\frac{(x_i - x'_i)^2}{2 l_i^2}\\Big)

and Gaussian noise are fitted by maximising the exact marginal likelihood of gpytorch's model
with Adam; the gradient is taken in closed form (:mod:`~bayes_casnsc.patterns.mll`, the
default ``GPConfig(gradient="closed")``) or by autograd through gpytorch's
``ExactMarginalLogLikelihood`` (``"autograd"``), the same numbers to rounding. The
pair is one gpytorch ``ExactGP`` with ``batch_shape = (2,)`` (the two outputs keep separate
hyper-parameters; a batch is the stock gpytorch way to fit them together). Patterns with the
same number of points (after subsampling: every pattern that reaches the cap) are fitted
together in batches of shape ``(B, 2)``, ``B <= max_batch = 16`` (:func:`fit_motion_gps`):
batching cuts gpytorch's per-call overhead, and much larger batches are slower again as its
elementwise passes over ``(B, 2, n, n)`` tensors fall out of cache (the bench's ``fit_s``
measures the whole fit).

Points per GP
-------------
A GP is trained on at most ``max_points`` samples: when more are available, exactly
``max_points`` evenly spaced samples (in track order, which spreads them over the pattern)
are kept: indices ``round(linspace(0, n - 1, max_points))``. Fit and prediction cost are therefore
bounded by ``O(max_points^3)`` per GP however much data there is.

Cholesky failures
-----------------
Training runs under gpytorch's jitter schedule; if a step still raises ``NotPSDError`` the
noise floor is raised tenfold (``1e-4 -> 1e-3 -> 1e-2``) and fitting restarts. The cached
posterior factorises ``K + (sigma_n^2 + j) I`` with ``j`` escalating through
``0, 1e-8, 1e-6, 1e-4, 1e-2`` until ``torch.linalg.cholesky_ex`` succeeds; the jitter used
is stored in ``GPPosterior.jitter``.

After fitting, :class:`GPPosterior` caches ``L`` and ``alpha = K^{-1} y`` so predictions
are plain tensor algebra.

Input transform
---------------
The kernel never sees the features ``x`` themselves but ``z = (x - shift) / scale``
(:class:`InputTransform`, part of the posterior and of its saved state). At fit time
``shift`` is the mean of the pattern's training inputs and ``scale`` is one. Centring is what
the numerics need: the squared distances ``|a|^2 + |b|^2 - 2 a.b`` of the kernel (and the
exponent expansion of the GP bank) cancel catastrophically when the inputs are far from the
origin (tracks in a frame 1e9 m away made the Cholesky factorisation fail; at UTM offsets of
5e5 m the exponent lost about 1e-5). Scaling buys nothing further for an ARD-RBF kernel (a
scale only rescales the fitted length scales), so the fit keeps the features' own units, the
initial length scale ``max(std, min_lengthscale)`` keeps its meaning in metres and a fit on
centred data is the fit of before; any positive ``scale`` is honoured when evaluating
(:attr:`GPPosterior.lengthscale` is then in units of ``z``, and
:attr:`GPPosterior.feature_lengthscale` in units of ``x``). Every evaluation path (the cached
posterior, :class:`~bayes_casnsc.patterns.GPBank`, and the stock gpytorch model of
:meth:`GPPosterior.gpytorch_model`) applies the same transform. A model file saved before the
transform existed has none: its posteriors load with the identity (``shift = 0``,
``scale = 1``), on which they were fitted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import gpytorch
import numpy as np
import torch
from linear_operator.utils.errors import NotPSDError
from tqdm.auto import tqdm

from .mll import neg_mll_and_grad

__all__ = ["GPConfig", "VelocityGP", "GPPosterior", "InputTransform", "fit_motion_gp",
           "fit_motion_gps", "subsample_indices", "velocity_log_likelihood"]

_JITTERS = (0.0, 1e-8, 1e-6, 1e-4, 1e-2)


@dataclass(frozen=True)
class GPConfig:
    """Fitting options for GP motion patterns.

    Attributes
    ----------
    max_points : int, cap on training points per GP (see the module docstring)
    n_iter : int, Adam steps on the negative marginal log likelihood
    lr : float, Adam learning rate
    max_batch : int, patterns fitted together in one gpytorch batch
    noise_floor : float, lower bound of the noise variance
    min_lengthscale : float, lower bound used when initialising length scales
    gradient : ``"closed"`` (default): the marginal likelihood's gradient in closed form
        (:mod:`~bayes_casnsc.patterns.mll`: faster, the same gradient to rounding);
        ``"autograd"``: autograd through gpytorch's ``ExactMarginalLogLikelihood``
    """

    max_points: int = 200
    n_iter: int = 40
    lr: float = 0.1
    max_batch: int = 16
    noise_floor: float = 1e-4
    min_lengthscale: float = 0.3
    gradient: str = "closed"

    def __post_init__(self) -> None:
        if self.gradient not in _STEPS:
            raise ValueError(f"gradient must be 'closed' or 'autograd', got {self.gradient!r}")
        if self.max_points < 2:
            raise ValueError(f"max_points must be >= 2, got {self.max_points}")
        if self.n_iter < 0:
            raise ValueError(f"n_iter must be >= 0, got {self.n_iter}")


def subsample_indices(n: int, max_points: int) -> np.ndarray:
    """Indices of ``min(n, max_points)`` evenly spaced samples out of ``n`` (deterministic)."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max_points)).astype(np.int64))


class VelocityGP(gpytorch.models.ExactGP):
    """GP pairs ``(GP_x, GP_y)`` as one batched ``ExactGP``.

    Parameters
    ----------
    train_x : (B, 2, n, d) tensor, each pattern's features twice (``B`` patterns of ``n``
        points; ``B = 1`` for a single pair)
    train_y : (B, 2, n) tensor, ``v_x`` and ``v_y``
    likelihood : gpytorch.likelihoods.GaussianLikelihood with ``batch_shape = (B, 2)``
    """

    def __init__(self, train_x: torch.Tensor, train_y: torch.Tensor, likelihood):
        super().__init__(train_x, train_y, likelihood)
        d = train_x.shape[-1]
        batch = train_x.shape[:-2]
        self.mean_module = gpytorch.means.ZeroMean(batch_shape=batch)
        self.covar_module = gpytorch.kernels.ScaleKernel(
            gpytorch.kernels.RBFKernel(ard_num_dims=d, batch_shape=batch), batch_shape=batch
        )

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


@dataclass(frozen=True, eq=False)
class InputTransform:
    """The affine map ``z = (x - shift) / scale`` from features to the kernel's inputs.

    Attributes
    ----------
    shift : (d,) float64 tensor
    scale : (d,) float64 tensor, positive
    """

    shift: torch.Tensor
    scale: torch.Tensor

    def __post_init__(self) -> None:
        shift = torch.as_tensor(self.shift, dtype=torch.float64).detach().clone()
        scale = torch.as_tensor(self.scale, dtype=torch.float64).detach().clone()
        if shift.ndim != 1 or scale.shape != shift.shape:
            raise ValueError(f"an input transform needs shift (d,) and scale (d,), got "
                             f"{tuple(shift.shape)} and {tuple(scale.shape)}")
        if not (torch.isfinite(shift).all() and torch.isfinite(scale).all()
                and (scale > 0).all()):
            raise ValueError(f"input transform: shift must be finite and scale finite and "
                             f"positive, got shift {shift.tolist()}, scale {scale.tolist()}")
        object.__setattr__(self, "shift", shift)
        object.__setattr__(self, "scale", scale)

    @classmethod
    def identity(cls, d: int) -> InputTransform:
        """``z = x`` for ``d`` features."""
        return cls(torch.zeros(d, dtype=torch.float64), torch.ones(d, dtype=torch.float64))

    @classmethod
    def centring(cls, X: torch.Tensor) -> InputTransform:
        """The transform of a fit: ``shift`` the mean of ``X : (n, d)``, ``scale`` one."""
        X = torch.as_tensor(X, dtype=torch.float64)
        return cls(X.mean(0), torch.ones(X.shape[-1], dtype=torch.float64))

    @property
    def dim(self) -> int:
        return int(self.shift.shape[0])

    @property
    def is_identity(self) -> bool:
        return bool((self.shift == 0).all() and (self.scale == 1).all())

    def apply(self, X: torch.Tensor) -> torch.Tensor:
        """``z = (x - shift) / scale`` of ``X : (..., d)``, in the dtype and device of ``X``."""
        if X.shape[-1] != self.dim:
            raise ValueError(f"input transform of {self.dim} features applied to inputs with "
                             f"{X.shape[-1]}")
        return (X - self.shift.to(X)) / self.scale.to(X)


class _TransformedInputs(torch.nn.Module):
    """A gpytorch model called at ``transform.apply(x)``: the stock model on raw features."""

    def __init__(self, model, transform: InputTransform):
        super().__init__()
        self.model = model
        self.transform = transform

    def forward(self, x: torch.Tensor):
        return self.model(self.transform.apply(x))


def _make_model(X: torch.Tensor, Y: torch.Tensor, noise_floor: float):
    """Model and likelihood for ``X : (B, n, d)`` and ``Y : (B, 2, n)``."""
    B = X.shape[0]
    lik = gpytorch.likelihoods.GaussianLikelihood(
        batch_shape=torch.Size([B, 2]),
        noise_constraint=gpytorch.constraints.GreaterThan(noise_floor),
    ).double()
    Xb = X.unsqueeze(1).expand(B, 2, *X.shape[1:])  # (B, 2, n, d)
    model = VelocityGP(Xb, Y, lik).double()
    return model, lik


@dataclass(frozen=True, eq=False)
class GPPosterior:
    """Cached prediction state of a fitted GP pair.

    Attributes
    ----------
    X : (n, d) training features
    Y : (2, n) training targets (``v_x``, ``v_y``)
    lengthscale : (2, d), in units of the kernel's inputs ``z`` (see ``transform``)
    outputscale : (2,)
    noise : (2,) observation-noise variances
    L : (2, n, n) Cholesky factors of ``K + (noise + jitter) I``
    alpha : (2, n) ``(K + noise I)^{-1} y``
    jitter : float added to the diagonal for the factorisation
    transform : InputTransform, ``z = (x - shift) / scale`` (the identity when None)
    Z : (n, d) the kernel's training inputs ``transform.apply(X)``
    """

    X: torch.Tensor
    Y: torch.Tensor
    lengthscale: torch.Tensor
    outputscale: torch.Tensor
    noise: torch.Tensor
    L: torch.Tensor
    alpha: torch.Tensor
    jitter: float = 0.0
    transform: InputTransform | None = None

    def __post_init__(self) -> None:
        tf = self.transform if self.transform is not None else InputTransform.identity(
            int(self.X.shape[-1]))
        object.__setattr__(self, "transform", tf)
        object.__setattr__(self, "Z", tf.apply(self.X))

    @property
    def feature_lengthscale(self) -> torch.Tensor:
        """Length scales ``(2, d)`` in units of the features ``x``: ``lengthscale * scale``."""
        return self.lengthscale * self.transform.scale

    @property
    def n(self) -> int:
        return int(self.X.shape[0])

    @property
    def dim(self) -> int:
        return int(self.X.shape[1])

    @classmethod
    def build(cls, X, Y, lengthscale, outputscale, noise,
              transform: InputTransform | None = None) -> GPPosterior:
        """Factorise ``K + noise I`` (``K`` on ``z = transform(X)``; identity when None)
        with jitter escalation and cache ``L``, ``alpha``."""
        if transform is None:
            transform = InputTransform.identity(int(X.shape[-1]))
        Z = transform.apply(X)
        K = _kernel(Z, Z, lengthscale, outputscale)  # (2, n, n)
        eye = torch.eye(X.shape[0], dtype=X.dtype)
        for jit in _JITTERS:
            A = K + (noise[:, None, None] + jit) * eye
            L, info = torch.linalg.cholesky_ex(A)
            if int(info.max()) == 0:
                alpha = torch.cholesky_solve(Y.unsqueeze(-1), L).squeeze(-1)
                return cls(X, Y, lengthscale, outputscale, noise, L, alpha, float(jit),
                           transform)
        raise NotPSDError(
            f"GP kernel matrix is not positive definite even with jitter {_JITTERS[-1]}"
        )

    def predict(self, Xs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Latent mean and variance at ``Xs : (m, d)``: each ``(m, 2)`` (columns x, y)."""
        Ks = _kernel(self.transform.apply(Xs), self.Z, self.lengthscale,
                     self.outputscale)  # (2, m, n)
        mean = (Ks @ self.alpha.unsqueeze(-1)).squeeze(-1)  # (2, m)
        v = torch.linalg.solve_triangular(self.L, Ks.transpose(-1, -2), upper=False)  # (2, n, m)
        var = (self.outputscale[:, None] - (v * v).sum(-2)).clamp_min(1e-12)  # (2, m)
        return mean.T, var.T

    def log_likelihood(self, Xs: torch.Tensor, U: torch.Tensor) -> torch.Tensor:
        """``sum_s log N(u_x; mu_x, s_x^2 + noise_x) + log N(u_y; mu_y, s_y^2 + noise_y)``.

        ``Xs : (m, d)``, ``U : (m, 2)``; returns a scalar tensor (Habibi et al., eq. 3).
        """
        mean, var = self.predict(Xs)
        return velocity_log_likelihood(U, mean, var, self.noise[None, :]).sum()

    def to_state(self) -> dict:
        """Tensors only: ``X, Y, lengthscale, outputscale, noise, input_shift, input_scale``."""
        state = {k: getattr(self, k) for k in ("X", "Y", "lengthscale", "outputscale", "noise")}
        state["input_shift"] = self.transform.shift
        state["input_scale"] = self.transform.scale
        return state

    @classmethod
    def from_state(cls, state: dict) -> GPPosterior:
        """Rebuild from :meth:`to_state`; a state without ``input_shift``/``input_scale`` (a
        model file saved before the transform existed) gets the identity."""
        d = int(state["X"].shape[-1])
        shift = state.get("input_shift")
        scale = state.get("input_scale")
        tf = InputTransform(torch.zeros(d, dtype=torch.float64) if shift is None else shift,
                            torch.ones(d, dtype=torch.float64) if scale is None else scale)
        return cls.build(state["X"], state["Y"], state["lengthscale"], state["outputscale"],
                         state["noise"], tf)

    def gpytorch_model(self):
        """The stock gpytorch model with these hyper-parameters, in eval mode (reference).

        The returned model takes the features ``x`` and applies the input transform before
        the gpytorch ``ExactGP`` (its attribute ``model``, trained on ``Z``). Its batch shape
        is ``(1, 2)``: evaluate it at ``Xs.expand(1, 2, m, d)``.
        """
        model, lik = _make_model(self.Z[None], self.Y[None], noise_floor=1e-12)
        model.covar_module.base_kernel.lengthscale = self.lengthscale.reshape(1, 2, 1, -1)
        model.covar_module.outputscale = self.outputscale.reshape(1, 2)
        lik.noise = self.noise.reshape(1, 2, 1)
        model.eval()
        lik.eval()
        return _TransformedInputs(model, self.transform).eval(), lik


def velocity_log_likelihood(U: torch.Tensor, mean: torch.Tensor, var: torch.Tensor,
                            noise: torch.Tensor) -> torch.Tensor:
    """Per-sample log likelihood of unit velocities under a GP pair (Habibi et al., eq. 3).

    .. math:: \\log N(u_x; \\mu_x, s_x^2 + \\sigma_{n,x}^2)
              + \\log N(u_y; \\mu_y, s_y^2 + \\sigma_{n,y}^2)

    The one implementation of the rule: :class:`GPPosterior`, the GP bank and the gpytorch
    reference all call it.

    Parameters
    ----------
    U, mean, var : (..., m, 2) unit velocities, latent means and latent variances
    noise : (..., 1, 2) or broadcastable noise variances

    Returns
    -------
    (..., m) tensor
    """
    var = var + noise
    return (-0.5 * ((U - mean) ** 2 / var + torch.log(2 * math.pi * var))).sum(-1)


def _kernel(A: torch.Tensor, B: torch.Tensor, lengthscale: torch.Tensor,
            outputscale: torch.Tensor) -> torch.Tensor:
    """ARD-RBF kernel ``(2, m, n)`` between ``A : (m, d)`` and ``B : (n, d)``."""
    a = A.unsqueeze(0) / lengthscale[:, None, :]  # (2, m, d)
    b = B.unsqueeze(0) / lengthscale[:, None, :]  # (2, n, d)
    d2 = (a * a).sum(-1)[:, :, None] + (b * b).sum(-1)[:, None, :] - 2.0 * a @ b.transpose(-1, -2)
    d2 = d2.clamp_min(0.0)
    # exact zeros instead of values below 1e-150: subnormal floats slow CPU arithmetic badly
    k = torch.exp(-0.5 * d2).masked_fill_(d2 > 690.0, 0.0)
    return outputscale[:, None, None] * k


def _check_data(X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    U = np.asarray(U, dtype=np.float64)
    if X.ndim != 2 or U.shape != (X.shape[0], 2):
        raise ValueError(f"need X (n, d) and U (n, 2); got {X.shape} and {U.shape}")
    if X.shape[0] < 2:
        raise ValueError(f"a GP motion pattern needs at least 2 training points, got {X.shape[0]}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
        raise ValueError("GP training data contain NaN or inf")
    return X, U


def _autograd_step(model: VelocityGP, lik) -> None:
    """Gradients of ``-sum mll`` by autograd through gpytorch's marginal likelihood."""
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
    (-mll(model(*model.train_inputs), model.train_targets).sum()).backward()


def _closed_form_step(model: VelocityGP, lik) -> None:
    """The same gradients in closed form (:func:`~bayes_casnsc.patterns.mll.neg_mll_and_grad`),
    chained to the raw parameters through gpytorch's constraints by autograd."""
    kernel = model.covar_module
    ls = kernel.base_kernel.lengthscale  # (B, 2, 1, d), from the raw parameter
    os_ = kernel.outputscale  # (B, 2)
    noise = lik.noise  # (B, 2, 1)
    x = model.train_inputs[0]  # (B, 2, n, d)
    with torch.no_grad():
        Kf = kernel(x).to_dense()  # (B, 2, n, n)
        _, g_ls, g_os, g_noise = neg_mll_and_grad(x, model.train_targets, Kf, ls[..., 0, :],
                                                  os_, noise[..., 0])
    torch.autograd.backward([ls, os_, noise], [g_ls[..., None, :], g_os, g_noise[..., None]])


#: The gradient step of each ``GPConfig.gradient``.
_STEPS = {"closed": _closed_form_step, "autograd": _autograd_step}


def _fit_group(X: torch.Tensor, Y: torch.Tensor, init_ls: torch.Tensor,
               config: GPConfig) -> list[GPPosterior]:
    """Fit ``B`` GP pairs of equal size together: ``X (B, n, d)``, ``Y (B, 2, n)``; each
    pattern's inputs are centred (:meth:`InputTransform.centring`) before gpytorch sees them."""
    B = X.shape[0]
    transforms = [InputTransform.centring(X[b]) for b in range(B)]
    Z = torch.stack([tf.apply(X[b]) for b, tf in enumerate(transforms)])  # (B, n, d)
    noise_floor = config.noise_floor
    for _attempt in range(3):
        model, lik = _make_model(Z, Y, noise_floor)
        model.covar_module.base_kernel.lengthscale = init_ls[:, None, None, :].expand(B, 2, 1, -1)
        model.covar_module.outputscale = torch.full((B, 2), 0.5, dtype=torch.float64)
        lik.noise = torch.full((B, 2, 1), 0.05, dtype=torch.float64)
        model.train()
        lik.train()
        opt = torch.optim.Adam(model.parameters(), lr=config.lr)
        step = _STEPS[config.gradient]
        try:
            for _ in range(config.n_iter):
                opt.zero_grad()
                # the patterns' parameters are disjoint, so Adam on the sum is the same as
                # B independent Adam runs (its update is elementwise)
                step(model, lik)
                opt.step()
            break
        except NotPSDError:
            noise_floor *= 10.0
    else:  # pragma: no cover - three escalations all failed
        raise NotPSDError(f"GP fitting failed even with noise floor {noise_floor}")
    with torch.no_grad():
        ls = model.covar_module.base_kernel.lengthscale.detach().reshape(B, 2, -1).clone()
        os_ = model.covar_module.outputscale.detach().reshape(B, 2).clone()
        noise = lik.noise.detach().reshape(B, 2).clone()
    return [GPPosterior.build(X[b], Y[b], ls[b], os_[b], noise[b], transforms[b])
            for b in range(B)]


def fit_motion_gps(data: Sequence[tuple[np.ndarray, np.ndarray]], config: GPConfig = GPConfig(),
                   progress: bool = False, desc: str = "GP patterns") -> list[GPPosterior]:
    """Fit many GP pairs, batching those of equal size (after subsampling) in gpytorch.

    Parameters
    ----------
    data : sequence of ``(X (n_i, d), U (n_i, 2))``, the same ``d`` for all
    config : GPConfig
    progress : show a tqdm bar over the groups of equal size

    Returns
    -------
    list of GPPosterior, in the order of ``data``. Each pattern keeps its own
    hyper-parameters; batching changes only the cost (every pattern that reaches
    ``max_points`` lands in one batch).
    """
    prepared = []
    for X, U in data:
        X, U = _check_data(X, U)
        idx = subsample_indices(X.shape[0], config.max_points)
        prepared.append((X[idx], U[idx]))
    groups: dict[tuple[int, int], list[int]] = {}
    for i, (X, _) in enumerate(prepared):
        groups.setdefault(X.shape, []).append(i)
    out: list[GPPosterior | None] = [None] * len(prepared)
    chunks = [members[i:i + config.max_batch] for _, members in sorted(groups.items(), reverse=True)
              for i in range(0, len(members), config.max_batch)]
    for members in tqdm(chunks, desc=desc, disable=not progress, leave=False):
        X = torch.from_numpy(np.stack([prepared[i][0] for i in members]))  # (B, n, d)
        Y = torch.from_numpy(np.stack([prepared[i][1].T for i in members]))  # (B, 2, n)
        init_ls = torch.from_numpy(np.maximum(X.numpy().std(axis=1), config.min_lengthscale))
        for i, post in zip(members, _fit_group(X, Y, init_ls, config)):
            out[i] = post
    return out  # type: ignore[return-value]


def fit_motion_gp(X: np.ndarray, U: np.ndarray, config: GPConfig = GPConfig()) -> GPPosterior:
    """Fit one GP pair on features ``X : (n, d)`` and unit velocities ``U : (n, 2)``.

    Subsamples to ``config.max_points``, maximises the marginal likelihood with Adam, and
    returns the cached posterior.
    """
    return fit_motion_gps([(X, U)], config)[0]
