"""The CASNSC estimator: Algorithm 1 of Habibi, Jaipuria & How as a scikit-learn estimator.

"Context-Aware Pedestrian Motion Prediction In Urban Intersections" (Algorithm 1), extending
Chen, Liu & How, "Augmented dictionary learning for motion prediction" (ICRA 2016).
``feature_set="asnsc"`` is ASNSC; the context feature sets give CASNSC-1/2/3; with
``transition_model="bayes"`` the count weights become the Pyro transition model (B-CASNSC).

``fit`` (lines 1-10): dictionary and segmentation (:func:`.fitting.learn_dictionary`), GP
patterns (:func:`.fitting.fit_patterns`), and for B-CASNSC the transition model and its
tempering (:mod:`.tempering`). ``predict_batch`` (lines 11-13) runs the stages of
:mod:`.batch`: observe, source likelihoods, candidate rows (:mod:`.candidates`) and their
likelihoods, rollouts (:mod:`.rollout`), weights.
"""

from __future__ import annotations

import dataclasses
import os
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..base import Estimator
from ..behaviours import BehaviourModel
from ..behaviours.features import pattern_agreement
from ..behaviours.labels import LABEL_RULES, check_behaviours
from ..data.pooling import is_pooled, training_data
from ..data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, DEFAULT_OBS_S, Track, TrackSet
from ..dictionary.frames import FRAMES
from ..exceptions import DataWarning, ParameterError
from ..features import get_feature_set
from ..kinematics import ROLLOUT_SPEEDS
from ..patterns.bank import GPBank, GPEntries, entry_layout
from ..prediction import BatchPrediction, PredictionSet
from ..reduction import merge_duplicates as merge_candidates
from ..scene.scene import Scene
from ..transitions import TransitionModelConfig, context_feature_names, transition_context
from ..transitions.counts import candidate_set
from ..validation import check_bool, check_choice, check_instance, check_number
from . import batch as B
from .candidates import bayes_row_log_prior, candidate_rows, count_row_log_prior, source_sets
from .fitting import (
    DictionaryStage,
    fit_patterns,
    fit_speed_spread,
    fit_transition_model,
    learn_dictionary,
)
from .novelty import fit_model_novelty, observation_scores
from .persistence import load_model, save_model
from .provenance import check_scene, model_provenance
from .rollout import SPEED_SPREADS, observed_speed_spread, rollout_entries, with_speed_spread
from .selection import (
    ROLLOUT_SPEED_OPTIONS,
    SPEED_SPREAD_OPTIONS,
    Selection,
    choose_option,
    choose_prior_mean,
    held_out_scores,
    rollout_label,
    scores_from_cases,
    with_rollout,
)
from .tempering import (
    Tempering,
    held_out_cases,
    inner_split,
    tempering_from_cases,
    with_observed_spread,
)

__all__ = ["CASNSC"]

#: Parameters that only the Bayesian transition model reads, and those only the count model
#: reads: setting one away from its default in the other mode is an error.
_BAYES_ONLY = ("transition_features", "transition_config", "temper", "marginalize_source")
_COUNTS_ONLY = ("count_prior",)
#: Parameters read only by the behaviour categorical: idle without behaviours, and reset to
#: their defaults in the inner models (which fit none).
_BEHAVIOURS_ONLY = ("behaviour_context", "behaviour_agreement", "behaviour_labels")
#: Row-name suffix of ASNSC with the constant-velocity prior mean and behaviours.
CV_SUFFIX = "-CV"
#: The GP patterns' prior means (``"auto"``: constant velocity with the Bayesian transition
#: model, zero, the paper's, with the counts).
PRIOR_MEANS = ("auto", "zero", "constant_velocity")
#: The behaviours of ``behaviours="auto"`` with the Bayesian transition model.
PROJECT_BEHAVIOURS = ("keep", "wait")
#: The context groups of the behaviour categorical when the feature set reads the scene.
BEHAVIOUR_CONTEXT = ("signals", "curbs")
#: The named values of ``behaviour_context`` (the same choice: ``"select"`` names it).
BEHAVIOUR_CONTEXT_CHOICES = ("auto", "select")


def _check_merge_level(level: Any) -> None:
    """``merge_duplicates`` is None or a level in (0, 1)."""
    if level is None:
        return
    check_number("merge_duplicates", level, 0.0)
    if level >= 1.0:
        raise ParameterError(
            f"merge_duplicates is a level in (0, 1) (or None: off), got {level!r}")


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
        grid. In the corner frame every training sample is encoded and segmented in its
        nearest corner's frame (:mod:`~bayes_casnsc.dictionary.frames`), so that the corners
        of an intersection, and the intersections of a pooled scene
        (:func:`~bayes_casnsc.data.pooling.pool_scenes`), share atoms and transition counts;
        needs a scene with corners. Only the dictionary stage reads it: prediction does not
        use the grid. The world frame stays the default of every row, the project's too
        (measured: ``experiments/README.md``, the ablation and the pooling sections)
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
    marginalize_source : bool, Bayesian model only: roll out the candidates of up to three
        source atoms weighted by their tempered posterior instead of the argmax ``k_hat``
    prior_mean : ``"auto"`` (default: with ``transition_model="bayes"``, chosen between
        ``"constant_velocity"`` and ``"zero"`` on held-out training tracks, see
        :mod:`~bayes_casnsc.casnsc.selection`; ``"zero"`` with the counts), ``"zero"`` (the
        paper) or ``"constant_velocity"``: the mean of every GP
        pattern is the pedestrian's observed heading in the pattern's velocity frame, so a
        pattern reverts to keeping on away from its data. Implemented by fitting the GPs on
        residuals from the heading a prediction would start from at each training sample
        (:func:`~bayes_casnsc.kinematics.causal_heading`), which leaves the GP algebra and
        the bank unchanged; used in source selection, candidate likelihoods and rollouts
    rollout_speed : ``"auto"`` (default), ``"mean"`` (the paper: the mean speed of the
        observed moving samples) or ``"chord"`` (the constant-velocity model's speed over the
        last 0.5 s, as the ``keep`` behaviour's): the speed the pattern candidates are rolled
        out at (:func:`~bayes_casnsc.kinematics.rollout_speed`; measured in
        ``experiments/README.md``, the ``chord speed`` rows). ``"auto"`` chooses between the
        two, jointly with ``speed_spread``, on the inner split's held-out cases by the prior
        mean's rule (:mod:`~bayes_casnsc.casnsc.selection`) with the Bayesian transition
        model, and is the paper's ``"mean"`` with the counts or where nothing is held out;
        the choice is ``rollout_speed_``, the rule predictions use ``rollout_rule``
    speed_spread : ``"auto"`` (default), ``"none"``, ``"training"`` or ``"observed"``. The
        pattern candidates' positional std also holds a speed error: ``std_h = s
        sqrt(sigma_GP,h^2 + sigma_v,h^2)``, ``s`` the std factor, with ``sigma_v`` the
        along-track RMS residual of constant velocity on the training windows that do not
        stop (``"training"``, :func:`~bayes_casnsc.casnsc.fitting.fit_speed_spread`, kept in
        ``speed_std_``) or ``t_h |s_mean - s_chord| / sqrt(2)`` from the observation's own
        two speeds (``"observed"``, :func:`~bayes_casnsc.casnsc.rollout.observed_speed_spread`;
        measured in ``experiments/README.md``, the ``spread`` rows); ``"none"`` is the
        paper's. ``"auto"`` chooses between ``"none"`` and ``"observed"`` with the speed (the
        paper's ``"none"`` with the counts); the choice is ``speed_spread_``, the spread
        predictions use ``spread_rule``
    behaviours : ``"auto"`` (default: ``("keep", "wait")`` with ``transition_model="bayes"``,
        none with the counts) or a sequence of ``"keep"`` / ``"wait"`` / ``"left"`` /
        ``"right"``: candidates beside the patterns, keeping on at constant velocity,
        decelerating to a stop and turning left or right at constant speed (the turn's angle
        and time constant fitted on the training windows that turn), with the
        probabilities of a Pyro categorical over ``(behaviours..., pattern)`` conditioned on
        the observed speed, acceleration and turn (and, for feature sets that read the
        scene, the nearest corner's signals and curb distances where ``behaviour_context``
        finds that they predict the labels), fitted on every window of
        the training tracks (:class:`~bayes_casnsc.behaviours.BehaviourModel`); the
        patterns' candidates share ``p(pattern)``
    behaviour_context : ``"auto"`` (default) or ``"select"``: for feature sets that read the
        scene, the nearest corner's signals and curb distances (``("signals", "curbs")``) or
        the observed motion only, chosen on the labelled windows by the one-standard-error
        rule on cross-fitted log scores (:mod:`~bayes_casnsc.behaviours.selection`), so that
        the context enters only where it predicts held-out tracks' behaviours (the
        ``corner behaviour context`` rows of ``experiments/README.md`` read it always); the
        motion only for the other feature sets. Or a tuple of context groups of
        :func:`~bayes_casnsc.transitions.transition_context` read always (``()``: the
        observed motion only) beside the motion features of the behaviour categorical
    behaviour_agreement : bool, the behaviour categorical also reads how much of the
        patterns' weight agrees with keeping on
        (:func:`~bayes_casnsc.behaviours.features.pattern_agreement`: at fit from the
        held-out models' candidates weighted as this model weights them, at predict from its
        own), so that keeping on can take less weight where the patterns expect a turn
        (default False; without held-out models, when the tracks are too few to hold any
        out, it is left out with a warning)
    behaviour_labels : how the behaviour categorical's windows are labelled against the
        held-out patterns' candidates (:mod:`~bayes_casnsc.behaviours.labels`): ``"closest"``
        (default: the closest correct candidate, as the evaluation's correct candidate) or
        ``"behaviours first"`` (a correct behaviour before any pattern)
    held_out_folds : int, how the training tracks are held out for B-CASNSC's tempering and
        the behaviour labels: ``1`` (default) one model fitted on 80 % of them predicts the
        other 20 %; ``K >= 2`` K models cross-fitted so that every training track is
        predicted once by a model that did not see it (K more fits, K-fold more labels)
    merge_duplicates : float in (0, 1) or None (default): every prediction set's candidates
        that no step tells apart at this level are merged into one with their summed weight
        and moments (:func:`~bayes_casnsc.reduction.merge_duplicates`; after the behaviours,
        so that "keep going" and the patterns that revert to it become one hypothesis).
        Measured in ``experiments/README.md`` (the ``merged duplicates`` rows): better
        calibrated weights, a higher mixture NLL; off by default
    seed : int
    progress : bool, show tqdm progress bars while fitting

    Attributes (after :meth:`fit`)
    ------------------------------
    grid_ : GridSpec
    atoms_ : (K, 3G) tensor; codes_ : (n, K) tensor
    labels_ : list of (T_i,) int arrays, atom label per training sample
    transitions_ : (K, K) int array, T; ends_ : (K,) int array
    gps_ : dict ``(i, j) -> GPPosterior`` (``(k, k)`` are the unitary patterns)
    prior_mean_ : str, the prior mean fitted with
    rollout_speed_, speed_spread_ : str, the rollout speed rule and the speed spread fitted
        with (the parameter, or the choice of ``"auto"``); speed_scores_ : dict
        ``"speed/spread"`` -> held-out figures of that choice (empty when nothing was chosen)
    selection_scores_ : dict prior mean -> held-out figures of the ``"auto"`` choice
        (:class:`~bayes_casnsc.casnsc.selection.Selection`; empty when nothing was chosen)
    transition_model_ : BayesianTransitionModel or None
    behaviour_model_ : BehaviourModel or None
    temperature_ : float, ``beta`` (1 for the count model)
    temperature_scores_ : dict ``beta -> mean Brier`` on the inner split (Bayesian, tempered)
    std_scale_ : float, factor on the positional std (1 unless tempered)
    std_scale_scores_ : dict ``s -> mean NLL`` on the inner split
    speed_std_ : (H,) array or None, the speed error added to the pattern candidates' std
        (``speed_spread="training"``)
    n_train_tracks_ : int; fit_time_s_ : float
    provenance_ : dict, the training scene's fingerprint, feature set, package version and
        data extent (:func:`~bayes_casnsc.casnsc.provenance.model_provenance`); predicting on
        another scene warns (:class:`~bayes_casnsc.exceptions.SceneMismatchWarning`)
    novelty_ : Novelty or None, the thresholds below which a prediction is flagged ``novel``
        (:func:`~bayes_casnsc.casnsc.novelty.fit_model_novelty`)
    """

    def __init__(self, feature_set: str = "asnsc", n_atoms: int | str = "auto", lam: float = 0.1,
                 cell_size: float = 2.0, frame: str = "world", activeness: float = 1.0,
                 min_segment: int = 15,
                 max_points_per_gp: int = 200, gp_iters: int = 40, dt: float = DEFAULT_DT,
                 obs_s: float = DEFAULT_OBS_S, horizon_s: float = DEFAULT_FUTURE_S,
                 min_speed: float = 0.2, count_prior: bool = True, dict_max_iter: int = 150,
                 init_pieces: int = 3, transition_model: str = "counts",
                 transition_features: tuple[str, ...] = ("signals",),
                 transition_config: Any = None, temper: bool = True,
                 marginalize_source: bool = False, prior_mean: str = "auto",
                 rollout_speed: str = "auto", speed_spread: str = "auto",
                 behaviours: Any = "auto",
                 behaviour_context: Any = "auto",
                 held_out_folds: int = 1, seed: int = 0,
                 progress: bool = False, behaviour_agreement: bool = False,
                 behaviour_labels: str = "closest", merge_duplicates: float | None = None):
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
        self.marginalize_source = marginalize_source
        self.prior_mean = prior_mean
        self.rollout_speed = rollout_speed
        self.speed_spread = speed_spread
        self.behaviours = behaviours
        self.behaviour_context = behaviour_context
        self.behaviour_agreement = behaviour_agreement
        self.behaviour_labels = behaviour_labels
        self.merge_duplicates = merge_duplicates
        self.held_out_folds = held_out_folds
        self.seed = seed
        self.progress = progress

    @property
    def method(self) -> str:
        """Row name in result tables (``ASNSC``, ``CASNSC-1``, ..., ``B-CASNSC-3``;
        ``ASNSC-CV`` for ASNSC with the constant-velocity prior mean and behaviours)."""
        name = get_feature_set(self.feature_set).method_name
        if self.transition_model == "bayes":
            return "B-" + name
        if self.feature_set == "asnsc" and self._heading_prior and self._behaviours:
            return name + CV_SUFFIX
        return name

    def _validate_params(self) -> None:
        get_feature_set(self.feature_set)
        if not (isinstance(self.n_atoms, str) and self.n_atoms == "auto"):
            check_number("n_atoms", self.n_atoms, 0, integer=True)
        check_number("lam", self.lam, 0, strict=False)
        for name in ("cell_size", "activeness", "dt", "obs_s", "horizon_s"):
            check_number(name, getattr(self, name))
        check_number("min_segment", self.min_segment, 0, integer=True)
        check_number("max_points_per_gp", self.max_points_per_gp, 1, integer=True)
        check_number("gp_iters", self.gp_iters, 0, integer=True, strict=False)
        check_number("dict_max_iter", self.dict_max_iter, 0, integer=True)
        check_number("init_pieces", self.init_pieces, 0, integer=True)
        check_number("min_speed", self.min_speed, 0, strict=False)
        check_number("seed", self.seed, -1, integer=True, strict=True)
        check_number("held_out_folds", self.held_out_folds, 1, integer=True, strict=False)
        _check_merge_level(self.merge_duplicates)
        for name in ("count_prior", "temper", "marginalize_source", "progress",
                     "behaviour_agreement"):
            check_bool(name, getattr(self, name))
        check_choice("transition_model", self.transition_model, ("counts", "bayes"))
        check_choice("prior_mean", self.prior_mean, PRIOR_MEANS)
        check_choice("rollout_speed", self.rollout_speed, (*ROLLOUT_SPEEDS, "auto"))
        check_choice("speed_spread", self.speed_spread, (*SPEED_SPREADS, "auto"))
        check_choice("behaviour_labels", self.behaviour_labels, LABEL_RULES)
        check_choice("frame", self.frame, FRAMES)
        if not (isinstance(self.behaviours, str) and self.behaviours == "auto"):
            check_behaviours(self.behaviours)
        context_feature_names(self.transition_features)  # raises on unknown groups
        if not (isinstance(self.behaviour_context, str)
                and self.behaviour_context in BEHAVIOUR_CONTEXT_CHOICES):
            if isinstance(self.behaviour_context, str):
                raise ParameterError(f"behaviour_context must be 'auto', 'select' or a tuple "
                                     f"of context groups, got {self.behaviour_context!r}")
            if tuple(self.behaviour_context):  # () is the motion only
                context_feature_names(tuple(self.behaviour_context))
        check_instance("transition_config", self.transition_config, TransitionModelConfig,
                       allow_none=True)
        idle = _COUNTS_ONLY if self.transition_model == "bayes" else _BAYES_ONLY
        if self._behaviours:  # the behaviour categorical reads transition_config too
            idle = tuple(p for p in idle if p != "transition_config")
        else:
            idle += _BEHAVIOURS_ONLY
        if not (self._behaviours or len(self._prior_options()) > 1
                or len(self._rollout_options()) > 1
                or (self.transition_model == "bayes" and self.temper)):
            idle += ("held_out_folds",)  # nothing is held out
        wasted = sorted(set(idle) & set(self.non_default_params()))
        if wasted:
            raise ParameterError(
                f"{wasted} ha{'s' if len(wasted) == 1 else 've'} no effect with "
                f"transition_model={self.transition_model!r}, behaviours={self.behaviours!r}"
                f"{'' if self.temper else ', temper=False'}; leave "
                f"{'it' if len(wasted) == 1 else 'them'} at the default")

    def _is_fitted(self) -> bool:
        return hasattr(self, "gps_")

    # ------------------------------------------------------------------ fit
    def fit(self, tracks: Any, scene: Scene | None = None) -> CASNSC:
        """Learn the dictionary, the transition counts and the GP motion patterns (and, for
        B-CASNSC, the transition model and its tempering).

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
        fs = get_feature_set(self.feature_set)
        tracks, scene = training_data(tracks, scene)
        check_instance("scene", scene, Scene, allow_none=True)
        if is_pooled(scene) and not fs.poolable:
            raise ParameterError(
                f"feature set {fs.name!r} reads the whole map (not only each point's nearest "
                f"corner), so it cannot be fitted on the pooled scene {scene.scene_id!r} of "
                "several intersections; use a poolable set such as 'casnsc3'")
        if fs.needs_scene and scene is None:
            raise ParameterError(f"feature set {fs.name!r} needs a scene; pass fit(tracks, scene)")
        if self.frame == "corner" and (scene is None or not scene.map.corners):
            raise ParameterError("frame='corner' places every sample in its nearest corner's "
                                 "frame: pass fit(tracks, scene) with a scene that has corners, "
                                 "or frame='world'")
        if self.transition_model == "bayes" and scene is None:
            raise ParameterError("transition_model='bayes' needs a scene (its context features "
                                 "read the signals and the corners)")
        if self._behaviours and self._behaviour_context(fs) and scene is None:
            raise ParameterError(f"behaviour_context={self.behaviour_context!r} reads the scene; "
                                 "pass fit(tracks, scene) or behaviour_context=()")
        # an inner model of _held_out is given the dictionary stage of its split and the
        # transition model that a sibling learned on the same tracks with another prior mean
        # (or None; neither depends on the prior mean)
        given = self.__dict__.pop("_shared_fit", None)
        stage = given[0] if given is not None else self.learn_dictionary(tracks, scene)
        seg = stage.segmentation
        self.__dict__.pop("_bank_cache", None)
        for name in ("prior_mean_", "selection_scores_", "rollout_speed_", "speed_spread_",
                     "speed_scores_", "_scene_checks"):
            self.__dict__.pop(name, None)
        self.grid_ = stage.grid
        self.atoms_ = stage.dictionary.atoms_
        self.codes_ = stage.dictionary.codes_
        self.labels_ = seg.labels
        self.transitions_ = seg.transitions
        self.ends_ = seg.ends
        bayes = self.transition_model == "bayes"
        priors = self._prior_options()
        held = {p: [] for p in priors}
        options = self._rollout_options()  # (speed, spread) pairs
        if len(priors) > 1 or len(options) > 1 or self._behaviours or (bayes and self.temper):
            held = self._held_out(stage.tracks, scene, priors)
        # every (prior mean, speed, spread) is tempered and scored on the same inner models:
        # each speed predicts their held-out cases once (selection.with_rollout), and the
        # observed spread, the tempering and the scores are read from those predictions
        # (tempering.with_observed_spread, selection.scores_from_cases); nothing is refitted

        def pairs(p: str, opt: tuple[str, str]) -> list:
            return held[p] if len(options) == 1 else with_rollout(held[p], *opt)

        predicted: dict = {}

        def cases(p: str, opt: tuple[str, str]) -> list:
            if (p, opt) not in predicted:
                speed, spread = opt
                if spread == "observed" and (speed, "none") in options:
                    predicted[p, opt] = with_observed_spread(cases(p, (speed, "none")))
                else:
                    predicted[p, opt] = held_out_cases(pairs(p, opt), scene)
            return predicted[p, opt]

        temperings = {(p, o): (tempering_from_cases(cases(p, o))
                               if bayes and self.temper and held[p] else Tempering())
                      for p in priors for o in options}
        scored: dict = {}

        def scores(p: str, opt: tuple[str, str]) -> dict:
            if (p, opt) not in scored:
                # the source sets of marginalize_source read beta: those models predict again
                scored[p, opt] = (
                    held_out_scores(pairs(p, opt), scene, temperings[p, opt])
                    if self.marginalize_source
                    else scores_from_cases(cases(p, opt), temperings[p, opt]))
            return scored[p, opt]

        can_score = all(held.values())
        by_option = {}  # the prior mean each (speed, spread) would choose
        for o in options:
            by_option[o] = Selection(priors[0])
            if len(priors) > 1 and can_score:
                by_option[o] = choose_prior_mean(priors, [scores(p, o) for p in priors])
        labels = [rollout_label(*o) for o in options]
        choice = Selection(labels[0])
        if len(options) > 1 and can_score:
            choice = choose_option(labels, [scores(by_option[o].chosen, o) for o in options])
        chosen = options[labels.index(choice.chosen)]
        self.rollout_speed_, self.speed_spread_ = chosen
        self.speed_scores_ = choice.scores
        self.prior_mean_ = by_option[chosen].chosen
        self.selection_scores_ = by_option[chosen].scores
        self.gps_ = fit_patterns(stage.tracks, scene, seg, fs, dt=self.dt,
                                 min_speed=self.min_speed, max_points=self.max_points_per_gp,
                                 n_iter=self.gp_iters, heading_prior=self._heading_prior,
                                 progress=self.progress)
        self.transition_model_ = None
        self.behaviour_model_ = None
        if bayes:
            support = self._candidate_support()
            if given is not None and given[1] is not None and given[1].support_ == {
                    k: tuple(v) for k, v in support.items()}:
                self.transition_model_ = given[1]
            else:
                self.transition_model_ = fit_transition_model(
                    stage.tracks, seg, scene, support, self.transition_features,
                    self.transition_config, self.seed)
        self.speed_std_ = (fit_speed_spread(stage.tracks, dt=self.dt, obs_s=self.obs_s,
                                            horizon_s=self.horizon_s)
                           if self.speed_spread == "training" else None)
        held_out = pairs(self.prior_mean_, chosen)
        tempering = temperings[self.prior_mean_, chosen]
        if self._behaviours:
            self.behaviour_model_ = self._fit_behaviours(fs, stage.tracks, scene, held_out,
                                                         tempering.temperature)
        self.temperature_ = tempering.temperature
        self.temperature_scores_ = tempering.temperature_scores
        self.std_scale_ = tempering.std_scale
        self.std_scale_scores_ = tempering.std_scale_scores
        self.n_train_tracks_ = len(stage.tracks)
        self.provenance_ = model_provenance(self, stage.tracks, scene)
        self.novelty_ = None
        if not self.__dict__.get("_inner_model"):  # an inner model of _held_out needs none
            self.novelty_ = fit_model_novelty(self, stage.tracks, scene, held_out)
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    def fit_cost(self) -> float:
        r"""Relative cost of :meth:`fit` in model fits: the final fit plus the inner fits of
        :meth:`_held_out` (each on 80 % of the tracks with ``held_out_folds=1``, on
        ``(K - 1) / K`` with ``K`` folds), once per prior mean of ``prior_mean="auto"``; the
        Pyro transition model counts as one fit more wherever it is fitted.

        .. math:: c = (1 + b)\,\bigl(1 + [\text{held out}]\; f\, n_{prior}\, s\bigr)

        (``b = 1`` with ``transition_model="bayes"``, ``f`` the folds, ``s`` the inner share).
        A scheduling hint (:meth:`~bayes_casnsc.base.Estimator.fit_cost`), not a timing.
        """
        self._validate_params()
        bayes = self.transition_model == "bayes"
        priors = self._prior_options()
        held = (len(priors) > 1 or len(self._rollout_options()) > 1 or bool(self._behaviours)
                or (bayes and self.temper))
        folds = int(self.held_out_folds)
        share = 0.8 if folds <= 1 else (folds - 1) / folds
        return (1.0 + bayes) * (1.0 + held * folds * len(priors) * share)

    @property
    def rollout_rule(self) -> str:
        """The rollout speed rule predictions use: ``rollout_speed``, or with ``"auto"`` the
        fitted choice ``rollout_speed_`` (so a fitted model's speed can still be switched by
        ``set_params(rollout_speed=...)``, as before ``"auto"`` existed)."""
        if self.rollout_speed != "auto":
            return self.rollout_speed
        self._check_fitted()
        return self.rollout_speed_

    @property
    def spread_rule(self) -> str:
        """The speed spread predictions use: ``speed_spread``, or with ``"auto"`` the fitted
        choice ``speed_spread_`` (switchable by ``set_params`` as :attr:`rollout_rule`)."""
        if self.speed_spread != "auto":
            return self.speed_spread
        self._check_fitted()
        return self.speed_spread_

    def _speed_options(self) -> tuple[str, ...]:
        """The rollout speeds ``fit`` chooses among: with ``rollout_speed="auto"``
        :data:`~.selection.ROLLOUT_SPEED_OPTIONS` for the Bayesian transition model and the
        paper's ``"mean"`` for the counts (as ``prior_mean="auto"``), else the one given."""
        if self.rollout_speed != "auto":
            return (self.rollout_speed,)
        return ROLLOUT_SPEED_OPTIONS if self.transition_model == "bayes" else ("mean",)

    def _spread_options(self) -> tuple[str, ...]:
        """The speed spreads ``fit`` chooses among: with ``speed_spread="auto"``
        :data:`~.selection.SPEED_SPREAD_OPTIONS` for the Bayesian transition model and the
        paper's ``"none"`` for the counts, else the one given."""
        if self.speed_spread != "auto":
            return (self.speed_spread,)
        return SPEED_SPREAD_OPTIONS if self.transition_model == "bayes" else ("none",)

    def _rollout_options(self) -> list[tuple[str, str]]:
        """The ``(rollout speed, speed spread)`` pairs ``fit`` chooses among, the defaults
        first."""
        return [(sp, spr) for sp in self._speed_options() for spr in self._spread_options()]

    def _prior_options(self) -> tuple[str, ...]:
        """The prior means ``fit`` chooses among (:mod:`~.selection`), the project's default
        first: with the Bayesian transition model ``"auto"`` offers both; with the counts
        ``"auto"`` is the paper's zero mean."""
        if self.prior_mean != "auto":
            return (self.prior_mean,)
        return ("constant_velocity", "zero") if self.transition_model == "bayes" else ("zero",)

    def _held_out(self, tracks, scene, priors: Sequence[str]) -> dict[str, list]:
        """``{prior mean: [(model, val), ...]}`` over the pairs of :func:`~.tempering.inner_split`
        with ``held_out_folds``: each model fitted on the training tracks outside ``val`` with
        that prior mean, without tempering and behaviours; the held-out predictions that
        B-CASNSC's tempering, the behaviour labels and the choice of ``"auto"`` components
        need. Empty lists when a split leaves too few tracks to fit on (fewer than K, or 2).

        The models of one split share what the prior mean does not change: the split's
        dictionary and segmentation (learned once here) and the Pyro transition model that the
        first fits (they read neither the GPs' targets nor their mean); each fits its own GP
        patterns:
        the same models as fitting each from scratch, one dictionary and one transition
        model fewer per split and extra prior mean (tested)."""
        splits = inner_split(tracks, self.seed, self.held_out_folds)
        K = int(self.atoms_.shape[0])
        out: dict[str, list] = {p: [] for p in priors}
        if any(len(inner) < max(2, K) or not len(val) for inner, val in splits):
            return out
        defaults = self._param_defaults()
        over = {"progress": False, "behaviours": (), "held_out_folds": 1,
                "merge_duplicates": None,  # the tempering reads the unmerged candidates
                # the first speed and spread: a copy predicts with each other one
                # (selection.with_rollout); an "auto" here would hold out again, inside
                "rollout_speed": self._speed_options()[0],
                "speed_spread": self._spread_options()[0],
                **{p: defaults[p] for p in _BEHAVIOURS_ONLY}}
        if self.transition_model == "bayes":
            over["temper"] = False
        else:
            over["transition_config"] = None  # read only by the behaviours there
        params = self.get_params() | over
        for inner, val in splits:
            stage, transitions = self.learn_dictionary(inner, scene), None
            for prior in priors:
                model = type(self)(**(params | {"prior_mean": prior}))
                model._inner_model = True
                model._shared_fit = (stage, transitions)
                out[prior].append((model.fit(inner, scene), val))
                transitions = model.transition_model_
        return out

    def _fit_behaviours(self, fs, tracks, scene, held_out, temperature: float
                        ) -> BehaviourModel:
        """The behaviour categorical, labelled on the held-out tracks with the patterns of the
        model that did not see them (on every training window by the behaviours alone when
        there is no held-out model). It does not read the patterns' scores of the windows
        (``BehaviourModel(pattern_scores=True)``): measured, that changed nothing within a
        recording and made the transfers worse (``experiments/README.md``). With
        ``behaviour_agreement`` it reads the held-out candidates' agreement with keeping on,
        their weights recomputed with this model's ``temperature`` (the held-out models are
        not tempered), as :meth:`predict_batch` will weight its own."""
        last: list = [None, None]  # the list of cases last asked for, and its sets

        def held_out_sets(cases) -> list:
            """Per case ``(paths (J, H, 2), weights (J,))`` of the model that did not see it
            (computed once for the list of cases that both callables are given); without
            the agreement the labels read the paths only, and the weights are None."""
            if last[0] is not cases:
                out = [None] * len(cases)
                for m, val in held_out:
                    ids = set(val.ids)
                    idx = [i for i, c in enumerate(cases) if c.track_id in ids]
                    if not idx:
                        continue
                    observed = [cases[i].window.observed for i in idx]
                    t_now = [cases[i].window.t_now for i in idx]
                    if not agree:
                        for i, p in zip(idx, m._pattern_paths(observed, scene, t_now)):
                            out[i] = (p, None)
                        continue
                    b = m.predict_batch(observed, scene, t_now)
                    w = torch.softmax(float(temperature) * b.log_likelihoods.nan_to_num(
                        neginf=0.0) + b.log_prior, dim=1)  # (n, J)
                    for r, i in enumerate(idx):
                        keep = b.mask[r].numpy()
                        out[i] = (b.paths[r].numpy()[keep], w[r].numpy()[keep])
                last[:] = [cases, out]
            return last[1]

        def pattern_candidates(cases):
            return [None if s_ is None else s_[0] for s_ in held_out_sets(cases)]

        def agreement(cases):
            out = np.ones(len(cases))
            for i, (c, s_) in enumerate(zip(cases, held_out_sets(cases))):
                if s_ is not None:
                    out[i] = pattern_agreement(c.window.observed.xy[None], s_[0][None, :, -1],
                                               s_[1][None], self.dt)[0]
            return out

        agree = bool(self.behaviour_agreement) and bool(held_out)
        if self.behaviour_agreement and not held_out:
            warnings.warn("behaviour_agreement=True reads the held-out models' candidates, "
                          "and these training tracks were too few to hold any out: the "
                          "behaviour categorical is fitted without the agreement",
                          DataWarning, stacklevel=3)
        if self.behaviour_labels != "closest" and not held_out:
            warnings.warn(f"behaviour_labels={self.behaviour_labels!r} labels windows against "
                          "the held-out models' candidates, and these training tracks were too "
                          "few to hold any out: the windows are labelled by the behaviours "
                          "alone", DataWarning, stacklevel=3)
        label_tracks = TrackSet([tr for _, val in held_out for tr in val]) if held_out else None
        return BehaviourModel(
            self._behaviours, self._behaviour_context(fs), self.transition_config,
            dt=self.dt, obs_s=self.obs_s, horizon_s=self.horizon_s,
            select_context=(isinstance(self.behaviour_context, str)
                            and bool(self._behaviour_context(fs))), seed=self.seed,
            pattern_agreement=agree, label_rule=self.behaviour_labels).fit(
                tracks, scene, label_tracks=label_tracks,
                pattern_candidates=pattern_candidates if held_out else None,
                pattern_agreement=agreement if agree else None)

    def learn_dictionary(self, tracks: Any, scene: Scene | None = None) -> DictionaryStage:
        """The first stage of :meth:`fit`: grid, dictionary and segmentation, no GPs.

        Useful to choose ``n_atoms`` and ``lam`` cheaply (``experiments/dictionary_scan.py``).
        Sets no attributes; returns a :class:`~bayes_casnsc.casnsc.fitting.DictionaryStage`.
        """
        self._validate_params()
        return learn_dictionary(
            tracks, scene, n_atoms=self.n_atoms, lam=self.lam, cell_size=self.cell_size,
            activeness=self.activeness, min_segment=self.min_segment, dt=self.dt,
            min_speed=self.min_speed, dict_max_iter=self.dict_max_iter,
            init_pieces=self.init_pieces, seed=self.seed, frame=self.frame)

    @property
    def _heading_prior(self) -> bool:
        """The constant-velocity prior mean: the fitted choice (``prior_mean_``), else the
        first option."""
        prior = self.__dict__.get("prior_mean_") or self._prior_options()[0]
        return prior == "constant_velocity"

    def _behaviour_context(self, fs) -> tuple[str, ...]:
        """The context groups of the behaviour categorical (``behaviour_context``)."""
        if isinstance(self.behaviour_context, str):  # "auto", or the candidates of "select"
            return BEHAVIOUR_CONTEXT if fs.needs_scene else ()
        return tuple(self.behaviour_context)

    @property
    def _behaviours(self) -> tuple[str, ...]:
        if isinstance(self.behaviours, str) and self.behaviours == "auto":
            return PROJECT_BEHAVIOURS if self.transition_model == "bayes" else ()
        return check_behaviours(self.behaviours)

    @property
    def n_atoms_(self) -> int:
        """K of the fitted dictionary."""
        self._check_fitted()
        return int(self.atoms_.shape[0])

    def candidates(self, k_hat: int) -> list[int]:
        """Next atoms considered from source atom ``k_hat``
        (:func:`~bayes_casnsc.transitions.counts.candidate_set` over the fitted patterns)."""
        self._check_fitted()
        return candidate_set(self.transitions_, self.ends_, int(k_hat),
                             has_pattern=lambda k, j: (k, j) in self.gps_)

    def _candidate_support(self) -> dict[int, list[int]]:
        """``{k: candidates(k)}`` of every atom with a unitary pattern: the supports of the
        Bayesian transition model."""
        return {k: self.candidates(k) for k in range(self.n_atoms_) if (k, k) in self.gps_}

    # ------------------------------------------------------------------ predict
    def predict(self, observed: Track, scene: Scene | None = None,
                t_now: float | None = None) -> PredictionSet:
        """Predict the set of futures of an observed track (Algorithm 1).

        The batch of one of :meth:`predict_batch`.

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

    def source_log_likelihoods(self, observed: Track, scene: Scene | None = None) -> np.ndarray:
        """``log P(t' | GP^uni_k)`` for every atom ``k``: ``(K,)`` (``-inf`` without a pattern)."""
        with torch.inference_mode():
            _, _, (ll, _) = self._observe_sources([observed], scene, None, torch.float64,
                                                  "cpu", 64.0)
        return ll[0].numpy()

    def gp_bank(self, dtype: torch.dtype = torch.float64,
                device: str | torch.device = "cpu", variance: str = "exact",
                rank: int | None = None) -> GPBank:
        """The fitted patterns as one :class:`~bayes_casnsc.patterns.GPBank` (built once per
        dtype, device, variance mode and rank, then cached; :meth:`clear_cache` drops it)."""
        return self._bank_state(dtype, device, variance, rank)[0]

    def clear_cache(self) -> None:
        """Drop the cached GP banks (they are rebuilt on the next prediction)."""
        self.__dict__.pop("_bank_cache", None)

    def _bank_state(self, dtype: torch.dtype, device: str | torch.device,
                    variance: str = "exact", rank: int | None = None
                    ) -> tuple[GPBank, dict, list[int], GPEntries]:
        """The bank, the bank index of each pattern ``(i, j)``, the atoms with a unitary
        pattern and their entries (gathered once)."""
        self._check_fitted()
        cache = self.__dict__.setdefault("_bank_cache", {})
        key = (dtype, str(torch.device(device)), variance, rank)
        if key not in cache:
            keys = sorted(self.gps_)
            bank = GPBank([self.gps_[k] for k in keys], dtype=dtype, device=device,
                          variance=variance, rank=rank)
            index = {k: g for g, k in enumerate(keys)}
            uni = [k for k in range(self.n_atoms_) if (k, k) in self.gps_]
            cache[key] = (bank, index, uni, bank.subset([index[(k, k)] for k in uni]))
        return cache[key]

    def _observe_sources(self, observed_tracks, scene, t_now, dtype, device, memory_mb,
                         lap=lambda name: None, variance="exact", rank=None):
        """Stages 1-2: the bank state, the observation, and the source log likelihoods
        ``(P, K)`` with the unitary patterns' latent variances at the last samples ``(K_u, P,
        2)`` (:func:`~.batch.source_log_likelihoods`)."""
        self._check_fitted()
        fs = get_feature_set(self.feature_set)
        if fs.needs_scene and scene is None:
            raise ParameterError(f"feature set {fs.name!r} needs a scene to predict; got None")
        if isinstance(observed_tracks, Track):
            raise ParameterError("predict_batch takes a sequence of Tracks; use predict for one")
        check_scene(self, scene)
        state = self._bank_state(dtype, device, variance, rank)
        bank, _, uni_k, uni = state
        obs = B.observe(observed_tracks, fs, scene, t_now, dt=self.dt, obs_s=self.obs_s,
                        min_speed=self.min_speed, dtype=dtype, device=bank.device,
                        heading_prior=self._heading_prior, speed_rule=self.rollout_rule)
        lap("observed_s")
        return state, obs, B.source_log_likelihoods(uni, uni_k, self.n_atoms_, obs, memory_mb)

    @torch.inference_mode()
    def predict_batch(self, observed_tracks: Sequence[Track], scene: Scene | None = None,
                      t_now: Sequence[float] | float | None = None, *,
                      device: str | torch.device = "cpu", dtype: torch.dtype = torch.float64,
                      memory_mb: float = 64.0, variance: str = "exact",
                      variance_rank: int | None = None) -> BatchPrediction:
        """Predict many pedestrians at once: one tensor program for all candidates.

        Parameters
        ----------
        observed_tracks : sequence of ``P`` Tracks, each at least ``obs_s`` long
        scene : Scene, required by context feature sets (one scene for the batch)
        t_now : prediction times ``(P,)`` or one float (default: each track's last time)
        device : torch device of the computation (``"cuda"`` when available)
        dtype : float64 (default) or float32
        memory_mb : budget for the largest intermediate of the likelihood stages
        variance : ``"exact"`` (default) GP predictive variances, or ``"fast"``: a low-rank
            cache of each GP's inverse kernel matrix built with the bank
            (:class:`~bayes_casnsc.patterns.GPBank`; its error against the exact path is in
            the benchmark's ``fast_variance`` figures)
        variance_rank : rank of the fast cache (default
            :data:`~bayes_casnsc.patterns.bank.DEFAULT_FAST_RANKS` of its scheme)

        Returns
        -------
        BatchPrediction with ``paths (P, J, H, 2)``, ``std (P, J, H)``, ``weights (P, J)``
        and ``mask (P, J)``, ``J`` the largest number of candidates in the batch. Runs under
        ``torch.inference_mode()``; the returned tensors are inference tensors (clone them
        to use them in autograd).
        """
        t_start = time.perf_counter()
        timing: dict[str, float] = {}

        def lap(name: str) -> None:
            timing[name] = time.perf_counter() - t_start - sum(timing.values())

        (bank, gidx, _, uni), obs, (ll_src, var_last) = self._observe_sources(
            observed_tracks, scene, t_now, dtype, device, memory_mb, lap, variance,
            variance_rank)  # ll_src (P, K)
        k_hat = ll_src.argmax(1).cpu().numpy()
        lap("source_s")
        rows, slot, ent, sped = self._entry_rows(bank, gidx, k_hat, ll_src)
        rows = rows.with_log_prior(self._row_log_prior(rows, obs, scene))
        ped_t = torch.as_tensor(sped, device=bank.device)
        valid = torch.as_tensor(slot >= 0, device=bank.device)
        ll_e = B.candidate_log_likelihoods(ent, ped_t, valid, obs, memory_mb)  # (E, c)
        lap("candidates_s")
        kw = dict(dtype=dtype, device=bank.device)
        H = int(round(self.horizon_s / self.dt))
        paths_e, std_e = self._rollout(ent, obs, sped, scene, memory_mb)
        spread = self.spread_rule
        if spread == "training":
            if self.speed_std_ is None or len(self.speed_std_) != H:
                raise ParameterError(
                    "speed_spread='training' reads the spread fitted with the model "
                    f"(speed_std_ {None if self.speed_std_ is None else len(self.speed_std_)} "
                    f"steps, the horizon has {H}): refit after changing speed_spread or "
                    "horizon_s")
            std_e = with_speed_spread(std_e, torch.as_tensor(self.speed_std_, **kw))
        elif spread == "observed":
            t = torch.as_tensor(self.dt * np.arange(1, H + 1), **kw)
            std_e = with_speed_spread(std_e, observed_speed_spread(
                torch.as_tensor(obs.pace_change[sped], **kw), t))  # (E, c, H)
        lap("rollout_s")
        pred = B.assemble(rows, slot, paths_e, std_e, ll_e, obs, k_hat, ll_src,
                          temperature=self.temperature_, std_scale=self.std_scale_, dt=self.dt,
                          H=H, timing=timing)
        if self.behaviour_model_ is not None:
            agree = None
            if self.behaviour_model_.pattern_agreement:
                agree = pattern_agreement(obs.xy, pred.paths[:, :, -1].cpu().numpy(),
                                          pred.weights.cpu().numpy(), self.dt)  # (P,)
            pred = B.with_behaviours(
                pred, self.behaviour_model_.predict(obs.xy, obs.t_now, scene,
                                                    pattern_agreement=agree),
                self.temperature_)
            lap("behaviours_s")
        if self.merge_duplicates is not None:
            _check_merge_level(self.merge_duplicates)  # may be set after the fit
            pred = merge_candidates(pred, self.merge_duplicates)
            lap("merge_s")
        if self.novelty_ is not None:
            ell, sup = observation_scores(uni, ll_src, obs, var_last)  # (P,), (P,)
            pred = dataclasses.replace(pred, novelty=torch.as_tensor(ell),
                                       support=torch.as_tensor(sup),
                                       novel=torch.as_tensor(self.novelty_.flags(ell, sup)))
        timing["total_s"] = time.perf_counter() - t_start
        return pred

    def _entry_rows(self, bank, gidx, k_hat: np.ndarray, ll_src: torch.Tensor):
        """Stage 3's layout: the candidate rows of the sources (``k_hat (P,)``, with the
        source posterior ``ll_src (P, K)`` when it is marginalised), their entries in the
        bank and the pedestrian of each entry slot ``(E, c)`` (:func:`~.batch.entry_layout`;
        the log prior is not set)."""
        sources = source_sets(k_hat, ll_src, self.temperature_,
                              self.transition_model_ is not None and self.marginalize_source)
        rows = candidate_rows(sources, self.candidates, gidx)
        entry_gp, slot = entry_layout(rows.gp)  # (E,), (E, c)
        sped = rows.ped[np.where(slot >= 0, slot, 0)]  # (E, c) pedestrian of each slot
        return rows, slot, bank.subset(entry_gp, gather=False), sped

    def _rollout(self, ent, obs: B.Observation, sped: np.ndarray, scene: Scene | None,
                 memory_mb: float, variances: bool = True):
        """Stage 4: :func:`~.rollout.rollout_entries` of the entries from each slot's
        pedestrian ``sped (E, c)``: paths ``(E, c, H, 2)`` and std ``(E, c, H)`` (None
        without ``variances``)."""
        kw = dict(dtype=obs.X.dtype, device=ent.C.device)
        program = get_feature_set(self.feature_set).batch_program(
            scene, obs.t_now, obs.X.dtype, ent.C.device)
        return rollout_entries(
            ent, program, torch.as_tensor(obs.xy[:, -1][sped], **kw),
            torch.as_tensor(sped, device=ent.C.device), torch.as_tensor(obs.speed[sped], **kw),
            torch.as_tensor(obs.start[sped], **kw), int(round(self.horizon_s / self.dt)),
            self.dt, memory_mb, heading_prior=self._heading_prior, variances=variances)

    @torch.inference_mode()
    def _pattern_paths(self, observed_tracks: Sequence[Track], scene: Scene | None,
                       t_now: Sequence[float], memory_mb: float = 64.0) -> list[np.ndarray]:
        """The paths of each pedestrian's pattern candidates, ``(J_p, H, 2)`` each, as
        :meth:`predict_batch` rolls them out, without what only their weights and spreads
        need (the candidates' likelihoods and priors, the rollout's variances): the paths
        that the behaviour labels compare (:func:`~bayes_casnsc.behaviours.labels.
        behaviour_labels`)."""
        (bank, gidx, _, _), obs, (ll_src, _) = self._observe_sources(
            observed_tracks, scene, t_now, torch.float64, "cpu", memory_mb)
        rows, slot, ent, sped = self._entry_rows(bank, gidx, ll_src.argmax(1).cpu().numpy(),
                                                 ll_src)
        paths_e, _ = self._rollout(ent, obs, sped, scene, memory_mb, variances=False)
        e_idx, c_idx = np.nonzero(slot >= 0)
        r = slot[e_idx, c_idx]
        order = np.lexsort((rows.slot[r], rows.ped[r]))  # by pedestrian, then slot
        flat = paths_e[torch.as_tensor(e_idx[order]), torch.as_tensor(c_idx[order])].numpy()
        bounds = np.searchsorted(rows.ped[r][order], np.arange(len(obs) + 1))  # (P + 1,)
        return [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:])]

    def _row_log_prior(self, rows, obs: B.Observation, scene: Scene | None) -> np.ndarray:
        """Count prior (paper) or Bayesian posterior predictive (B-CASNSC) of each row, the
        context read at the last observed position and ``t_now``."""
        if self.transition_model_ is None:
            return count_row_log_prior(rows, self.transitions_, self.ends_, self.count_prior)
        phi, _ = transition_context(obs.xy[:, -1], obs.t_now, scene, self.transition_features)
        return bayes_row_log_prior(rows, self.transition_model_, phi)

    def compare_transition_models(self, tracks: Any, scene: Scene,
                                  feature_sets: Any = None, config: Any = None):
        """PSIS-LOO comparison (``arviz.compare``) of Bayesian transition models with different
        context features on this model's segmentation of its training ``tracks``
        (:func:`~bayes_casnsc.transitions.compare_feature_sets`; default: counts only,
        signals, signals and curbs). Pass the tracks the model was fitted on.

        Returns
        -------
        (table, models) : the comparison DataFrame (best first) and the fitted models
        """
        from ..transitions import compare_feature_sets
        from ..transitions.comparison import DEFAULT_FEATURE_SETS
        from .fitting import prepare_tracks

        self._check_fitted()
        check_instance("scene", scene, Scene)
        tracks = prepare_tracks(tracks, self.dt, self.min_segment)
        if len(tracks) != len(self.labels_) or any(
                len(tr) != len(lab) for tr, lab in zip(tracks, self.labels_)):
            raise ParameterError(f"pass the {len(self.labels_)} tracks the model was fitted on "
                                 f"(got {len(tracks)} usable tracks that do not match its "
                                 "segmentation)")
        return compare_feature_sets(tracks, self.labels_, scene, self._candidate_support(),
                                    feature_sets or DEFAULT_FEATURE_SETS,
                                    config or self.transition_config)

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike) -> Path:
        """Write the fitted model to ``path`` (see :mod:`~bayes_casnsc.casnsc.persistence`)."""
        self._check_fitted()
        return save_model(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> CASNSC:
        """Load a model written by :meth:`save` (custom feature sets must be registered first)."""
        return load_model(cls, path)
