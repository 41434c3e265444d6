"""The CASNSC estimator: Algorithm 1 of Habibi, Jaipuria & How as a scikit-learn estimator.

"Context-Aware Pedestrian Motion Prediction In Urban Intersections" (Algorithm 1), extending
Chen, Liu & How, "Augmented dictionary learning for motion prediction" (ICRA 2016).
``feature_set="asnsc"`` is ASNSC; the context feature sets give CASNSC-1/2/3; with
``transition_model="bayes"`` the count weights become the Pyro transition model (B-CASNSC).

``fit`` (lines 1-10) is a short pipeline over the stages: the dictionary
(:meth:`~.stages.StageFitter.dictionary`), the held-out selection of the prior mean, rollout
rule and tempering (:class:`~.selection.HeldOutSelector`), the GP patterns and the transition
prior (:meth:`~.stages.StageFitter.state`, the prior a component of :mod:`.priors`), the
behaviour categorical (labelled through :class:`~.heldout.HeldOutPatterns`), provenance and
novelty; the result is one :class:`~.state.FittedState`, ``state_``. ``predict_batch``
(lines 11-13) is :class:`~.predictor.Predictor` of that state.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..base import Estimator
from ..data.pooling import training_data
from ..data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, DEFAULT_OBS_S, Track
from ..features import get_feature_set
from ..patterns.bank import GPBank
from ..prediction import BatchPrediction, PredictionSet
from ..scene.scene import Scene
from .fitting import DictionaryStage
from .heldout import fit_behaviours
from .novelty import fit_model_novelty
from .params import BEHAVIOUR_CONTEXT, PRIOR_MEANS, FitPlan, check_fit_scene, check_params, fit_plan
from .persistence import load_model, save_model
from .predictor import PredictConfig, Predictor
from .provenance import model_provenance
from .selection import HeldOutSelector, SelectionResult, cv_results
from .stages import StageFitter, compare_on_segmentation
from .state import FittedState, RolloutRule

__all__ = ["CASNSC", "STATE_ATTRIBUTES", "PRIOR_MEANS", "BEHAVIOUR_CONTEXT"]

#: Row-name suffix of ASNSC with the constant-velocity prior mean and behaviours.
CV_SUFFIX = "-CV"

#: The fitted attributes read from ``state_`` (the attributes of the estimator before its
#: state was one value; read-only).
STATE_ATTRIBUTES = {
    "grid_": lambda s: s.grid, "atoms_": lambda s: s.atoms, "codes_": lambda s: s.codes,
    "labels_": lambda s: s.labels, "transitions_": lambda s: s.transitions,
    "ends_": lambda s: s.ends, "gps_": lambda s: s.gps,
    "prior_mean_": lambda s: s.prior_mean, "rollout_speed_": lambda s: s.rule.speed,
    "speed_spread_": lambda s: s.rule.spread,
    "selection_scores_": lambda s: s.selection.prior_scores,
    "speed_scores_": lambda s: s.selection.rule_scores,
    "transition_model_": lambda s: s.prior.model, "behaviour_model_": lambda s: s.behaviour_model,
    "temperature_": lambda s: s.tempering.temperature,
    "temperature_scores_": lambda s: s.tempering.temperature_scores,
    "std_scale_": lambda s: s.tempering.std_scale,
    "std_scale_scores_": lambda s: s.tempering.std_scale_scores,
    "speed_std_": lambda s: s.speed_std, "n_train_tracks_": lambda s: s.n_train_tracks,
    "fit_time_s_": lambda s: s.fit_time_s, "provenance_": lambda s: s.provenance,
    "novelty_": lambda s: s.novelty, "intent_calibration_": lambda s: s.intent_calibration,
}


class CASNSC(Estimator):
    """ASNSC / CASNSC motion predictor (scikit-learn style estimator).

    Parameters
    ----------
    feature_set : str, transition features: ``"asnsc"`` or a registered name
    n_atoms : int or ``"auto"`` (default), dictionary size K; ``"auto"`` is one atom per four
        training tracks, between 4 and 24 (:func:`~bayes_casnsc.casnsc.fitting.auto_n_atoms`)
    lam : float, L1 weight of the sparse coding
    cell_size : float, grid cell width w in metres
    frame : ``"world"`` (default, the paper's) or ``"corner"``: the frame of the dictionary's
        grid; in the corner frame every sample is encoded in its nearest corner's frame
        (:mod:`~bayes_casnsc.dictionary.frames`), so that corners and pooled intersections
        share atoms and transition counts (needs a scene with corners)
    activeness : float, activeness value alpha of a visited cell
    min_segment : int, shortest atom run kept by the segmentation (samples)
    max_points_per_gp : int, cap on training points per GP
    gp_iters : int, Adam steps per GP fit
    dt, obs_s, horizon_s : float, sampling step, observation and prediction horizons (s)
    min_speed : float, samples slower than this carry no heading (m/s)
    count_prior : bool, multiply the GP likelihood by the transition-count prior (count
        model only)
    dict_max_iter : int, outer iterations of dictionary learning
    init_pieces : int, the dictionary is seeded (k-means++) from the encodings of every
        training track cut into this many equal pieces; ``1`` seeds from whole tracks
    transition_model : ``"counts"`` (the paper: weights ``T[k_hat, j] x GP likelihood``) or
        ``"bayes"`` (B-CASNSC: the Pyro posterior predictive ``p(j | k_hat, c)`` of
        :class:`~bayes_casnsc.transitions.BayesianTransitionModel` times the GP likelihood
        raised to a temperature ``beta``)
    transition_features : context groups of the Bayesian model (``("signals",)``,
        ``("signals", "curbs")``, see :func:`~bayes_casnsc.transitions.transition_context`)
    transition_config : TransitionModelConfig or None (its defaults; SVI), Bayesian model only
    temper : bool, fit ``beta`` and a std factor on an inner split of the training tracks
        (Bayesian model only; :mod:`~bayes_casnsc.casnsc.tempering`)
    prior_mean : ``"auto"`` (default: the transition prior's options, chosen on held-out
        training tracks, :mod:`~bayes_casnsc.casnsc.selection`; the paper's ``"zero"`` with
        the counts), ``"zero"`` or ``"constant_velocity"``: every GP pattern is fitted on
        residuals from the causal heading (:func:`~bayes_casnsc.kinematics.causal_heading`),
        so a pattern reverts to keeping on away from its data
    rollout_speed : ``"auto"`` (default), ``"mean"`` (the paper: the mean observed moving
        speed) or ``"chord"`` (constant velocity's speed over the last 0.5 s): the speed of
        the pattern candidates' rollouts (:func:`~bayes_casnsc.kinematics.rollout_speed`);
        ``"auto"`` chooses jointly with ``speed_spread`` on held-out training tracks with the
        Bayesian prior (``"mean"`` with the counts); the rule used is ``rollout_rule``
    speed_spread : ``"auto"`` (default), ``"none"`` (the paper's), ``"training"`` or
        ``"observed"``: a speed error added to the pattern candidates' std in quadrature,
        constant velocity's along-track RMS residual on the training windows
        (:func:`~bayes_casnsc.casnsc.fitting.fit_speed_spread`) or the observation's own
        ``t_h |s_mean - s_chord| / sqrt(2)``
        (:func:`~bayes_casnsc.casnsc.rollout.observed_speed_spread`); ``"auto"`` chooses
        ``"none"`` or ``"observed"`` with the speed; the spread used is ``spread_rule``
    behaviours : ``"auto"`` (default: ``("keep", "wait")`` with the Bayesian prior, none with
        the counts) or a sequence of ``"keep"`` / ``"wait"`` / ``"left"`` / ``"right"``:
        candidates beside the patterns, with the probabilities of a Pyro categorical over
        ``(behaviours..., pattern)`` conditioned on the observed motion (and the corner's
        context, ``behaviour_context``), fitted on the held-out training windows
        (:class:`~bayes_casnsc.behaviours.BehaviourModel`); the patterns share ``p(pattern)``
    behaviour_context : ``"auto"`` (default) or ``"select"``: for feature sets that read the
        scene, the corner's signals and curb distances or the motion only, chosen by the
        one-standard-error rule on cross-fitted log scores
        (:mod:`~bayes_casnsc.behaviours.selection`); or a tuple of context groups read always
        (``()``: the motion only)
    behaviour_labels : how the behaviour categorical's windows are labelled against the
        held-out patterns' candidates (:mod:`~bayes_casnsc.behaviours.labels`): ``"closest"``
        (default: the closest correct candidate, as the evaluation's correct candidate) or
        ``"behaviours first"`` (a correct behaviour before any pattern)
    calibrate_intent : bool (default False), with behaviours: a temperature and class offsets
        on each set's intent probabilities, fitted on the held-out training windows
        (:mod:`~bayes_casnsc.casnsc.intent_calibration`; it pays with the turn behaviours)
    held_out_folds : int, how the training tracks are held out for B-CASNSC's tempering and
        the behaviour labels: ``1`` (default) one model fitted on 80 % of them predicts the
        other 20 %; ``K >= 2`` K models cross-fitted so that every training track is
        predicted once by a model that did not see it (K more fits, K-fold more labels)
    merge_duplicates : float in (0, 1) or None (default): every prediction set's candidates
        that no step tells apart at this level are merged into one, after the behaviours
        (:func:`~bayes_casnsc.reduction.merge_duplicates`; measured in
        ``experiments/README.md``: better calibrated weights, a higher mixture NLL)
    seed : int
    progress : bool, show tqdm progress bars while fitting

    Attributes (after :meth:`fit`)
    ------------------------------
    state_ : FittedState, everything the fit learned, as one value
        (:class:`~bayes_casnsc.casnsc.state.FittedState`; prediction is
        :class:`~bayes_casnsc.casnsc.predictor.Predictor` of it, :meth:`save` writes it)
    cv_results_ : dict of columns, every option the held-out selection scored
        (:func:`~bayes_casnsc.casnsc.selection.cv_results`)

    The parts of the state also read as attributes of their own, as before the state was one
    value (:data:`STATE_ATTRIBUTES`, read-only): ``grid_``, ``atoms_``, ``codes_``,
    ``labels_``, ``transitions_``, ``ends_``, ``gps_``, ``prior_mean_``, ``rollout_speed_``,
    ``speed_spread_``, ``selection_scores_``, ``speed_scores_``, ``transition_model_``,
    ``behaviour_model_``, ``temperature_``, ``temperature_scores_``, ``std_scale_``,
    ``std_scale_scores_``, ``speed_std_``, ``n_train_tracks_``, ``fit_time_s_``,
    ``provenance_``, ``novelty_`` and ``intent_calibration_`` (see
    :class:`~bayes_casnsc.casnsc.state.FittedState`).
    """
    def __init__(self, feature_set: str = "asnsc", n_atoms: int | str = "auto", lam: float = 0.1,
                 cell_size: float = 2.0, frame: str = "world", activeness: float = 1.0,
                 min_segment: int = 15,
                 max_points_per_gp: int = 200, gp_iters: int = 40, dt: float = DEFAULT_DT,
                 obs_s: float = DEFAULT_OBS_S, horizon_s: float = DEFAULT_FUTURE_S,
                 min_speed: float = 0.2, count_prior: bool = True, dict_max_iter: int = 150,
                 init_pieces: int = 3, transition_model: str = "counts",
                 transition_features: tuple[str, ...] = ("signals",),
                 transition_config: Any = None, temper: bool = True, prior_mean: str = "auto",
                 rollout_speed: str = "auto", speed_spread: str = "auto",
                 behaviours: Any = "auto", behaviour_context: Any = "auto",
                 held_out_folds: int = 1, seed: int = 0, progress: bool = False,
                 behaviour_labels: str = "closest", merge_duplicates: float | None = None,
                 calibrate_intent: bool = False):
        self.feature_set = feature_set
        self.n_atoms = n_atoms
        self.lam = lam
        self.cell_size = cell_size
        self.frame = frame
        self.activeness = activeness
        self.min_segment = min_segment
        self.max_points_per_gp = max_points_per_gp
        self.gp_iters = gp_iters
        self.dt = dt
        self.obs_s = obs_s
        self.horizon_s = horizon_s
        self.min_speed = min_speed
        self.count_prior = count_prior
        self.dict_max_iter = dict_max_iter
        self.init_pieces = init_pieces
        self.transition_model = transition_model
        self.transition_features = transition_features
        self.transition_config = transition_config
        self.temper = temper
        self.prior_mean = prior_mean
        self.rollout_speed = rollout_speed
        self.speed_spread = speed_spread
        self.behaviours = behaviours
        self.behaviour_context = behaviour_context
        self.behaviour_labels = behaviour_labels
        self.merge_duplicates = merge_duplicates
        self.calibrate_intent = calibrate_intent
        self.held_out_folds = held_out_folds
        self.seed = seed
        self.progress = progress

    def __getattr__(self, name: str) -> Any:
        get = STATE_ATTRIBUTES.get(name)
        if get is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return get(self.state_)  # unfitted: AttributeError for state_

    @property
    def method(self) -> str:
        """Row name in result tables (``ASNSC``, ``CASNSC-1``, ..., ``B-CASNSC-3``;
        ``ASNSC-CV`` for ASNSC with the constant-velocity prior mean and behaviours)."""
        name = get_feature_set(self.feature_set).method_name
        plan = self._plan
        if plan.prior.method_prefix:
            return plan.prior.method_prefix + name
        if self.feature_set == "asnsc" and self._heading_prior and plan.behaviours:
            return name + CV_SUFFIX
        return name

    def _validate_params(self) -> None:
        check_params(self)

    def _is_fitted(self) -> bool:
        return "state_" in vars(self)

    @property
    def _plan(self) -> FitPlan:
        """What the parameters ask ``fit`` to do (:func:`~.params.fit_plan`)."""
        return fit_plan(self.get_params())

    @property
    def _heading_prior(self) -> bool:
        """The constant-velocity prior mean: the fitted one, else the first option."""
        if self._is_fitted():
            return self.state_.heading_prior
        return self._plan.prior_means[0] == "constant_velocity"

    def _stages(self, plan: FitPlan) -> StageFitter:
        return StageFitter(
            dict(n_atoms=self.n_atoms, lam=self.lam, cell_size=self.cell_size,
                 activeness=self.activeness, min_segment=self.min_segment, dt=self.dt,
                 min_speed=self.min_speed, dict_max_iter=self.dict_max_iter,
                 init_pieces=self.init_pieces, seed=self.seed, frame=self.frame),
            self.feature_set, self.dt, self.obs_s, self.horizon_s, self.min_speed,
            self.max_points_per_gp, self.gp_iters, plan.prior)

    # ------------------------------------------------------------------ fit
    def fit(self, tracks: Any, scene: Scene | None = None) -> CASNSC:
        """Learn the dictionary, the transition counts and the GP motion patterns (and, for
        B-CASNSC, the transition model, its tempering and the behaviours).

        Parameters
        ----------
        tracks : TrackSet or list of Track (resampled to ``dt`` if needed), or a list of
            ``(tracks, scene)`` pairs of several intersections (with ``scene=None``): they are
            pooled into one scene (:func:`~bayes_casnsc.data.pooling.pool_scenes`), and the
            model predicts on any of them; with ``frame="corner"`` they share atoms and
            transition counts
        scene : Scene, needed by context feature sets and the Bayesian transition model;
            its map's ``roi`` bounds the grid (else the tracks' bounding box plus one cell)

        Returns
        -------
        self
        """
        t0 = time.perf_counter()
        self._validate_params()
        tracks, scene = training_data(tracks, scene)
        plan, stages = self._plan, self._stages(self._plan)
        check_fit_scene(self.get_params(), plan, scene)
        vars(self).pop("state_", None)
        stage = stages.dictionary(tracks, scene)
        selection = SelectionResult(plan.prior_means[0], plan.rules[0])
        if plan.holds_out:
            selection = HeldOutSelector(stages, plan.prior_means, plan.rules, plan.prior.tempered,
                                        int(self.held_out_folds), self.seed).fit(
                stage.tracks, scene, int(stage.dictionary.atoms_.shape[0]))
        state = stages.state(stage, scene, selection.prior_mean, selection.rule,
                             progress=self.progress)
        held_out = selection.held_out
        behaviours = intent = None
        if plan.behaviours:
            behaviours, intent = fit_behaviours(self.get_params(), plan, stage.tracks, scene,
                                                held_out, selection.tempering)
        state = dataclasses.replace(
            state, tempering=selection.tempering, behaviour_model=behaviours,
            intent_calibration=intent,
            selection=dataclasses.replace(selection, held_out=()),
            provenance=model_provenance(self, stage.tracks, scene))
        novelty = fit_model_novelty(self.predictor(state), stage.tracks, scene, held_out)
        self.state_ = dataclasses.replace(state, novelty=novelty,
                                          fit_time_s=time.perf_counter() - t0)
        return self

    def fit_cost(self) -> float:
        r"""Relative cost of :meth:`fit` in model fits: the final fit plus the inner fits of
        the held-out selection (each on 80 % of the tracks with ``held_out_folds=1``, on
        ``(K - 1) / K`` with ``K`` folds), once per prior mean of ``prior_mean="auto"``; the
        Pyro transition model counts as one fit more wherever it is fitted.

        .. math:: c = (1 + b)\,\bigl(1 + [\text{held out}]\; f\, n_{prior}\, s\bigr)

        (``b = 1`` with ``transition_model="bayes"``, ``f`` the folds, ``s`` the inner share).
        A scheduling hint (:meth:`~bayes_casnsc.base.Estimator.fit_cost`), not a timing.
        """
        self._validate_params()
        plan = self._plan
        folds = int(self.held_out_folds)
        share = 0.8 if folds <= 1 else (folds - 1) / folds
        return (1.0 + plan.prior.fit_cost) * (1.0 + plan.holds_out * folds * len(plan.prior_means) * share)

    @property
    def rollout_rule(self) -> str:
        """``rollout_speed``, or with ``"auto"`` the fitted choice: the speed predictions use."""
        return (self.rollout_speed if self.rollout_speed != "auto"
                else self.predictor().config.rule.speed)

    @property
    def spread_rule(self) -> str:
        """``speed_spread``, or with ``"auto"`` the fitted choice: the spread predictions use."""
        return (self.speed_spread if self.speed_spread != "auto"
                else self.predictor().config.rule.spread)

    @property
    def cv_results_(self) -> dict[str, list]:
        """Every option the held-out selection scored (:func:`~.selection.cv_results`)."""
        self._check_fitted()
        return cv_results(self.state_)

    def learn_dictionary(self, tracks: Any, scene: Scene | None = None) -> DictionaryStage:
        """:meth:`fit`'s first stage, no GPs (to choose ``n_atoms`` and ``lam`` cheaply); sets
        no attributes. Returns a :class:`~bayes_casnsc.casnsc.fitting.DictionaryStage`."""
        self._validate_params()
        return self._stages(self._plan).dictionary(tracks, scene)

    @property
    def n_atoms_(self) -> int:
        """K of the fitted dictionary."""
        self._check_fitted()
        return self.state_.n_atoms

    def candidates(self, k_hat: int) -> list[int]:
        """Next atoms considered from source atom ``k_hat`` (:meth:`.Predictor.candidates`)."""
        self._check_fitted()
        return self.predictor().candidates(k_hat)

    # ------------------------------------------------------------------ predict
    def predictor(self, state: FittedState | None = None) -> Predictor:
        """The :class:`~.predictor.Predictor` of ``state`` (default: the fitted ``state_``)
        with the current rollout rule (``rollout_rule``, ``spread_rule``) and merge level:
        prediction as a function of the fitted state."""
        if state is None:
            self._check_fitted()
            state = self.state_
        rule = RolloutRule(state.rule.speed if self.rollout_speed == "auto" else self.rollout_speed,
                           state.rule.spread if self.speed_spread == "auto" else self.speed_spread)
        return Predictor(state, PredictConfig(self.feature_set, self.dt, self.obs_s,
                                              self.horizon_s, self.min_speed, rule,
                                              self.merge_duplicates))

    def predict(self, observed: Track, scene: Scene | None = None,
                t_now: float | None = None) -> PredictionSet:
        """Predict the set of futures of an observed track (Algorithm 1): the batch of one of
        :meth:`predict_batch`.

        Parameters
        ----------
        observed : Track, at least ``obs_s`` long (the last ``obs_s`` seconds are used)
        scene : Scene, required by context feature sets
        t_now : float, prediction time (default: the last observed time); signals are read
            at this time during the rollout

        Returns
        -------
        PredictionSet with ``paths (J, H, 2)``, ``std (J, H)``, ``weights (J,)``, ``atoms (J,)``.
        """
        b = self.predict_batch([observed], scene, None if t_now is None else [t_now])
        return b.prediction_set(0, self.method)

    def predict_sets(self, observed_tracks: Sequence[Track], scene: Scene | None = None,
                     t_now: Sequence[float] | float | None = None, **kw) -> list[PredictionSet]:
        """:meth:`predict_batch` unpacked into one :class:`PredictionSet` per track."""
        b = self.predict_batch(observed_tracks, scene, t_now, **kw)
        return [b.prediction_set(i, self.method) for i in range(len(b))]

    def predict_batch(self, observed_tracks: Sequence[Track], scene: Scene | None = None,
                      t_now: Sequence[float] | float | None = None, **kw) -> BatchPrediction:
        """Predict many pedestrians at once: one tensor program for all candidates.

        Parameters
        ----------
        observed_tracks : sequence of ``P`` Tracks, each at least ``obs_s`` long
        scene : Scene, required by context feature sets (one scene for the batch)
        t_now : prediction times ``(P,)`` or one float (default: each track's last time)
        device : torch device of the computation (``"cuda"`` when available)
        dtype : float64 (default) or float32
        memory_mb : budget for the largest intermediate of the likelihood stages (64)
        variance : ``"exact"`` (default) GP predictive variances, or ``"fast"``: a low-rank
            cache of each GP's inverse kernel matrix built with the bank
            (:class:`~bayes_casnsc.patterns.GPBank`; its error against the exact path is in
            the benchmark's ``fast_variance`` figures)
        variance_rank : rank of the fast cache (default
            :data:`~bayes_casnsc.patterns.bank.DEFAULT_FAST_RANKS` of its scheme)

        Returns
        -------
        BatchPrediction with ``paths (P, J, H, 2)``, ``std (P, J, H)``, ``weights (P, J)``
        and ``mask (P, J)``, ``J`` the largest number of candidates in the batch
        (:meth:`~.predictor.Predictor.predict_batch`). Runs under
        ``torch.inference_mode()``; the returned tensors are inference tensors (clone them
        to use them in autograd).
        """
        self._check_fitted()
        return self.predictor().predict_batch(observed_tracks, scene, t_now, **kw)

    def source_log_likelihoods(self, observed: Track, scene: Scene | None = None) -> np.ndarray:
        """``log P(t' | GP^uni_k)`` for every atom ``k``: ``(K,)`` (``-inf`` without a pattern)."""
        with torch.inference_mode():
            _, _, (ll, _) = self.predictor().observe_sources([observed], scene, None,
                                                              torch.float64, "cpu", 64.0)
        return ll[0].numpy()

    def gp_bank(self, dtype: torch.dtype = torch.float64,
                device: str | torch.device = "cpu", variance: str = "exact",
                rank: int | None = None) -> GPBank:
        """The fitted patterns as one :class:`~bayes_casnsc.patterns.GPBank` (built once per
        dtype, device, variance mode and rank, then cached; :meth:`clear_cache` drops it)."""
        return self.predictor().bank_state(dtype, device, variance, rank)[0]

    def clear_cache(self) -> None:
        """Drop the cached GP banks (they are rebuilt on the next prediction)."""
        if self._is_fitted():
            self.state_.cache.clear()

    def compare_transition_models(self, tracks: Any, scene: Scene,
                                  feature_sets: Any = None, config: Any = None):
        """PSIS-LOO comparison (``arviz.compare``) of Bayesian transition models with different
        context features on this model's segmentation of the ``tracks`` it was fitted on
        (:func:`~.stages.compare_on_segmentation`; default: counts, signals, signals+curbs).

        Returns
        -------
        (table, models) : the comparison DataFrame (best first) and the fitted models
        """
        self._check_fitted()
        return compare_on_segmentation(self.state_, tracks, scene, self.dt, self.min_segment,
                                       feature_sets, config or self.transition_config)

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike) -> Path:
        """Write the fitted model to ``path`` (see :mod:`~bayes_casnsc.casnsc.persistence`)."""
        self._check_fitted()
        return save_model(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> CASNSC:
        """Load a model written by :meth:`save` (custom feature sets must be registered first)."""
        return load_model(cls, path)
