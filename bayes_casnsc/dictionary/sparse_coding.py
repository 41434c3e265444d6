"""Augmented semi-nonnegative sparse coding (ASNSC) dictionary learning in torch.

Solves (Chen, Liu & How, "Augmented dictionary learning for motion prediction", ICRA 2016,
eq. 1; Habibi et al., eq. 1)

.. math::

    \\min_{D, S} \\; \\lVert Z - S D \\rVert_F^2 + \\lambda \\sum_i \\lVert s_i \\rVert_1
    \\quad \\text{s.t. } S \\ge 0, \\; d_k \\in Q,

with trajectories as rows ``Z : (n, p)``, codes ``S : (n, K)`` and atoms ``D : (K, p)``. The
feasible set ``Q`` keeps the activeness block of each atom nonnegative and bounds the atom's
norm, ``|d_k| <= 1``; the velocity blocks may be negative ("semi-nonnegative").

The solver alternates
1. an ``S``-step: nonnegative lasso by FISTA (Beck & Teboulle 2009), step ``1 / L`` with
   ``L = 2 sigma_max(D D^T)``, prox ``max(0, s - lambda / L)``;
2. a ``D``-step: projected FISTA on ``D`` with step ``1 / (2 sigma_max(S^T S))`` and the
   projection onto ``Q`` (clamp the activeness block at 0, then scale to norm <= 1;
   this composition is the exact Euclidean projection because the clamp preserves the
   direction constraints' cone and the ball is centred at 0);
and stops when the relative change of the objective falls below ``tol``.

Initialisation is deterministic given ``seed``: k-means++ seeding over the (normalised)
candidate vectors picks ``K`` of them; each, scaled to unit norm, is an atom. The candidates
are the rows of ``Z`` by default; the predictor passes encodings of track pieces instead.
Whole trajectories as seeds lead to whole-route atoms (the L1 term makes one atom per route
cheaper than two or three parts when ``K`` allows it), which leaves no transitions to learn;
pieces start the alternation among parts, which it then refines.

Choosing ``K``: the estimator's default is 24 atoms at 2 m cells;
``experiments/dictionary_scan.py`` scans ``K`` and ``lambda`` on the synthetic intersection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..exceptions import NotFittedError

__all__ = ["DictionaryConfig", "SparseDictionary", "nonnegative_lasso"]


@dataclass(frozen=True)
class DictionaryConfig:
    """Hyper-parameters of ASNSC dictionary learning.

    Attributes
    ----------
    n_atoms : int, K
    lam : float, the L1 weight lambda
    max_iter : int, outer alternations
    tol : float, relative objective change that stops the alternation
    inner_iter_s, inner_iter_d : int, FISTA iterations per S- and D-step
    seed : int, for the k-means++ initialisation
    """

    n_atoms: int = 24
    lam: float = 0.1
    max_iter: int = 150
    tol: float = 1e-5
    inner_iter_s: int = 60
    inner_iter_d: int = 20
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.n_atoms, (int, np.integer)) or self.n_atoms < 1:
            raise ValueError(f"n_atoms must be a positive integer, got {self.n_atoms!r}")
        if not (np.isfinite(self.lam) and self.lam >= 0):
            raise ValueError(f"lam must be a nonnegative number, got {self.lam!r}")
        if self.max_iter < 1 or self.inner_iter_s < 1 or self.inner_iter_d < 1:
            raise ValueError("iteration counts must be positive")


_TINY = 1e-150


def _flush(x: torch.Tensor) -> torch.Tensor:
    """Zero entries below ``1e-150`` in magnitude, in place.

    Entries that decay geometrically towards zero under the iterations otherwise become
    subnormal floats, which slow CPU arithmetic by orders of magnitude. This avoids ``torch.set_flush_denormal``, a global
    setting.
    """
    return x.masked_fill_(x.abs() < _TINY, 0.0)


def _spectral_norm_sq(A: torch.Tensor) -> torch.Tensor:
    """Largest eigenvalue of the PSD matrix ``A`` (K, K)."""
    return torch.linalg.eigvalsh(A)[-1].clamp_min(1e-12)


def nonnegative_lasso(
    Z: torch.Tensor, D: torch.Tensor, lam: float, n_iter: int = 100,
    S0: torch.Tensor | None = None,
) -> torch.Tensor:
    """Nonnegative lasso codes ``S : (n, K)`` for ``Z : (n, p)`` and atoms ``D : (K, p)``.

    ``min_S |Z - S D|_F^2 + lam * sum(S)`` s.t. ``S >= 0``, by FISTA, batched over rows.
    """
    G = D @ D.T  # (K, K)
    ZD = Z @ D.T  # (n, K)
    L = 2.0 * _spectral_norm_sq(G)
    S = torch.zeros_like(ZD) if S0 is None else S0.clone()
    Y, t = S.clone(), 1.0
    for _ in range(n_iter):
        grad = 2.0 * (Y @ G - ZD)
        S_new = _flush(torch.clamp(Y - (grad + lam) / L, min=0.0))
        t_new = 0.5 * (1.0 + (1.0 + 4.0 * t * t) ** 0.5)
        Y = _flush(S_new + ((t - 1.0) / t_new) * (S_new - S))
        S, t = S_new, t_new
    return S


def _project_atoms(D: torch.Tensor, act_slice: slice) -> torch.Tensor:
    D = D.clone()
    D[:, act_slice] = D[:, act_slice].clamp_min(0.0)
    norms = D.norm(dim=1, keepdim=True).clamp_min(1.0)
    return D / norms


class SparseDictionary:
    """ASNSC dictionary learner (estimator API).

    Parameters
    ----------
    config : DictionaryConfig
    activeness_slice : slice, optional
        Columns of the activeness block (default: the last third of the columns).

    Attributes (after :meth:`fit`)
    ------------------------------
    atoms_ : (K, p) tensor
    codes_ : (n, K) tensor
    objective_ : list of float, per outer iteration
    n_iter_ : int
    converged_ : bool
    """

    def __init__(self, config: DictionaryConfig = DictionaryConfig(), activeness_slice=None):
        self.config = config
        self.activeness_slice = activeness_slice

    # ------------------------------------------------------------------
    def _act_slice(self, p: int) -> slice:
        if self.activeness_slice is not None:
            return self.activeness_slice
        if p % 3 != 0:
            raise ValueError(f"cannot infer the activeness block: p={p} is not a multiple of 3")
        return slice(2 * p // 3, p)

    def _init_atoms(self, Z: torch.Tensor) -> torch.Tensor:
        """k-means++ seeding over the rows of ``Z`` (or of the candidate matrix given to fit)."""
        K = self.config.n_atoms
        n = Z.shape[0]
        if n < K:
            raise ValueError(f"need at least n_atoms={K} initial candidates, got {n}")
        rng = np.random.default_rng(self.config.seed)
        Zn = Z / Z.norm(dim=1, keepdim=True).clamp_min(1e-12)  # (n, p)
        Zn_np = Zn.numpy()
        first = int(rng.integers(n))
        chosen = [first]
        d2 = ((Zn_np - Zn_np[first]) ** 2).sum(1)
        while len(chosen) < K:
            if d2.sum() <= 1e-12:  # fewer distinct rows than K: reuse with a seeded jitter
                chosen.append(int(rng.integers(n)))
                continue
            nxt = int(rng.choice(n, p=d2 / d2.sum()))
            chosen.append(nxt)
            d2 = np.minimum(d2, ((Zn_np - Zn_np[nxt]) ** 2).sum(1))
        D = Zn[chosen].clone()
        # break exact duplicates deterministically
        gen = torch.Generator().manual_seed(self.config.seed)
        D = D + 1e-3 * torch.randn(D.shape, generator=gen, dtype=D.dtype)
        return _project_atoms(D, self._act_slice(Z.shape[1]))

    def objective(self, Z: torch.Tensor, D: torch.Tensor, S: torch.Tensor) -> float:
        """``|Z - S D|_F^2 + lambda * |S|_1``."""
        return float(((Z - S @ D) ** 2).sum() + self.config.lam * S.sum())

    def fit(self, Z: torch.Tensor, init_candidates: torch.Tensor | None = None) -> SparseDictionary:
        """Learn atoms and codes for ``Z : (n, p)`` (float64 recommended).

        ``init_candidates : (m, p)``, optional: rows to seed the atoms from by k-means++
        instead of the rows of ``Z`` (the predictor passes encodings of track *pieces*, which
        starts the alternation in the parts-based regime; see :class:`~bayes_casnsc.CASNSC`).
        """
        if not isinstance(Z, torch.Tensor):
            raise TypeError(f"Z must be a torch.Tensor, got {type(Z).__name__}")
        if Z.ndim != 2 or Z.shape[0] == 0:
            raise ValueError(f"Z must be a non-empty (n, p) matrix, got shape {tuple(Z.shape)}")
        if not torch.isfinite(Z).all():
            raise ValueError("Z contains NaN or inf")
        cfg = self.config
        if Z.shape[0] < cfg.n_atoms:
            raise ValueError(
                f"n_atoms={cfg.n_atoms} exceeds the number of training trajectories {Z.shape[0]}"
            )
        Z = Z.double()
        act = self._act_slice(Z.shape[1])
        D = self._init_atoms(Z if init_candidates is None else init_candidates.double())
        S = nonnegative_lasso(Z, D, cfg.lam, cfg.inner_iter_s)
        obj = [self.objective(Z, D, S)]
        converged = False
        it = 0
        for it in range(1, cfg.max_iter + 1):  # noqa: B007 (it is reported after the loop)
            # D-step: projected FISTA
            SS = S.T @ S  # (K, K)
            SZ = S.T @ Z  # (K, p)
            L = 2.0 * _spectral_norm_sq(SS)
            Y, Dk, t = D.clone(), D, 1.0
            for _ in range(cfg.inner_iter_d):
                grad = 2.0 * (SS @ Y - SZ)
                D_new = _flush(_project_atoms(Y - grad / L, act))
                t_new = 0.5 * (1.0 + (1.0 + 4.0 * t * t) ** 0.5)
                Y = _flush(D_new + ((t - 1.0) / t_new) * (D_new - Dk))
                Dk, t = D_new, t_new
            D = Dk
            # S-step (warm start)
            S = nonnegative_lasso(Z, D, cfg.lam, cfg.inner_iter_s, S0=S)
            obj.append(self.objective(Z, D, S))
            if abs(obj[-2] - obj[-1]) <= cfg.tol * max(abs(obj[-2]), 1e-12):
                converged = True
                break
        self.atoms_ = D
        self.codes_ = S
        self.objective_ = obj
        self.n_iter_ = it
        self.converged_ = converged
        return self

    def transform(self, Z: torch.Tensor) -> torch.Tensor:
        """Codes ``(n, K)`` of new rows ``Z : (n, p)`` under the learned atoms."""
        if not hasattr(self, "atoms_"):
            raise NotFittedError("SparseDictionary is not fitted; call fit(Z) first")
        return nonnegative_lasso(Z.double(), self.atoms_, self.config.lam, 4 * self.config.inner_iter_s)

