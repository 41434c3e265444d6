"""What a CASNSC fit learns, as one value.

:class:`FittedState` holds every learned part of Algorithm 1 (grid, atoms, segmentation
counts, GP patterns, the transition prior, the behaviour categorical, the tempering, the
rollout rule, the speed spread, the novelty thresholds) and the figures of its model
selection. :class:`~.predictor.Predictor` predicts from a state and the observations;
:mod:`.persistence` writes and reads a state. A state is immutable: a different rollout rule
or tempering is a different argument to prediction (:class:`RolloutRule`), never a patched
copy. Its only mutable part is :class:`StateCache`, the GP banks built from it on demand
and the scene checks, which a state shares with any state derived from it by
:func:`dataclasses.replace`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ..dictionary.grid import GridSpec
from .tempering import Tempering

__all__ = ["RolloutRule", "StateCache", "FittedState"]


@dataclass(frozen=True)
class RolloutRule:
    """The speed the pattern candidates are rolled out at and the speed error in their std.

    Attributes
    ----------
    speed : ``"mean"`` or ``"chord"`` (:data:`~bayes_casnsc.kinematics.ROLLOUT_SPEEDS`)
    spread : ``"none"``, ``"training"`` or ``"observed"``
        (:data:`~.rollout.SPEED_SPREADS`)
    """

    speed: str = "mean"
    spread: str = "none"

    @property
    def label(self) -> str:
        """``"speed/spread"``, the rule's key in the selection's tables."""
        return f"{self.speed}/{self.spread}"


class StateCache:
    """What prediction builds from a state and keeps: the GP banks (one per dtype, device,
    variance mode and rank) and the scene checks (one per scene object)."""

    def __init__(self) -> None:
        self.banks: dict = {}
        self.scene_checks: dict = {}

    def clear(self) -> None:
        self.banks.clear()
        self.scene_checks.clear()


@dataclass(frozen=True, eq=False)
class FittedState:
    """Everything :meth:`CASNSC.fit` learns.

    Attributes
    ----------
    grid : GridSpec
    atoms : (K, 3G) tensor; codes : (n, K) tensor
    labels : list of (T_i,) int arrays, the atom label of each training sample
    transitions : (K, K) int array, the transition counts T; ends : (K,) int array
    gps : dict ``(i, j) -> GPPosterior`` (``(k, k)`` the unitary patterns)
    prior : the transition prior component, fitted (:mod:`.priors`)
    prior_mean : ``"zero"`` or ``"constant_velocity"``, the GP patterns' prior mean
    rule : RolloutRule, the rollout rule fitted with (the parameters, or their choice)
    tempering : Tempering, ``beta`` and the std factor (and their grids' scores)
    speed_std : (H,) array or None, the training speed spread (``speed_spread="training"``)
    behaviour_model : BehaviourModel or None
    intent_calibration : IntentCalibration or None, the correction of the sets' intent
        probabilities fitted on held-out training windows (:mod:`.intent_calibration`)
    novelty : Novelty or None
    selection : SelectionResult or None, the figures of the held-out choice
        (:class:`~.selection.HeldOutSelector`)
    provenance : dict (:func:`~.provenance.model_provenance`)
    n_train_tracks : int; fit_time_s : float
    cache : StateCache, built on demand, never saved
    """

    grid: GridSpec
    atoms: torch.Tensor
    codes: torch.Tensor
    labels: list
    transitions: np.ndarray
    ends: np.ndarray
    gps: dict
    prior: Any
    prior_mean: str = "zero"
    rule: RolloutRule = RolloutRule()
    tempering: Tempering = Tempering()
    speed_std: np.ndarray | None = None
    behaviour_model: Any = None
    intent_calibration: Any = None
    novelty: Any = None
    selection: Any = None
    provenance: dict = field(default_factory=dict)
    n_train_tracks: int = 0
    fit_time_s: float = 0.0
    cache: StateCache = field(default_factory=StateCache, repr=False)

    @property
    def n_atoms(self) -> int:
        """K of the dictionary."""
        return int(self.atoms.shape[0])

    @property
    def heading_prior(self) -> bool:
        """Whether the GP patterns were fitted on residuals from the causal heading (the
        constant-velocity prior mean)."""
        return self.prior_mean == "constant_velocity"
