"""The GP bank: every fitted GP pair's prediction state as padded tensors.

gpytorch's per-call overhead dominates for many small GPs evaluated at one point at a time
(gpytorch issue #738), so after ``fit`` every GP pair's cached posterior is stacked into a
:class:`GPBank` and evaluated as plain batched torch. Rows (candidates) that share a GP are
grouped into *entries* (:func:`entry_layout`), so that one step of all rows is two batched
matrix products ``(E, 2, c, d+1) @ (E, 2, d+1, N)`` and ``(E, 2, c, N) @ (E, 2, N, N+1)``
whatever the number of distinct GPs.

Kernel algebra
--------------
With ARD length scales ``l`` (per output),

.. math:: \\log k(x, X_i) = \\log\\sigma_f^2 - \\tfrac12 |X_i / l|^2
          + x \\cdot (X_i / l^2) - \\tfrac12 x^2 \\cdot l^{-2},

so ``B = [X_i / l^2, \\log\\sigma_f^2 - |X_i / l|^2 / 2, -l^{-2} / 2]`` is cached and one
product with ``[x, 1, x^2]`` gives the exponent. ``C = [\\alpha, L^{-T}]`` is cached as
well, so ``k C`` gives the mean ``k \\alpha`` and ``v = L^{-1} k`` at once; the latent
variance is ``\\sigma_f^2 - |v|^2``. Padded training points have a very negative exponent
(zero kernel) and zero rows in ``C``. Exponents are clamped at ``-600`` (kernel values below
``1e-260``, no subnormal floats, which are slow on CPUs).

Everything above is in the kernel's inputs ``z = (x - shift) / scale`` of each GP (its
:class:`~bayes_casnsc.patterns.gp.InputTransform`): ``B`` is built from the centred training
inputs ``Z`` and every query ``x`` is transformed per entry before the product (the
expansion above cancels catastrophically for inputs far from the origin, which is what the
centring prevents). The transform is applied in the dtype of the query, so in float32 the
features themselves must already be representable (coordinates near the origin or of UTM
size lose centimetres to float32 before any GP arithmetic).

Fast variances
--------------
``GPBank(..., variance="fast", rank=r)`` replaces ``L^{-T}`` in ``C`` by a low-rank cache of
``r`` columns (:mod:`~bayes_casnsc.patterns.lowrank`), computed once per GP in float64 when
the bank is built, so the variance product costs ``O(N r)`` per point instead of
``O(N^2)``: ``C = [alpha, W]`` is ``(G, 2, N, r+1)``. With the float64 default scheme
``"eig"`` (a deflated truncated eigendecomposition, ``A^{-1} ~ c I - W W^T``)

.. math:: s^2(x) = \\sigma_f^2 - c\\,|k|^2 + |W^\\top k|^2,

and with ``"truncated"`` or ``"lanczos"`` (LOVE, Pleiss et al. 2018, gpytorch's
``fast_pred_var``), ``R R^T ~ A^{-1}``, ``s^2(x) = \\sigma_f^2 - |R^\\top k|^2``. The
means are unchanged (the same ``alpha``), so the rollout of a given candidate is identical;
the variances enter the likelihoods (hence the source atom, the candidates and their
weights) and the positional std. The error of each rank on the bench inputs is measured by
:func:`bayes_casnsc.bench.fast_variance_figures`; :data:`DEFAULT_FAST_RANKS` are chosen
from it.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType

import numpy as np
import torch

from ..arrays import as_numpy, exp_clamped_, namespace
from .gp import GPPosterior, velocity_log_likelihood
from .lowrank import (
    LOW_RANK_SCHEMES,
    deflated_inverse_root,
    lanczos_inverse_root,
    truncated_inverse_root,
)

__all__ = ["DEFAULT_FAST_RANKS", "GPBank", "GPEntries", "VARIANCES", "entry_layout"]

#: The variance modes of a bank: exact (triangular factor) or fast (low-rank cache).
VARIANCES = ("exact", "fast")
#: Default columns of the low-rank cache of ``variance="fast"`` per scheme: the smallest
#: rank tried that kept the bench model's predictions within 1e-2 m and 1e-3 in weight with
#: a margin of ten (:func:`bayes_casnsc.bench.fast_variance_figures`; the figures are
#: summarised in the module docstring of :mod:`~bayes_casnsc.patterns.lowrank`).
DEFAULT_FAST_RANKS = MappingProxyType({"eig": 96, "truncated": 128, "lanczos": 128})

_PAD_LOGK = -1.0e4
_CLAMP = -600.0


class GPBank:
    """Prediction state of many GP pairs as padded tensors.

    Parameters
    ----------
    posteriors : sequence of GPPosterior (all with the same feature dimension ``d``)
    dtype : torch dtype (float64 by default; float32 halves time and memory, ~1e-5 error)
    device : torch device
    variance : ``"exact"`` (default: ``|L^{-1} k|^2``, ``O(N^2)`` per point) or ``"fast"``
        (a rank-``rank`` cache, ``O(N rank)`` per point; see the module docstring)
    rank : columns of the fast cache (default :data:`DEFAULT_FAST_RANKS` of the scheme; a
        GP with at most ``rank`` points is exact; ``rank >= N`` is no faster than exact);
        fast only
    scheme : fast only (:mod:`~bayes_casnsc.patterns.lowrank`): ``"eig"`` (deflated
        truncated eigendecomposition; the default in float64), ``"truncated"`` (the plain
        truncated eigendecomposition; the default in other dtypes, where the deflation's
        cancellation costs more than it gains) or ``"lanczos"`` (LOVE). ``"eig"`` needs
        float64.

    Attributes
    ----------
    B : (G, 2, 2d+1, N) ``[X / l^2, log sf^2 - |X / l|^2 / 2, -1 / (2 l^2)]`` transposed,
        padded to ``N`` (so that ``[x, 1, x^2] B`` is ``log k(x, X)``)
    C : (G, 2, N, N+1) ``[alpha, L^{-T}]`` (exact) or (G, 2, N, r+1) ``[alpha, W]`` (fast,
        ``r = min(rank, N)``)
    deflation : (G, 2) ``c`` of ``A^{-1} ~ c I - W W^T`` (fast ``"eig"``), else None
    inv_ls : (G, 2, d), outputscale : (G, 2), noise : (G, 2)
    shift, inv_scale : (G, d) the input transforms ``z = (x - shift) * inv_scale``
    variance, rank, scheme : the options (``rank`` and ``scheme`` None for exact)
    """

    def __init__(self, posteriors: Sequence[GPPosterior], dtype: torch.dtype = torch.float64,
                 device: str | torch.device = "cpu", variance: str = "exact",
                 rank: int | None = None, scheme: str | None = None):
        if variance not in VARIANCES:
            raise ValueError(f"variance must be one of {VARIANCES}, got {variance!r}")
        if variance == "fast":
            if scheme is None:
                scheme = "eig" if dtype == torch.float64 else "truncated"
            if scheme not in LOW_RANK_SCHEMES:
                raise ValueError(f"scheme must be one of {LOW_RANK_SCHEMES}, got {scheme!r}")
            if scheme == "eig" and dtype != torch.float64:
                raise ValueError(f"the deflated 'eig' cache needs float64 (it subtracts two "
                                 f"terms of size |k|^2 / noise), got {dtype}; use "
                                 "scheme='truncated' or 'lanczos'")
            rank = DEFAULT_FAST_RANKS[scheme] if rank is None else rank
            if isinstance(rank, bool) or not isinstance(rank, numbers.Integral) or rank < 1:
                raise ValueError(f"rank must be a positive integer, got {rank!r}")
            rank = int(rank)
        elif rank is not None or scheme is not None:
            raise ValueError("rank and scheme are options of variance='fast'")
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
        fast = variance == "fast"
        width = min(rank, N) if fast else N
        C = torch.zeros(G, 2, N, width + 1, dtype=torch.float64)
        defl = torch.zeros(G, 2, dtype=torch.float64) if fast and scheme == "eig" else None
        for g, p in enumerate(posteriors):
            n = p.n
            inv2 = p.lengthscale ** -2  # (2, d)
            B[g, :, :n, :d] = p.Z[None] * inv2[:, None, :]
            B[g, :, :n, d] = (torch.log(p.outputscale)[:, None]
                              - 0.5 * (p.Z[None] ** 2 * inv2[:, None, :]).sum(-1))
            B[g, :, :, d + 1:] = -0.5 * inv2[:, None, :]
            C[g, :, :n, 0] = p.alpha
            if not fast:
                eye = torch.eye(n, dtype=torch.float64).expand(2, n, n)
                Linv = torch.linalg.solve_triangular(p.L, eye, upper=False)  # (2, n, n)
                C[g, :, :n, 1:n + 1] = Linv.transpose(-1, -2)
                continue
            A = p.L @ p.L.transpose(-1, -2)  # K + (noise + jitter) I, as factorised
            if defl is not None:
                W, defl[g] = deflated_inverse_root(A, rank, p.noise + p.jitter)
            elif scheme == "truncated":
                W = truncated_inverse_root(A, rank)
            else:
                W = lanczos_inverse_root(A, rank)
            C[g, :, :n, 1:W.shape[-1] + 1] = W
        kw = dict(dtype=dtype, device=device)
        self.variance = variance
        self.rank, self.scheme = (rank, scheme) if fast else (None, None)
        self.deflation = None if defl is None else defl.to(**kw)
        self.d, self.G, self.N = d, G, N
        self.dtype, self.device = dtype, torch.device(device)
        self.B = B.transpose(-1, -2).contiguous().to(**kw)  # (G, 2, d+1, N)
        self.C = C.to(**kw)
        self.inv_ls = torch.stack([1.0 / p.lengthscale for p in posteriors]).to(**kw)
        self.outputscale = torch.stack([p.outputscale for p in posteriors]).to(**kw)
        self.noise = torch.stack([p.noise for p in posteriors]).to(**kw)
        self.shift = torch.stack([p.transform.shift for p in posteriors]).to(**kw)
        self.inv_scale = torch.stack([1.0 / p.transform.scale for p in posteriors]).to(**kw)

    def subset(self, index: Sequence[int] | torch.Tensor, gather: bool = True) -> GPEntries:
        """Parameters of the GPs ``index : (E,)`` for the entry layout: gathered copies, but
        ``C`` read in place without ``gather`` (see :class:`GPEntries`)."""
        idx = torch.as_tensor(index, dtype=torch.long, device=self.device)
        small = [x.index_select(0, idx) for x in (self.inv_ls, self.outputscale, self.noise,
                                                  self.shift, self.inv_scale)]
        C, gp = (self.C.index_select(0, idx), None) if gather else (self.C, idx)
        return GPEntries(self.B.index_select(0, idx), C, gp, *small,
                         None if self.deflation is None else
                         self.deflation.index_select(0, idx))

    def predict(self, g: int, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and latent variance of GP ``g`` at ``X : (m, d)``: each ``(m, 2)``."""
        e = self.subset([g])
        mean, var = e.predict(torch.as_tensor(X, dtype=self.dtype, device=self.device)[None])
        return mean[0], var[0]


@dataclass(frozen=True)
class GPEntries:
    """GP parameters of ``E`` entries (one GP each): see :class:`GPBank`.

    The small per-entry tensors are gathered copies. The large ``C`` is gathered too
    (``gp`` None: entries built once and kept, as the unitary patterns of the source stage),
    or stays the bank's own tensor, read through each entry's index ``gp`` (entries built
    per prediction: on a CPU, one product per entry over a view of the bank's ``C`` costs
    less than copying the entries' ``C`` out first and one batched product, from 5 to 200
    entries of 200-point GPs).
    """

    B: torch.Tensor  # (E, 2, 2d+1, N)
    C: torch.Tensor  # (E or G, 2, N, N+1): [alpha, L^-T]; fast: (., 2, N, r+1) [alpha, W]
    gp: torch.Tensor | None  # (E,) long: the GP of each entry in the bank's C, or None
    inv_ls: torch.Tensor  # (E, 2, d)
    outputscale: torch.Tensor  # (E, 2)
    noise: torch.Tensor  # (E, 2)
    shift: torch.Tensor  # (E, d): the input transforms z = (x - shift) * inv_scale
    inv_scale: torch.Tensor  # (E, d)
    deflation: torch.Tensor | None = None  # (E, 2): c of A^-1 ~ c I - W W^T (fast "eig")

    def __post_init__(self) -> None:
        # alpha as its own contiguous tensor: a product with the strided view C[..., :1]
        # would copy all of C at every rollout step
        alpha = self.C[..., :1]
        object.__setattr__(self, "alpha", alpha.contiguous() if self.gp is None
                           else alpha.index_select(0, self.gp))  # (E, 2, N, 1)
        object.__setattr__(self, "_unit_scale", bool((self.inv_scale == 1).all()))

    def __getitem__(self, sl: slice) -> GPEntries:
        C, gp = (self.C[sl], None) if self.gp is None else (self.C, self.gp[sl])
        return GPEntries(self.B[sl], C, gp, self.inv_ls[sl], self.outputscale[sl],
                         self.noise[sl], self.shift[sl], self.inv_scale[sl],
                         None if self.deflation is None else self.deflation[sl])

    def _times_C(self, k: torch.Tensor) -> torch.Tensor:
        """``k[e] @ C_e`` for every entry: ``k (E, 2, m, N)`` -> ``(E, 2, m, w)``: one batched
        product of a gathered ``C``; with ``gp``, on a CPU one product per entry over the
        bank's ``C`` (no gathered copy), elsewhere a batched product of ``C[gp]``."""
        if self.gp is None:
            return k @ self.C
        if k.device.type != "cpu":
            return k @ self.C.index_select(0, self.gp)
        out = k.new_empty(k.shape[:-1] + (self.C.shape[-1],))
        for e, g in enumerate(self.gp.tolist()):
            torch.matmul(k[e], self.C[g], out=out[e])
        return out

    def __len__(self) -> int:
        return int(self.B.shape[0])

    def kernel(self, X: torch.Tensor, ones: torch.Tensor | None = None) -> torch.Tensor:
        """``k(X, X_train)`` of each entry's GP: ``X (E, m, d)`` features (transformed here to
        each entry's ``z``) -> ``(E, 2, m, N)``.

        ``ones``: an optional ``(E, m, 1)`` tensor of ones (reused by the rollout loop).
        """
        z = self._kernel_inputs(X, ones)[:, None] @ self.B  # (E, 2, m, N)
        return z.clamp_min_(_CLAMP).exp_()

    def _kernel_inputs(self, X, ones=None):
        """``[z, 1, z^2]`` of ``X (E, m, d)`` in each entry's transform: ``(E, m, 2d+1)``.

        ``X`` a tensor, or a numpy array on a CPU bank (then numpy throughout)."""
        xp = namespace(X)
        shift, inv_scale = (self.shift, self.inv_scale) if xp is torch else self._numpy[:2]
        X = X - shift[:, None, :]
        if not self._unit_scale:
            X = X * inv_scale[:, None, :]
        if ones is None:
            ones = (xp.ones(X.shape[:-1] + (1,), dtype=X.dtype) if xp is np else
                    torch.ones(X.shape[:-1] + (1,), dtype=X.dtype, device=X.device))
        return xp.concatenate([X, ones, X * X], -1)

    @cached_property
    def _mean_layout(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``B`` with both outputs side by side, ``(E, 2d+1, 2N)``, and ``alpha`` as a block
        column per output, ``(E, 2N, 2)``: the posterior mean in two plain batched products
        (no broadcast over the outputs, whose expansion costs more than the product itself
        at the rollout's few rows per entry)."""
        E, _, w, N = self.B.shape
        B2 = self.B.transpose(1, 2).reshape(E, w, 2 * N)  # (E, 2d+1, 2N)
        A2 = self.alpha.new_zeros(E, 2 * N, 2)
        A2[:, :N, 0], A2[:, N:, 1] = self.alpha[:, 0, :, 0], self.alpha[:, 1, :, 0]
        return B2, A2

    @cached_property
    def _numpy(self) -> tuple[np.ndarray, ...]:
        """``shift``, ``inv_scale`` and :attr:`_mean_layout` as numpy views (CPU only)."""
        return tuple(as_numpy(t) for t in (self.shift, self.inv_scale, *self._mean_layout))

    def mean(self, X, ones=None):
        """Posterior mean at ``X (E, m, d)``: ``(E, m, 2)`` (``O(N d)`` per point).

        The same kernel as :meth:`kernel`, laid out ``(E, m, 2N)`` (:attr:`_mean_layout`).
        ``X`` a tensor, or a numpy array on a CPU bank (the result is then numpy: the
        rollout's small-batch path, :mod:`bayes_casnsc.arrays`).
        """
        B2, A2 = self._mean_layout if namespace(X) is torch else self._numpy[2:]
        z = self._kernel_inputs(X, ones) @ B2  # (E, m, 2N)
        return exp_clamped_(z, _CLAMP) @ A2  # (E, m, 2)

    def predict(self, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and latent variance at ``X : (E, m, d)`` (entry ``e`` under its GP).

        Returns ``mean (E, m, 2)`` and ``var (E, m, 2)``; the variance costs ``O(N^2)``
        per point (``O(N r)`` with a fast cache), as one matrix product per entry:
        ``sigma_f^2 - |C_1^T k|^2`` (exact: ``C_1 = L^{-T}``; LOVE: ``R``) or
        ``sigma_f^2 - c |k|^2 + |W^T k|^2`` (deflated eigendecomposition).
        """
        k = self.kernel(X)  # (E, 2, m, N)
        out = self._times_C(k)  # (E, 2, m, w+1)
        mean = out[..., 0]
        # vector_norm: one pass without the (E, 2, m, w) temporary of square()
        q = torch.linalg.vector_norm(out[..., 1:], dim=-1).square_()
        if self.deflation is None:
            var = self.outputscale[:, :, None] - q
        else:
            kk = torch.linalg.vector_norm(k, dim=-1).square_()
            var = self.outputscale[:, :, None] - self.deflation[:, :, None] * kk + q
        return mean.transpose(1, 2), var.clamp_min_(1e-12).transpose(1, 2)

    def log_likelihood(self, X: torch.Tensor, U: torch.Tensor, mask: torch.Tensor,
                       return_var: bool = False
                       ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Per-sample terms of Habibi et al. eq. 3, zero where ``mask`` is false.

        ``X (E, m, d)``, ``U (E, m, 2)``, ``mask (E, m)``; returns ``(E, m)``:
        ``log N(u_x; mu_x, s_x^2 + noise_x) + log N(u_y; mu_y, s_y^2 + noise_y)``, and with
        ``return_var`` also the latent variances ``(E, m, 2)`` of :meth:`predict`.
        """
        mean, var = self.predict(X)
        ll = velocity_log_likelihood(U, mean, var, self.noise[:, None, :]) * mask
        return (ll, var) if return_var else ll

    def rows_per_chunk(self, points_per_entry: int, memory_mb: float) -> int:
        """Entries per chunk so that one variance product (the ``(e, 2, m, N)`` kernel and
        the ``(e, 2, m, w)`` product, ``w = C.shape[-1]``) fits ``memory_mb``."""
        w, N = self.C.shape[-1], self.C.shape[-2]
        per = 2 * points_per_entry * max(3 * w, 2 * N + w) * self.C.element_size()
        return max(1, int(memory_mb * 2**20 // max(per, 1)))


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
    order = np.argsort(gp_of_row, kind="stable")  # rows grouped by GP, in row order
    n_entries = -(-counts // c)  # (G_used,) entries of each GP
    entry_gp = np.repeat(used, n_entries)
    slot = np.full((int(n_entries.sum()), c), -1, dtype=np.int64)
    # the k-th row of a GP (in sorted order) goes to that GP's entry k // c, slot k % c
    rank = np.arange(M) - np.repeat(np.cumsum(counts) - counts, counts)  # (M,)
    first = np.repeat(np.cumsum(n_entries) - n_entries, counts)  # (M,) the GP's first entry
    slot[first + rank // c, rank % c] = order
    return entry_gp, slot  # int64: gp_of_row's dtype
