r"""The transition prior of a candidate row: the paper's counts or the Pyro model (B-CASNSC).

A candidate row ``(k, j)`` of a pedestrian (:mod:`.candidates`) is weighted by its GP
likelihood and a prior over the next atom ``j`` given the source ``k``:

* :class:`CountPrior` (Algorithm 1, line 12): ``log T[k, j]`` of the smoothed transition
  counts of the segmentation (:func:`~bayes_casnsc.transitions.counts.count_log_prior`),
  or 0 with ``count_prior=False``;
* :class:`BayesPrior`: ``log p(k | t') + log p(j | k, c)``, the posterior predictive of
  :class:`~bayes_casnsc.transitions.BayesianTransitionModel` at the context ``c`` read at the
  last observed position and ``t_now``
  (:func:`~bayes_casnsc.transitions.transition_context`).

Both have one small interface: ``fit(tracks, segmentation, scene, support)`` returns the
fitted component, ``row_log_prior(rows, obs, scene)`` the ``(M,)`` log prior of a batch's
rows. Each component also owns what depends on the choice between them: the estimator
parameters it reads (:attr:`parameters`; the others' are refused when set,
:func:`idle_parameters`) and the meaning of the estimator's ``"auto"`` values (the prior
means, rollout speeds, speed spreads and behaviours that ``fit`` chooses among). The
estimator builds one with :func:`make_prior` and never branches on which it is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from ..transitions import BayesianTransitionModel, TransitionModelConfig, transition_context
from .candidates import CandidateRows, bayes_row_log_prior, count_row_log_prior
from .fitting import fit_transition_model

__all__ = ["CountPrior", "BayesPrior", "make_prior", "idle_parameters", "TRANSITION_PRIORS"]

#: The rollout speeds and speed spreads ``"auto"`` chooses among with the Bayesian prior,
#: the paper's first.
BAYES_ROLLOUT_SPEEDS = ("mean", "chord")
BAYES_SPEED_SPREADS = ("none", "observed")


@dataclass(frozen=True)
class CountPrior:
    """The paper's prior: the smoothed transition counts of the segmentation.

    Attributes
    ----------
    use_counts : bool, multiply the GP likelihood by the counts (``count_prior``)
    transitions : (K, K) int array or None (unfitted); ends : (K,) int array or None
    """

    use_counts: bool = True
    transitions: np.ndarray | None = None
    ends: np.ndarray | None = None

    name: ClassVar[str] = "counts"
    #: the estimator parameters this prior reads
    parameters: ClassVar[tuple[str, ...]] = ("count_prior",)
    #: the meaning of the estimator's ``"auto"`` values: the paper's
    prior_means: ClassVar[tuple[str, ...]] = ("zero",)
    rollout_speeds: ClassVar[tuple[str, ...]] = ("mean",)
    speed_spreads: ClassVar[tuple[str, ...]] = ("none",)
    behaviours: ClassVar[tuple[str, ...]] = ()
    needs_scene: ClassVar[bool] = False
    #: whether ``fit`` tempers the GP likelihood on held-out tracks
    tempered: ClassVar[bool] = False
    #: the method-name prefix of the rows it gives
    method_prefix: ClassVar[str] = ""
    #: its fit's cost in model fits (:meth:`CASNSC.fit_cost`)
    fit_cost: ClassVar[float] = 0.0

    @property
    def model(self) -> None:
        """No transition model: the counts."""
        return None

    def fit(self, tracks: Any, segmentation: Any, scene: Any,
            support: Mapping[int, list[int]], shared: Any = None) -> CountPrior:
        """The counts of ``segmentation`` (``tracks``, ``scene``, ``support`` and ``shared``
        are read by the Bayesian prior only)."""
        return replace(self, transitions=segmentation.transitions, ends=segmentation.ends)

    def row_log_prior(self, rows: CandidateRows, obs: Any, scene: Any) -> np.ndarray:
        """``(M,)`` :func:`~.candidates.count_row_log_prior` of the rows."""
        return count_row_log_prior(rows, self.transitions, self.ends, self.use_counts)


@dataclass(frozen=True)
class BayesPrior:
    """B-CASNSC's prior: the Pyro transition model's posterior predictive.

    Attributes
    ----------
    features : tuple of context groups (``transition_features``)
    config : TransitionModelConfig or None (its defaults, seeded with ``seed``)
    seed : int
    temper : bool, ``fit`` tempers the GP likelihood on held-out tracks (``temper``)
    model : BayesianTransitionModel or None (unfitted)
    """

    features: tuple[str, ...] = ("signals",)
    config: TransitionModelConfig | None = None
    seed: int = 0
    temper: bool = True
    model: BayesianTransitionModel | None = None

    name: ClassVar[str] = "bayes"
    parameters: ClassVar[tuple[str, ...]] = ("transition_features", "transition_config",
                                             "temper")
    prior_means: ClassVar[tuple[str, ...]] = ("constant_velocity", "zero")
    rollout_speeds: ClassVar[tuple[str, ...]] = BAYES_ROLLOUT_SPEEDS
    speed_spreads: ClassVar[tuple[str, ...]] = BAYES_SPEED_SPREADS
    behaviours: ClassVar[tuple[str, ...]] = ("keep", "wait")
    needs_scene: ClassVar[bool] = True
    method_prefix: ClassVar[str] = "B-"
    fit_cost: ClassVar[float] = 1.0

    @property
    def tempered(self) -> bool:
        return bool(self.temper)

    def fit(self, tracks: Any, segmentation: Any, scene: Any,
            support: Mapping[int, list[int]], shared: BayesianTransitionModel | None = None
            ) -> BayesPrior:
        """The transition model on ``segmentation`` over the candidates ``support``
        (:func:`~.fitting.fit_transition_model`), or ``shared`` when it was fitted on the same
        segmentation over the same support (the inner models of one split share it: it
        reads neither the GP patterns' targets nor their prior mean)."""
        if shared is not None and shared.support_ == {k: tuple(v) for k, v in support.items()}:
            return replace(self, model=shared)
        return replace(self, model=fit_transition_model(
            tracks, segmentation, scene, support, self.features, self.config, self.seed))

    def row_log_prior(self, rows: CandidateRows, obs: Any, scene: Any) -> np.ndarray:
        """``(M,)`` :func:`~.candidates.bayes_row_log_prior` at each pedestrian's context."""
        phi, _ = transition_context(obs.xy[:, -1], obs.t_now, scene, self.features)
        return bayes_row_log_prior(rows, self.model, phi)


#: The components by the value of the estimator's ``transition_model``.
TRANSITION_PRIORS = {"counts": CountPrior, "bayes": BayesPrior}


def make_prior(params: Mapping[str, Any]) -> CountPrior | BayesPrior:
    """The unfitted component of the estimator parameters ``params`` (``transition_model``
    names it; it reads its own :attr:`parameters`)."""
    if params["transition_model"] == "bayes":
        return BayesPrior(tuple(params["transition_features"]), params["transition_config"],
                          int(params["seed"]), bool(params["temper"]))
    return CountPrior(bool(params["count_prior"]))


def idle_parameters(prior: CountPrior | BayesPrior) -> tuple[str, ...]:
    """The parameters of the other components: they have no effect with ``prior``."""
    return tuple(p for cls in TRANSITION_PRIORS.values() if not isinstance(prior, cls)
                 for p in cls.parameters)
