r"""The Pyro model of context-dependent next-atom probabilities, and its support layout.

ASNSC/CASNSC weight the candidates ``j`` of a source atom ``k`` by the transition counts
``T[k, j]`` (``ends[k]`` for "stay on ``k``"). Here the next atom is a categorical whose
logits depend on context features ``phi(c)`` at the transition (the signal states of the
nearest corner's crosswalks, the distances to its curbs).

For a source atom ``k`` with support ``S_k = (j_1, ..., j_{J_k})`` (the predictor's
candidates, including ``k`` itself for "stay"), ``n_kj`` the number of rows ``k -> j`` and
``H_k`` a ``(J_k, J_k - 1)`` orthonormal basis of the vectors summing to zero:

.. math::

    \zeta_k &\sim N(0, I_{J_k - 1}), &\qquad
        b_{k\cdot} &= \log(n_{k\cdot} + a) + \sigma_b H_k \zeta_k \\
    \tau_f &\sim \mathrm{HalfNormal}(\tau),\ f = 1..p
        &\qquad &(\text{pooling off: } \tau_f = \tau) \\
    z_{k\cdot f} &\sim N(0, I_{J_k - 1}), &\qquad w_{k\cdot f} &= \tau_f H_k z_{k\cdot f} \\
    \eta_{kj}(c) &= b_{kj} + w_{kj} \cdot \phi(c), &\qquad j &\in S_k \\
    j_n \mid k_n, c_n &\sim \mathrm{Categorical}\big(\mathrm{softmax}_{j \in S_{k_n}}
        \eta_{k_n j}(c_n)\big)

This is the model ``b_kj ~ N(log(n_kj + a), sigma_b)``, ``w_kj ~ N(0, tau_f)`` independently,
with the one direction per source (and per feature) that the softmax ignores, adding the same
constant to all of a source's logits, integrated out: the priors are isotropic, so that
direction is a priori independent of the others and the likelihood does not see it. It leaves
the predictive unchanged, removes the unidentified ridge (which helps both NUTS and the
mean-field guide), and makes ``w_k.f`` sum to zero over ``j``: a weight reads "log-odds
against the average candidate of this source".

``a`` is the smoothing pseudo-count (``pseudo_count``) and ``sigma_b`` the scale of the bias
around the log smoothed counts, so that ``w = 0`` and ``sigma_b -> 0`` give back the smoothed
count model ``p(j | k) = (n_kj + a) / sum_j' (n_kj' + a)``. The prior location uses the data
(an empirical-Bayes centring); at ``w = 0`` it is the likelihood's own maximum, so it tightens
``b`` rather than moving it.

Pooling (``pooling=True``): one scale ``tau_f`` per feature, shared by all pairs ``(k, j)``.
Few transitions inform each weight, too few to learn a scale per pair or per source. A
per-feature scale lets the well-observed sources decide how large the effect of each feature
is and shrinks the rest accordingly (ARD-like partial pooling); a feature that mostly
duplicates another (complementary signal phases) gets the smaller scale. Everything is
non-centred (``w = tau H z``, ``b = mu + sigma_b H zeta``) against the funnel of the
hierarchical scale. Sources with a single candidate contribute nothing and have no parameters.

Vectorised (:class:`SupportLayout`): the ``M = sum_{k: J_k >= 2} J_k`` support pairs are
flattened, gathered into a padded ``(K_s, J_max)`` logit table (``-inf`` off the support) and
one plate runs over the ``N`` rows; ``D = M - K_s`` latent contrasts per feature.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pyro
import pyro.distributions as dist
import torch

__all__ = ["DTYPE", "SupportLayout", "build_layout", "ModelArgs", "model_args", "pyro_model",
           "latent_priors", "data_logits", "log_joint", "contrast_basis", "masked_logits",
           "pair_draws", "source_proba"]

DTYPE = torch.float64


def contrast_basis(J: int) -> np.ndarray:
    """Orthonormal basis ``(J, J - 1)`` of the vectors that sum to zero."""
    Q, _ = np.linalg.qr(np.c_[np.ones(J), np.eye(J)[:, :J - 1]])
    return Q[:, 1:] * np.sign(Q[0, 0])


@dataclass(frozen=True, eq=False)
class SupportLayout:
    """The supports flattened for the vectorised model.

    Attributes
    ----------
    support : dict k -> tuple ``S_k``, every source (single candidates included)
    multi : tuple of the ``K_s`` sources with ``J_k >= 2``, increasing
    pairs : tuple of the ``M`` pairs ``(k, j)`` of those sources, source by source
    offset : dict k -> index of ``(k, S_k[0])`` in ``pairs`` (sources in ``multi``)
    row : dict k -> row of ``k`` in ``table`` (sources in ``multi``)
    table : (max(K_s, 1), J_max) long tensor, the pair index of each support slot (``M`` off
        the support)
    mask : (max(K_s, 1), J_max) bool tensor, the support slots
    b0 : (M,) float64 tensor, ``log(n_kj + a)``
    H : (M, D) float64 tensor, block-diagonal orthonormal contrast bases, ``D = M - K_s``
    """

    support: Mapping[int, tuple[int, ...]]
    multi: tuple[int, ...]
    pairs: tuple[tuple[int, int], ...]
    offset: Mapping[int, int]
    row: Mapping[int, int]
    table: torch.Tensor
    mask: torch.Tensor
    b0: torch.Tensor
    H: torch.Tensor

    @property
    def n_pairs(self) -> int:
        return len(self.pairs)


def build_layout(support: Mapping[int, tuple[int, ...]], counts: Mapping[int, np.ndarray],
                 pseudo_count: float) -> SupportLayout:
    """The :class:`SupportLayout` of ``support`` with the counts ``n_kj`` (``counts[k]`` over
    ``S_k``) and the pseudo-count ``a``."""
    sup = {int(k): tuple(int(j) for j in js) for k, js in support.items()}
    multi = tuple(k for k in sorted(sup) if len(sup[k]) >= 2)
    pairs = tuple((k, j) for k in multi for j in sup[k])
    M = len(pairs)
    J_max = max([len(sup[k]) for k in multi], default=1)
    table = torch.full((max(len(multi), 1), J_max), M, dtype=torch.long)
    mask = torch.zeros(table.shape, dtype=torch.bool)
    H = torch.zeros(M, M - len(multi), dtype=DTYPE)
    offset, row, m, c = {}, {}, 0, 0
    for r, k in enumerate(multi):
        J = len(sup[k])
        offset[k], row[k] = m, r
        table[r, :J] = torch.arange(m, m + J)
        mask[r, :J] = True
        H[m:m + J, c:c + J - 1] = torch.from_numpy(contrast_basis(J))
        m += J
        c += J - 1
    b0 = torch.tensor(np.concatenate([np.log(counts[k] + pseudo_count) for k in multi])
                      if multi else np.zeros(0), dtype=DTYPE)
    return SupportLayout(support=sup, multi=multi, pairs=pairs, offset=offset, row=row,
                         table=table, mask=mask, b0=b0, H=H)


class ModelArgs(NamedTuple):
    """The positional arguments of :func:`pyro_model` (``pyro_model(*args)``)."""

    rows: torch.Tensor
    y: torch.Tensor
    phi: torch.Tensor
    table: torch.Tensor
    mask: torch.Tensor
    b0: torch.Tensor
    H: torch.Tensor
    sigma_b: float
    tau: float
    pooling: bool


def model_args(layout: SupportLayout, source: np.ndarray, pos: np.ndarray, phi: np.ndarray,
               sigma_b: float, tau: float, pooling: bool) -> ModelArgs:
    """The model's arguments for rows ``(source, pos, phi)`` inside the support (``pos`` the
    target's position in ``S_k``); rows of single-candidate sources are left out."""
    use = np.isin(source, layout.multi)
    rows = torch.tensor([layout.row[k] for k in source[use].tolist()], dtype=torch.long)
    return ModelArgs(rows=rows, y=torch.from_numpy(pos[use]),
                     phi=torch.from_numpy(phi[use]).to(DTYPE), table=layout.table,
                     mask=layout.mask, b0=layout.b0, H=layout.H, sigma_b=float(sigma_b),
                     tau=float(tau), pooling=pooling)


def latent_priors(D: int, p: int, tau: float, pooling: bool) -> dict[str, dist.Distribution]:
    """The priors of the latent sites in the model's order: ``zeta (D,)``, ``tau_f (p,)``
    (pooling only) and ``z (D, p)``."""
    out = {"zeta": dist.Normal(torch.zeros(D, dtype=DTYPE), 1.0).to_event(1)}
    if pooling:
        out["tau_f"] = dist.HalfNormal(torch.full((p,), tau, dtype=DTYPE)).to_event(1)
    out["z"] = dist.Normal(torch.zeros(D, p, dtype=DTYPE), 1.0).to_event(2)
    return out


def data_logits(latent: Mapping[str, torch.Tensor], phi: torch.Tensor, idx: torch.Tensor,
                mask: torch.Tensor, b0: torch.Tensor, H: torch.Tensor, sigma_b: float,
                tau: float) -> torch.Tensor:
    """The rows' masked logits ``(N, J_max)`` at the latent values ``latent`` (``zeta``,
    ``z`` and, with pooling, ``tau_f``): ``b = b0 + sigma_b H zeta``, ``w = tau_f H z``.

    phi : (N, p); idx, mask : (N, J_max) the support slots of each row's source
    (``table[rows]``, ``mask[rows]``)
    """
    tau_f = latent.get("tau_f")
    if tau_f is None:
        tau_f = torch.full((phi.shape[1],), tau, dtype=DTYPE)
    b = b0 + sigma_b * (H @ latent["zeta"])  # (M,)
    w = (H @ latent["z"]) * tau_f  # (M, p)
    return masked_logits(b, w, phi, idx, mask)


def log_joint(latent: Mapping[str, torch.Tensor], priors: Mapping[str, dist.Distribution],
              args: ModelArgs, idx: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``log p(latent, y)`` of :func:`pyro_model` (a scalar): the ``priors`` of
    :func:`latent_priors` and the categorical likelihood of the rows, with ``idx, mask =
    table[rows], mask[rows]`` (both computed once by the caller)."""
    lp = sum(prior.log_prob(latent[name]) for name, prior in priors.items())
    logits = data_logits(latent, args.phi, idx, mask, args.b0, args.H, args.sigma_b, args.tau)
    return lp + torch.distributions.Categorical(logits=logits, validate_args=False
                                                ).log_prob(args.y).sum()


def pyro_model(rows: torch.Tensor, y: torch.Tensor, phi: torch.Tensor, table: torch.Tensor,
               mask: torch.Tensor, b0: torch.Tensor, H: torch.Tensor, sigma_b: float, tau: float,
               pooling: bool) -> None:
    """Pyro model (sample sites ``zeta``, ``tau_f`` with pooling, ``z`` and observed ``y``).

    rows : (N,) long, row of each datum's source in ``table``
    y : (N,) long, position of the target in its source's support
    phi : (N, p)
    table : (K_s, J_max) long, support pair index (``M`` off the support)
    mask : (K_s, J_max) bool, the support
    b0 : (M,), ``log(n_kj + a)``
    H : (M, D), block-diagonal orthonormal contrast bases, ``D = M - K_s``
    sigma_b, tau : prior scales; pooling : bool, sample ``tau_f`` (else ``tau_f = tau``)
    """
    latent = {name: pyro.sample(name, prior) for name, prior
              in latent_priors(H.shape[1], phi.shape[1], tau, pooling).items()}
    with pyro.plate("data", rows.shape[0]):
        logits = data_logits(latent, phi, table[rows], mask[rows], b0, H, sigma_b, tau)
        pyro.sample("y", dist.Categorical(logits=logits), obs=y)


def masked_logits(b: torch.Tensor, w: torch.Tensor, phi: torch.Tensor, idx: torch.Tensor,
                  mask: torch.Tensor) -> torch.Tensor:
    """Masked logits ``(..., n, J)`` for pair indices ``idx (n, J)`` (``M`` = padding).

    b : (..., M), w : (..., M, p), phi : (n, p), mask : (n, J)
    """
    pad_b = torch.cat([b, torch.zeros_like(b[..., :1])], -1)  # (..., M+1)
    pad_w = torch.cat([w, torch.zeros_like(w[..., :1, :])], -2)  # (..., M+1, p)
    eta = pad_b[..., idx] + (pad_w[..., idx, :] * phi[:, None, :]).sum(-1)  # (..., n, J)
    return eta.masked_fill(~mask, -math.inf)


def pair_draws(samples: Mapping[str, torch.Tensor], layout: SupportLayout, sigma_b: float,
               tau: float, p: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """Posterior draws of the pairs' parameters from draws of the latent sites.

    Parameters
    ----------
    samples : dict with ``zeta`` (S, D), ``z`` (S, D, p) and, with pooling, ``tau_f`` (S, p)
    layout : SupportLayout
    sigma_b, tau : prior scales (``tau`` is ``tau_f`` without pooling)
    p : int, number of features

    Returns
    -------
    b : (S, M) tensor; w : (S, M, p) tensor; tau_f : (S, p) tensor, or None without pooling
    """
    tau_f = samples.get("tau_f")
    if tau_f is None:
        tau_s = torch.full((samples["z"].shape[0], p), float(tau), dtype=DTYPE)
    else:
        tau_s = tau_f.reshape(-1, p).to(DTYPE)
    S = samples["z"].shape[0]
    D = layout.H.shape[1]
    b = (layout.b0 + (sigma_b * samples["zeta"].reshape(S, D)) @ layout.H.T).detach()
    w = (torch.einsum("md,sdp->smp", layout.H, samples["z"].reshape(S, D, p))
         * tau_s[:, None, :]).detach()
    return b, w, (tau_s.detach() if tau_f is not None else None)


def source_proba(b: torch.Tensor, w: torch.Tensor, phi: np.ndarray) -> np.ndarray:
    """Draws of ``softmax_j(b_j + w_j . phi)``: ``(S, m, J)`` for one source's biases
    ``b (S, J)``, weights ``w (S, J, p)`` and contexts ``phi (m, p)``."""
    eta = b[:, None, :] + torch.einsum("sjp,mp->smj", w, torch.from_numpy(phi))
    return torch.softmax(eta, -1).numpy()
