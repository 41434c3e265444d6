"""The fitted stages shared by a CASNSC fit and its held-out inner models.

:class:`StageFitter` holds the settings of the stages of :mod:`.fitting` (passed explicitly,
as the estimator's parameters) and fits them: :meth:`StageFitter.dictionary` (grid,
dictionary, segmentation) and :meth:`StageFitter.state` (the GP patterns with a prior mean,
the transition prior over their candidates, the training speed spread), which gives an
untempered :class:`~.state.FittedState` without behaviours or novelty. The estimator's fit
and every inner model of :class:`~.selection.HeldOutSelector` are these two calls, so the
rules of Algorithm 1's fit are written once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..features import get_feature_set
from ..scene.scene import Scene
from .candidates import candidate_support
from .fitting import DictionaryStage, fit_patterns, fit_speed_spread, learn_dictionary
from .predictor import PredictConfig, Predictor
from .state import FittedState, RolloutRule

__all__ = ["StageFitter"]


@dataclass(frozen=True)
class StageFitter:
    """The settings of the fit's stages.

    Attributes
    ----------
    dictionary_kw : dict, the keyword arguments of :func:`~.fitting.learn_dictionary`
    feature_set : str
    dt, obs_s, horizon_s, min_speed : float
    max_points, n_iter : int, the GP patterns' cap on training points and Adam steps
    prior : the unfitted transition prior component (:mod:`.priors`)
    """

    dictionary_kw: dict
    feature_set: str
    dt: float
    obs_s: float
    horizon_s: float
    min_speed: float
    max_points: int
    n_iter: int
    prior: Any

    def dictionary(self, tracks: Any, scene: Scene | None) -> DictionaryStage:
        """Grid, dictionary and segmentation (:func:`~.fitting.learn_dictionary`)."""
        return learn_dictionary(tracks, scene, **self.dictionary_kw)

    def state(self, stage: DictionaryStage, scene: Scene | None, prior_mean: str,
              rule: RolloutRule, *, shared: Any = None, progress: bool = False) -> FittedState:
        """The GP patterns of ``stage`` with ``prior_mean``, the transition prior over their
        candidates (``shared``: a transition model another prior mean fitted on the same
        stage, :meth:`~.priors.BayesPrior.fit`) and, with ``rule.spread == "training"``, the
        training speed spread: an untempered state without behaviours or novelty."""
        seg = stage.segmentation
        gps = fit_patterns(stage.tracks, scene, seg, get_feature_set(self.feature_set),
                           dt=self.dt, min_speed=self.min_speed, max_points=self.max_points,
                           n_iter=self.n_iter, heading_prior=prior_mean == "constant_velocity",
                           progress=progress)
        prior = self.prior.fit(stage.tracks, seg, scene,
                               candidate_support(seg.transitions, seg.ends, gps), shared)
        speed_std = (fit_speed_spread(stage.tracks, dt=self.dt, obs_s=self.obs_s,
                                      horizon_s=self.horizon_s)
                     if rule.spread == "training" else None)
        return FittedState(
            grid=stage.grid, atoms=stage.dictionary.atoms_, codes=stage.dictionary.codes_,
            labels=seg.labels, transitions=seg.transitions, ends=seg.ends, gps=gps,
            prior=prior, prior_mean=prior_mean, rule=rule, speed_std=speed_std,
            n_train_tracks=len(stage.tracks))

    def predictor(self, state: FittedState, merge_duplicates: float | None = None
                  ) -> Predictor:
        """A predictor of ``state`` with its own rollout rule."""
        return Predictor(state, PredictConfig(self.feature_set, self.dt, self.obs_s,
                                              self.horizon_s, self.min_speed, state.rule,
                                              merge_duplicates))


def compare_on_segmentation(state: FittedState, tracks: Any, scene: Scene, dt: float,
                            min_segment: int, feature_sets: Any = None, config: Any = None):
    """PSIS-LOO comparison of Bayesian transition models on the segmentation of ``state``
    (:func:`~bayes_casnsc.transitions.compare_feature_sets`; ``tracks`` must be the training
    tracks of the state, checked against its labels)."""
    from ..exceptions import ParameterError
    from ..transitions import compare_feature_sets
    from ..transitions.comparison import DEFAULT_FEATURE_SETS
    from ..validation import check_instance
    from .fitting import prepare_tracks

    check_instance("scene", scene, Scene)
    tracks = prepare_tracks(tracks, dt, min_segment)
    if len(tracks) != len(state.labels) or any(
            len(tr) != len(lab) for tr, lab in zip(tracks, state.labels)):
        raise ParameterError(f"pass the {len(state.labels)} tracks the model was fitted on "
                             f"(got {len(tracks)} usable tracks that do not match its "
                             "segmentation)")
    return compare_feature_sets(tracks, state.labels, scene,
                                candidate_support(state.transitions, state.ends, state.gps),
                                feature_sets or DEFAULT_FEATURE_SETS, config)
