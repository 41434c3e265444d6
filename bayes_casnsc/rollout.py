"""Fast batched prediction: cached GP posteriors as padded tensors, one program per step.

gpytorch's per-call overhead dominates for many small GPs evaluated at one point at a time
(gpytorch issue #738), so after ``fit`` every GP pair's prediction state is stacked into a
:class:`GPBank` of padded tensors and Algorithm 1 runs as plain batched torch:

* the source likelihoods ``log P(t' | GP^uni_k)`` of all pedestrians under all unitary
  patterns in one product per chunk of pedestrians;
* the candidate likelihoods and the 5 s rollouts of all candidates of all pedestrians
  together, in an *entry* layout: rows (candidates) are sorted by their GP and cut into
  entries of at most ``c`` rows that share one GP, so each step is two batched matrix
  products ``(E, 2, c, d+1) @ (E, 2, d+1, N)`` and ``(E, 2, c, N) @ (E, 2, N, N+1)``
  whatever the number of distinct GPs.

Kernel algebra
--------------
With ARD length scales ``l`` (per output),

.. math:: \\log k(x, X_i) = \\log\\sigma_f^2 - \\tfrac12 |X_i / l|^2
          + x \\cdot (X_i / l^2) - \\tfrac12 x^2 \\cdot l^{-2},

so ``B = [X_i / l^2, \\log\\sigma_f^2 - |X_i / l|^2 / 2, -l^{-2} / 2]`` is cached and one
product with ``[x, 1, x^2]`` gives the exponent. ``C = [\\alpha, L^{-T}]`` is cached as well, so ``k C`` gives the mean
``k \\alpha`` and ``v = L^{-1} k`` at once; the latent variance is
``\\sigma_f^2 - |v|^2``. Padded training points have a very negative exponent (zero kernel)
and zero rows in ``C``. Exponents are clamped at ``-600`` (kernel values below ``1e-260``,
no subnormal floats, which are slow on CPUs).

The step-by-step numpy/GPPosterior path (:meth:`CASNSC.rollout`) and the stock gpytorch
models (:func:`gpytorch_reference_predict`) are the references; the tests check this path
against both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from .patterns.gp import GPPosterior

__all__ = ["GPBank", "BatchPrediction", "gpytorch_reference_predict"]

_PAD_LOGK = -1.0e4
_CLAMP = -600.0


class GPBank:
    """Prediction state of many GP pairs as padded tensors.

    Parameters
    ----------
    posteriors : sequence of GPPosterior (all with the same feature dimension ``d``)
    dtype : torch dtype (float64 by default; float32 halves time and memory, ~1e-5 error)
    device : torch device

    Attributes
    ----------
    B : (G, 2, 2d+1, N) ``[X / l^2, log sf^2 - |X / l|^2 / 2, -1 / (2 l^2)]`` transposed,
        padded to ``N`` (so that ``[x, 1, x^2] B`` is ``log k(x, X)``)
    C : (G, 2, N, N+1) ``[alpha, L^{-T}]``
    inv_ls : (G, 2, d), outputscale : (G, 2), noise : (G, 2)
    """

    def __init__(self, posteriors: Sequence[GPPosterior], dtype: torch.dtype = torch.float64,
                 device: str | torch.device = "cpu"):
        posteriors = list(posteriors)
        if not posteriors:
            raise ValueError("a GPBank needs at least one GP posterior")
        dims = {p.dim for p in posteriors}
        if len(dims) != 1:
            raise ValueError(f"all GPs of a bank need the same feature dimension, got {sorted(dims)}")
        d = dims.pop()
        G, N = len(posteriors), max(p.n for p in posteriors)
        B = torch.zeros(G, 2, N, 2 * d + 1, dtype=torch.float64)
        B[..., d] = _PAD_LOGK
        C = torch.zeros(G, 2, N, N + 1, dtype=torch.float64)
        for g, p in enumerate(posteriors):
            n = p.n
            inv2 = p.lengthscale ** -2  # (2, d)
            B[g, :, :n, :d] = p.X[None] * inv2[:, None, :]
            B[g, :, :n, d] = (torch.log(p.outputscale)[:, None]
                              - 0.5 * (p.X[None] ** 2 * inv2[:, None, :]).sum(-1))
            B[g, :, :, d + 1:] = -0.5 * inv2[:, None, :]
            eye = torch.eye(n, dtype=torch.float64).expand(2, n, n)
            Linv = torch.linalg.solve_triangular(p.L, eye, upper=False)  # (2, n, n)
            C[g, :, :n, 0] = p.alpha
            C[g, :, :n, 1:n + 1] = Linv.transpose(-1, -2)
        kw = dict(dtype=dtype, device=device)
        self.d, self.G, self.N = d, G, N
        self.dtype, self.device = dtype, torch.device(device)
        self.B = B.transpose(-1, -2).contiguous().to(**kw)  # (G, 2, d+1, N)
        self.C = C.to(**kw)
        self.inv_ls = torch.stack([1.0 / p.lengthscale for p in posteriors]).to(**kw)
        self.outputscale = torch.stack([p.outputscale for p in posteriors]).to(**kw)
        self.noise = torch.stack([p.noise for p in posteriors]).to(**kw)

    def subset(self, index: Sequence[int] | torch.Tensor) -> _Entries:
        """Parameters of the GPs ``index : (E,)`` (gathered copies), for the entry layout."""
        idx = torch.as_tensor(index, dtype=torch.long, device=self.device)
        return _Entries(self.B[idx], self.C[idx], self.inv_ls[idx], self.outputscale[idx],
                        self.noise[idx])

    def predict(self, g: int, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and latent variance of GP ``g`` at ``X : (m, d)``: each ``(m, 2)``."""
        e = self.subset([g])
        mean, var = e.predict(torch.as_tensor(X, dtype=self.dtype, device=self.device)[None])
        return mean[0], var[0]


@dataclass(frozen=True)
class _Entries:
    """GP parameters of ``E`` entries (one GP each): see :class:`GPBank`."""

    B: torch.Tensor  # (E, 2, 2d+1, N)
    C: torch.Tensor  # (E, 2, N, N+1): [alpha, L^-T]
    inv_ls: torch.Tensor  # (E, 2, d)
    outputscale: torch.Tensor  # (E, 2)
    noise: torch.Tensor  # (E, 2)

    def __post_init__(self) -> None:
        # alpha as its own contiguous tensor: a product with the strided view C[..., :1]
        # would copy all of C at every rollout step
        object.__setattr__(self, "alpha", self.C[..., :1].contiguous())  # (E, 2, N, 1)

    def __getitem__(self, sl: slice) -> _Entries:
        return _Entries(self.B[sl], self.C[sl], self.inv_ls[sl], self.outputscale[sl],
                        self.noise[sl])

    def __len__(self) -> int:
        return int(self.B.shape[0])

    def kernel(self, X: torch.Tensor, ones: torch.Tensor | None = None) -> torch.Tensor:
        """``k(X, X_train)`` of each entry's GP: ``X (E, m, d)`` -> ``(E, 2, m, N)``.

        ``ones``: an optional ``(E, m, 1)`` tensor of ones (reused by the rollout loop).
        """
        if ones is None:
            ones = torch.ones(X.shape[:-1] + (1,), dtype=X.dtype, device=X.device)
        z = torch.cat([X, ones, X * X], -1)[:, None] @ self.B  # (E, 2, m, N)
        return torch.exp(z.clamp_min_(_CLAMP))

    def mean(self, X: torch.Tensor, ones: torch.Tensor | None = None) -> torch.Tensor:
        """Posterior mean at ``X (E, m, d)``: ``(E, m, 2)`` (``O(N d)`` per point)."""
        return (self.kernel(X, ones) @ self.alpha)[..., 0].transpose(1, 2)

    def predict(self, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and latent variance at ``X : (E, m, d)`` (entry ``e`` under its GP).

        Returns ``mean (E, m, 2)`` and ``var (E, m, 2)``; the variance costs ``O(N^2)``
        per point, as one matrix product per entry.
        """
        out = self.kernel(X) @ self.C  # (E, 2, m, N+1)
        mean = out[..., 0]
        var = (self.outputscale[:, :, None] - out[..., 1:].square().sum(-1)).clamp_min_(1e-12)
        return mean.transpose(1, 2), var.transpose(1, 2)

    def log_likelihood(self, X: torch.Tensor, U: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Per-sample terms of Habibi et al. eq. 3, zero where ``mask`` is false.

        ``X (E, m, d)``, ``U (E, m, 2)``, ``mask (E, m)``; returns ``(E, m)``:
        ``log N(u_x; mu_x, s_x^2 + noise_x) + log N(u_y; mu_y, s_y^2 + noise_y)``.
        """
        mean, var = self.predict(X)
        var = var + self.noise[:, None, :]
        ll = -0.5 * ((U - mean) ** 2 / var + torch.log(2 * math.pi * var))  # (E, m, 2)
        return ll.sum(-1) * mask

    def rows_per_chunk(self, points_per_entry: int, memory_mb: float) -> int:
        """Entries per chunk so that one ``(e, 2, m, N+1)`` product fits ``memory_mb``."""
        per = 3 * 2 * points_per_entry * (self.C.shape[-1]) * self.C.element_size()
        return max(1, int(memory_mb * 2**20 // max(per, 1)))


@dataclass(frozen=True, eq=False)
class BatchPrediction:
    """Padded predictions of ``P`` pedestrians with at most ``J`` candidates each.

    Attributes
    ----------
    paths : (P, J, H, 2) tensor, metres
    std : (P, J, H) tensor, positional std (metres)
    weights : (P, J) tensor, zero for padding, each row summing to 1
    mask : (P, J) bool tensor, real candidates
    atoms : (P, J) long tensor, next atom of each candidate (``-1`` padding)
    log_likelihoods : (P, J) tensor, GP log likelihood of the observed track per candidate
    log_prior : (P, J) tensor, the log transition prior of each candidate (counts or the
        Bayesian posterior predictive; ``-inf`` padding): ``weights = softmax(beta * ll + lp)``
    source_atom : (P,) long tensor, ``k_hat``
    source_log_likelihoods : (P, K) tensor (``-inf`` for atoms without a unitary pattern)
    p0 : (P, 2) tensor, last observed positions
    t_now : (P,) tensor
    t : (H,) tensor, seconds after ``t_now``
    timing : dict, wall seconds of the stages (observed features, source likelihoods,
        candidate likelihoods, rollout, total)
    """

    paths: torch.Tensor
    std: torch.Tensor
    weights: torch.Tensor
    mask: torch.Tensor
    atoms: torch.Tensor
    log_likelihoods: torch.Tensor
    log_prior: torch.Tensor
    source_atom: torch.Tensor
    source_log_likelihoods: torch.Tensor
    p0: torch.Tensor
    t_now: torch.Tensor
    t: torch.Tensor
    timing: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.paths.shape[0])


def entry_layout(gp_of_row: np.ndarray, max_rows: int | None = None):
    """Sort rows by GP and cut them into entries of at most ``c`` rows sharing one GP.

    Parameters
    ----------
    gp_of_row : (M,) int array, the GP of each row
    max_rows : entry size ``c``; default ``ceil(M / G_used)`` (so there are at most
        ``2 G_used`` entries and at most ``M`` padding rows)

    Returns
    -------
    entry_gp : (E,) int array
    slot : (E, c) int array, the row in each slot (``-1`` padding)
    """
    gp_of_row = np.asarray(gp_of_row, dtype=np.int64)
    M = gp_of_row.shape[0]
    used, counts = np.unique(gp_of_row, return_counts=True)
    c = int(max_rows) if max_rows else max(1, math.ceil(M / max(len(used), 1)))
    order = np.argsort(gp_of_row, kind="stable")
    entry_gp, slots = [], []
    start = 0
    for g, n in zip(used, counts):
        rows = order[start:start + n]
        start += n
        for s in range(0, n, c):
            chunk = rows[s:s + c]
            entry_gp.append(g)
            slots.append(np.pad(chunk, (0, c - chunk.size), constant_values=-1))
    return np.array(entry_gp, dtype=np.int64), np.stack(slots)


def rollout_entries(entries: _Entries, program, p0: torch.Tensor, ped: torch.Tensor,
                    speed: torch.Tensor, init_dir: torch.Tensor, H: int, dt: float,
                    memory_mb: float = 64.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Roll every entry row out for ``H`` steps (the predictor's step rule, batched).

    The positions depend on the GP means only, so the loop over steps evaluates means
    (``O(N d)`` per row and step) and keeps the features of every step; the latent
    variances of all steps follow in one matrix product per chunk of entries afterwards
    (the same numbers as evaluating them step by step, at matrix-matrix speed).

    Parameters
    ----------
    entries : GP parameters of the ``E`` entries
    program : batched feature program ``(xy (E*c, 2), ped (E*c,)) -> (X, R | None)``
    p0, init_dir : (E, c, 2) start positions and initial unit directions
    ped : (E, c) long, the pedestrian of each row (for the signal table)
    speed : (E, c) metres per second
    H : number of steps; dt : step in seconds
    memory_mb : budget of the variance products

    Returns
    -------
    paths : (E, c, H, 2) and std : (E, c, H)
    """
    E, c = ped.shape
    p = p0.clone()
    direction = init_dir.clone()
    step = (speed * dt)[..., None]  # (E, c, 1)
    paths = torch.empty(E, c, H, 2, dtype=p.dtype, device=p.device)
    feats = None
    flat_ped = ped.reshape(-1)
    ones = torch.ones(E, c, 1, dtype=p.dtype, device=p.device)
    for h in range(H):
        X, R = program(p.reshape(-1, 2), flat_ped)
        if feats is None:
            feats = torch.empty(E, c, H, X.shape[-1], dtype=p.dtype, device=p.device)
        X = X.reshape(E, c, -1)
        feats[:, :, h] = X
        mean = entries.mean(X, ones)  # (E, c, 2)
        if R is not None:  # back from the velocity frame: mu_world = R^T mu
            mean = (mean.reshape(-1, 1, 2) @ R).reshape(E, c, 2)
        nrm = mean.norm(dim=-1, keepdim=True)
        direction = torch.where(nrm > 1e-6, mean / nrm.clamp_min(1e-12), direction)
        p = p + step * direction
        paths[:, :, h] = p
    # positional variance: var_h = sum_{s<=h} (speed dt)^2 mean_xy(sigma^2(X_s) + noise)
    var = torch.empty(E, c, H, dtype=p.dtype, device=p.device)
    n_chunk = entries.rows_per_chunk(c * H, memory_mb)
    for a in range(0, E, n_chunk):
        sub = entries[a:a + n_chunk]
        e = len(sub)
        _, v = sub.predict(feats[a:a + e].reshape(e, c * H, -1))  # (e, c*H, 2)
        var[a:a + e] = v.reshape(e, c, H, 2).mean(-1) + sub.noise.mean(-1)[:, None, None]
    std = (((speed * dt) ** 2)[..., None] * var).cumsum(-1).sqrt()
    return paths, std


def gpytorch_reference_predict(model, observed, scene=None, t_now: float | None = None):
    """Algorithm 1 evaluated step by step with the stock gpytorch models (the reference).

    Every GP evaluation (source likelihoods, candidate likelihoods, each rollout step) calls
    the fitted pattern's gpytorch ``ExactGP`` in eval mode, one call per GP and step. Slow
    on purpose: the benchmark's baseline and the fast path's check.

    Returns
    -------
    PredictionSet (the same fields as :meth:`CASNSC.predict`)
    """
    import gpytorch

    from .features import get_feature_set
    from .kinematics import unit_velocity
    from .prediction import PredictionSet

    model._check_fitted()
    fs = get_feature_set(model.feature_set)
    cache: dict = {}

    def gp_eval(key, X):
        if key not in cache:
            cache[key] = model.gps_[key].gpytorch_model()
        m, _lik = cache[key]
        Xb = X.expand(1, 2, *X.shape)
        with torch.no_grad(), gpytorch.settings.fast_computations(False, False, False):
            out = m(Xb)
        return out.mean[0].T, out.variance[0].T  # (m, 2) each

    def loglik(key, X, U):
        mean, var = gp_eval(key, X)
        var = var + model.gps_[key].noise[None, :]
        return float((-0.5 * ((U - mean) ** 2 / var + torch.log(2 * math.pi * var))).sum())

    tr = model._observed(observed)
    t_now = float(tr.t[-1]) if t_now is None else float(t_now)
    X, U = model._observed_features(tr, scene)
    K = int(model.atoms_.shape[0])
    ll_src = np.array([loglik((k, k), X, U) if (k, k) in model.gps_ else -np.inf
                       for k in range(K)])
    k_hat = int(np.argmax(ll_src))
    post = np.exp(ll_src - ll_src.max())
    post /= post.sum()
    cands = model.candidates(k_hat)
    _, speed, moving = unit_velocity(tr.xy, model.dt, model.min_speed)
    mean_speed = float(speed[moving].mean()) if moving.any() else float(speed.mean())
    disp = tr.xy[-1] - tr.xy[-min(len(tr), 6)]
    init_dir = disp / max(np.linalg.norm(disp), 1e-9)
    H = int(round(model.horizon_s / model.dt))
    paths, stds, lls, prior = [], [], [], []
    for j in cands:
        key = (k_hat, j)
        lls.append(loglik(key, X, U))
        p = np.asarray(tr.xy[-1], dtype=np.float64).copy()
        direction = init_dir.copy()
        step = mean_speed * model.dt
        var = 0.0
        path, std = np.empty((H, 2)), np.empty(H)
        noise = float(model.gps_[key].noise.mean())
        for h in range(H):
            Xs = torch.from_numpy(fs(p[None], np.array([t_now]), scene))
            mu, v = gp_eval(key, Xs)
            mu = mu[0].numpy()
            R = fs.rotations(p[None], scene)
            if R is not None:
                mu = R[0].T @ mu
            nrm = float(np.linalg.norm(mu))
            if nrm > 1e-6:
                direction = mu / nrm
            p = p + step * direction
            var += step * step * (float(v[0].mean()) + noise)
            path[h], std[h] = p, np.sqrt(var)
        paths.append(path)
        stds.append(std)
        prior.append(model.ends_[k_hat] if j == k_hat else model.transitions_[k_hat, j])
    lls_arr = np.array(lls)
    logw = lls_arr.copy()
    if model.count_prior:
        logw = logw + np.log(np.maximum(np.array(prior, dtype=np.float64), 0.5))
    w = np.exp(logw - logw.max())
    w /= w.sum()
    return PredictionSet(
        paths=np.stack(paths), std=np.stack(stds), weights=w, atoms=np.array(cands),
        t=model.dt * np.arange(1, H + 1), t_now=t_now, p0=tr.xy[-1], method=model.method,
        source_atom=k_hat, source_posterior=post, log_likelihoods=lls_arr,
    )
