"""The prediction set: candidate future trajectories with positional uncertainty and weights."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["PredictionSet"]


@dataclass(frozen=True, eq=False)
class PredictionSet:
    """A set of ``J`` candidate futures for one pedestrian.

    Attributes
    ----------
    paths : (J, H, 2) positions at ``t_now + t`` (metres)
    std : (J, H) isotropic positional standard deviation (metres)
    weights : (J,) nonnegative, summing to 1
    atoms : (J,) int, the next atom of each candidate (``-1`` when not atom-based)
    t : (H,) seconds after ``t_now``
    t_now : float
    p0 : (2,) last observed position
    method : str
    source_atom : int, the most likely current atom ``k_hat`` (``-1`` when not atom-based)
    source_posterior : (K,) posterior over the current atom, or None
    log_likelihoods : (J,) GP log likelihood of the observed track per candidate, or None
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
        }
