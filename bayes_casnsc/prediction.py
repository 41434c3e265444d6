"""Predictions: candidate future trajectories with positional uncertainty and weights.

:class:`PredictionSet` holds one pedestrian's set (numpy); :class:`BatchPrediction` the
padded sets of a batch (torch), as returned by :meth:`CASNSC.predict_batch`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

__all__ = ["PredictionSet", "BatchPrediction"]


@dataclass(frozen=True, eq=False)
class PredictionSet:
    """A set of ``J`` candidate futures for one pedestrian.

    Attributes
    ----------
    paths : (J, H, 2) positions at ``t_now + t`` (metres)
    std : (J, H) isotropic positional standard deviation (metres)
    weights : (J,) nonnegative, summing to 1
    atoms : (J,) int, the next atom of each candidate (``-1`` when not atom-based, ``-2``
        keep going, ``-3`` wait, ``-4`` / ``-5`` turn left / right:
        :data:`~bayes_casnsc.behaviours.BEHAVIOUR_ATOMS`)
    t : (H,) seconds after ``t_now``
    t_now : float
    p0 : (2,) last observed position
    method : str
    source_atom : int, the most likely current atom ``k_hat`` (``-1`` when not atom-based)
    source_posterior : (K,) posterior over the current atom, or None
    log_likelihoods : (J,) GP log likelihood of the observed track per candidate, or None
    novelty : float or None, the best source log likelihood per observed sample
        (:mod:`~bayes_casnsc.casnsc.novelty`)
    support : float or None, how close the observation ends to the best-supported
        pattern's data, in ``[-1, 0]`` (``0``: on it)
    novel : bool or None, ``novelty`` or ``support`` below the model's thresholds fitted on
        training data: the observation is unlike the training data (out of distribution)
    info : dict
    """

    paths: np.ndarray
    std: np.ndarray
    weights: np.ndarray
    atoms: np.ndarray
    t: np.ndarray
    t_now: float
    p0: np.ndarray
    method: str = ""
    source_atom: int = -1
    source_posterior: np.ndarray | None = None
    log_likelihoods: np.ndarray | None = None
    novelty: float | None = None
    support: float | None = None
    novel: bool | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        paths = np.asarray(self.paths, dtype=np.float64)
        J, H = paths.shape[:2]
        if paths.ndim != 3 or paths.shape[2] != 2:
            raise ValueError(f"paths must be (J, H, 2), got {paths.shape}")
        std = np.asarray(self.std, dtype=np.float64)
        w = np.asarray(self.weights, dtype=np.float64)
        if std.shape != (J, H) or w.shape != (J,):
            raise ValueError(f"std must be {(J, H)} and weights {(J,)}; got {std.shape}, {w.shape}")
        if not (np.all(np.isfinite(paths)) and np.all(np.isfinite(std)) and np.all(np.isfinite(w))):
            raise ValueError("prediction contains NaN or inf")
        if np.any(w < 0) or not np.isclose(w.sum(), 1.0, atol=1e-6):
            raise ValueError(f"weights must be nonnegative and sum to 1, got {w}")
        object.__setattr__(self, "paths", paths)
        object.__setattr__(self, "std", std)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "atoms", np.asarray(self.atoms, dtype=np.int64))
        object.__setattr__(self, "t", np.asarray(self.t, dtype=np.float64))
        object.__setattr__(self, "p0", np.asarray(self.p0, dtype=np.float64))

    @property
    def n_candidates(self) -> int:
        return int(self.paths.shape[0])

    @property
    def best(self) -> int:
        """Index of the most likely candidate."""
        return int(np.argmax(self.weights))

    def to_dict(self) -> dict:
        return {
            "method": self.method, "t_now": self.t_now, "p0": self.p0.tolist(),
            "t": self.t.tolist(), "paths": self.paths.tolist(), "std": self.std.tolist(),
            "weights": self.weights.tolist(), "atoms": self.atoms.tolist(),
            "source_atom": self.source_atom,
            **({} if self.novel is None else {"novelty": self.novelty, "support": self.support,
                                              "novel": self.novel}),
        }


@dataclass(frozen=True, eq=False)
class BatchPrediction:
    """Padded predictions of ``P`` pedestrians with at most ``J`` candidates each.

    Attributes
    ----------
    paths : (P, J, H, 2) tensor, metres
    std : (P, J, H) tensor, positional std (metres)
    weights : (P, J) tensor, zero for padding, each row summing to 1
    mask : (P, J) bool tensor, real candidates
    atoms : (P, J) long tensor, next atom of each candidate (``-1`` padding, ``-2`` keep going,
        ``-3`` wait)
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
    novelty : (P,) tensor or None, best source log likelihood per observed sample
    support : (P,) tensor or None, support of the observation's end by the patterns' data
    novel : (P,) bool tensor or None, ``novelty`` or ``support`` below the model's thresholds
    pace_change : (P,) tensor or None, m/s, ``|mean speed - chord speed|`` of each observation
        (what ``speed_spread="observed"`` reads)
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
    novelty: torch.Tensor | None = None
    support: torch.Tensor | None = None
    novel: torch.Tensor | None = None
    pace_change: torch.Tensor | None = None

    def __len__(self) -> int:
        return int(self.paths.shape[0])

    def prediction_set(self, i: int, method: str) -> PredictionSet:
        """Pedestrian ``i``'s candidates as a :class:`PredictionSet` (padding dropped,
        weights renormalised in float64, ``source_posterior = softmax(source ll)``)."""
        m = self.mask[i].cpu().numpy()
        ll_src = self.source_log_likelihoods[i].cpu().double().numpy()
        post = np.exp(ll_src - ll_src.max())
        post /= post.sum()
        w = self.weights[i].cpu().double().numpy()[m]
        return PredictionSet(
            paths=self.paths[i].cpu().double().numpy()[m],
            std=self.std[i].cpu().double().numpy()[m], weights=w / w.sum(),
            atoms=self.atoms[i].cpu().numpy()[m], t=self.t.cpu().double().numpy(),
            t_now=float(self.t_now[i]), p0=self.p0[i].cpu().double().numpy(), method=method,
            source_atom=int(self.source_atom[i]), source_posterior=post,
            log_likelihoods=self.log_likelihoods[i].cpu().double().numpy()[m],
            novelty=None if self.novelty is None else float(self.novelty[i]),
            support=None if self.support is None else float(self.support[i]),
            novel=None if self.novel is None else bool(self.novel[i]),
        )
