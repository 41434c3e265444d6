r"""The behaviour categorical: ``p(keep | c)``, ``p(wait | c)``, ``p(left | c)``,
``p(right | c)`` and ``p(pattern | c)``.

For a window with features ``x`` (:mod:`.features`, standardised with the training mean and
std: ``phi = (x - m) / s``) the categories ``(behaviours..., pattern)`` have the
probabilities of the Pyro model of :mod:`bayes_casnsc.transitions.model` with one source,

.. math::

    p(b \mid c) = \mathrm{softmax}_b\bigl(b_b + w_b \cdot \phi(c)\bigr),

biases around the log smoothed label counts, context weights with pooled per-feature scales
(:class:`~bayes_casnsc.transitions.BayesianTransitionModel`), fitted by SVI on every window
of the training tracks with its ground-truth label (:mod:`.labels`). The predictive is the
posterior mean over draws, so the probabilities are those of held-out labels, not a gate set
by hand. A prediction set gives the behaviours their probability and the motion patterns'
candidates ``p(pattern | c)`` times their own weights.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..base import Estimator
from ..data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, DEFAULT_OBS_S, as_trackset
from ..exceptions import DataError
from ..kinematics import chord_velocity
from ..scene.scene import Scene
from ..transitions import BayesianTransitionModel, TransitionModelConfig
from ..validation import check_bool, check_choice, check_instance, check_number
from .features import feature_names, window_features
from .labels import LABEL_RULES, PATTERN, behaviour_labels, check_behaviours, training_windows
from .rollouts import (
    TurnProfile,
    WaitProfile,
    fit_turn_profile,
    fit_wait_profile,
    keep_paths,
    residual_std,
    turn_paths,
    wait_paths,
)
from .selection import CONTEXT_FOLDS, choose_context, fit_categorical, held_out_proba, log_scores

__all__ = ["BEHAVIOUR_ATOMS", "BehaviourPrediction", "BehaviourModel", "PatternPaths"]

#: The ``atoms`` code of each behaviour's candidate in a prediction set (``-1`` is padding
#: or "not atom-based").
BEHAVIOUR_ATOMS = {"keep": -2, "wait": -3, "left": -4, "right": -5}
#: The turn behaviours and the sign of their turn (left: counter-clockwise).
TURN_SIGN = {"left": 1.0, "right": -1.0}


def _turns(behaviours: Sequence[str]) -> bool:
    """Whether ``behaviours`` include a turn (its rollouts, profile and signed turn)."""
    return bool(set(TURN_SIGN) & set(behaviours))


class PatternPaths(Protocol):
    """The held-out pattern candidates the labels compare (the predictor's
    :class:`~bayes_casnsc.casnsc.heldout.HeldOutPatterns`).

    Attributes
    ----------
    tracks : TrackSet, the tracks whose windows train the categorical
    """

    tracks: Any

    def paths(self, cases: Sequence) -> list:
        """Per case (windows of :attr:`tracks`), the ``(J_n, H, 2)`` pattern candidates of a
        model that did not see its track (None where none did)."""


@dataclass(frozen=True, eq=False)
class BehaviourPrediction:
    """The behaviours of ``P`` windows.

    Attributes
    ----------
    proba : (P, C) array, ``p(category | c)`` over ``categories`` (behaviours, then pattern)
    paths : (P, B, H, 2) array, the behaviours' rollouts (``B = C - 1``)
    std : (P, B, H) array, their positional std
    atoms : (B,) int array, :data:`BEHAVIOUR_ATOMS` of each behaviour
    categories : tuple of C str
    """

    proba: np.ndarray
    paths: np.ndarray
    std: np.ndarray
    atoms: np.ndarray
    categories: tuple[str, ...]


class BehaviourModel(Estimator):
    """Keep going, waiting and turning as categories beside the motion patterns
    (scikit-learn style).

    Parameters
    ----------
    behaviours : sequence of names from ``("keep", "wait", "left", "right")``
    context : transition context groups the categorical also reads (``("signals",
        "curbs")``; needs a scene), or ``()`` for the kinematic features only
    config : TransitionModelConfig or None (defaults), the Pyro model's inference settings
    dt, obs_s, horizon_s : float, the predictor's step, observation and horizon (s)
    select_context : bool, choose between ``context`` and the observed motion alone on the
        labelled windows (the one-standard-error rule on cross-fitted log scores,
        :mod:`.selection`) instead of always reading ``context``
    label_rule : how a label window is labelled against the held-out pattern candidates,
        ``"closest"`` (default) or ``"behaviours first"`` (:data:`~.labels.LABEL_RULES`)
    cross_fit : bool, keep the cross-fitted probabilities of every held-out window in
        ``held_out_proba_`` (the folds of ``select_context``, fitted once more when it does
        not run), for a correction fitted on held-out windows
        (:mod:`~bayes_casnsc.casnsc.intent_calibration`)

    Attributes (after :meth:`fit`)
    ------------------------------
    categories_ : tuple, ``behaviours + ("pattern",)``
    context_ : tuple, the context groups the categorical reads (``context``, or the choice of
        ``select_context``)
    context_scores_ : dict, the held-out figures of ``select_context``'s options (empty
        without it; :class:`~.selection.ContextChoice`)
    feature_names_ : tuple of str
    feature_mean_, feature_scale_ : (p,) arrays, the standardisation
    categorical_ : BayesianTransitionModel, one source ``0`` over the categories
    keep_std_ : (H,) array, the keep rollout's std (RMS residual of the ``keep`` windows)
    wait_ : WaitProfile, the wait rollout's ``tau`` (fitted on the ``stopping`` windows) and
        std (RMS residual of the ``wait`` windows)
    turn_ : TurnProfile or None (no turn behaviour), the turn rollouts' angle and time
        constant (fitted on the ``turning`` windows) and std (RMS residual of the windows
        labelled ``left`` or ``right``)
    label_counts_ : dict category -> number of labelled windows
    n_windows_ : int, labelled windows the categorical was fitted on
    n_unlabelled_ : int, label windows left out (no candidate correct)
    label_source_ : ``"held-out patterns"`` or ``"behaviours only"``
    held_out_proba_ : (N, C) array or None, with ``cross_fit`` and ``held_out``: the
        cross-fitted ``p(category | c)`` of every window of ``held_out.tracks``
        (:func:`~.labels.training_windows` order, unlabelled ones included;
        :func:`~.selection.held_out_proba`); None otherwise, and after loading (it is not
        saved)
    """

    def __init__(self, behaviours: Sequence[str] = ("keep", "wait"),
                 context: Sequence[str] = (), config: TransitionModelConfig | None = None,
                 dt: float = DEFAULT_DT, obs_s: float = DEFAULT_OBS_S,
                 horizon_s: float = DEFAULT_FUTURE_S, select_context: bool = False,
                 seed: int = 0, label_rule: str = "closest", cross_fit: bool = False):
        self.behaviours = behaviours
        self.cross_fit = cross_fit
        self.label_rule = label_rule
        self.select_context = select_context
        self.seed = seed
        self.context = context
        self.config = config
        self.dt = dt
        self.obs_s = obs_s
        self.horizon_s = horizon_s

    def _is_fitted(self) -> bool:
        return hasattr(self, "categorical_")

    @property
    def _H(self) -> int:
        return int(round(self.horizon_s / self.dt))

    def fit(self, tracks: Any, scene: Scene | None = None,
            held_out: PatternPaths | None = None) -> BehaviourModel:
        """Fit the rollouts on every window of ``tracks``, then the categorical on labelled
        windows.

        Parameters
        ----------
        tracks : TrackSet or list of Track, the windows of the rollouts' ``tau`` and spreads
        scene : Scene, needed when ``context`` names groups
        held_out : PatternPaths or None: its ``tracks`` are the windows that train the
            categorical, labelled against its ``paths(cases)``, the pattern candidates of
            models that did not see them; windows where no candidate is correct are left out
            (:func:`~.labels.behaviour_labels`). Without it the categorical is trained on
            the windows of ``tracks``, labelled by the behaviours alone.

        Returns
        -------
        self
        """
        behaviours = check_behaviours(self.behaviours)
        for name in ("dt", "obs_s", "horizon_s"):
            check_number(name, getattr(self, name))
        check_instance("config", self.config, TransitionModelConfig, allow_none=True)
        check_choice("label_rule", self.label_rule, LABEL_RULES)
        check_bool("cross_fit", self.cross_fit)
        context = tuple(self.context)
        if context and scene is None:
            raise DataError(f"the behaviour context {context} needs a scene; pass one or "
                            "context=()")
        cases = training_windows(as_trackset(tracks), self.obs_s, self.horizon_s, self.dt)
        if not cases:
            raise DataError(
                f"no training window of {self.obs_s} + {self.horizon_s} s: the behaviours "
                "need tracks at least that long (or leave them out: behaviours=())")
        H = self._H
        xy = np.stack([c.window.observed.xy for c in cases])  # (N, n, 2)
        t_now = np.array([c.window.t_now for c in cases])
        fut = np.stack([c.window.future.xy for c in cases])  # (N, H, 2)
        p0, v = xy[:, -1], chord_velocity(xy, self.dt)
        keep = keep_paths(p0, v, H, self.dt)
        cv_hit = behaviour_labels(cases, keep[:, None]) == 0  # (N,)
        stop = np.array([c.stratum == "stopping" for c in cases])
        keep_std = residual_std(keep[cv_hit & ~stop], fut[cv_hit & ~stop])
        stops = fit_wait_profile(p0[stop], v[stop], fut[stop], self.dt, keep_std)
        tau = stops.tau
        turning = np.array([c.stratum == "turning" for c in cases])
        turn = (fit_turn_profile(p0[turning], v[turning], fut[turning], self.dt, keep_std)
                if _turns(behaviours) else None)
        cats = behaviours + (PATTERN,)
        rolled = self._rollouts(xy, behaviours, tau, turn)
        labels = behaviour_labels(cases, rolled)
        self.keep_std_, self.wait_ = self._spreads(labels, behaviours, keep, keep_std,
                                                   wait_paths(p0, v, H, self.dt, tau), fut,
                                                   stop, stops)
        self.turn_ = self._turn_spread(labels, behaviours, rolled, fut, turn)
        lab_cases = cases
        if held_out is not None:
            lab_cases = training_windows(as_trackset(held_out.tracks), self.obs_s,
                                         self.horizon_s, self.dt)
        if held_out is not None and lab_cases:
            xy = np.stack([c.window.observed.xy for c in lab_cases])
            t_now = np.array([c.window.t_now for c in lab_cases])
            labels = behaviour_labels(lab_cases, self._rollouts(xy, behaviours, tau, turn),
                                      held_out.paths(lab_cases), self.label_rule)
            self.label_source_ = "held-out patterns"
        else:
            self.label_source_ = "behaviours only"
        use = labels >= 0
        self.n_unlabelled_ = int((~use).sum())
        if not use.any():
            raise DataError("no labelled window: no candidate is correct on any label window")
        track_all = np.unique([str(c.track_id) for c in lab_cases], return_inverse=True)[1]
        xy_all, t_all = xy, t_now
        lab_cases = [c for c, u in zip(lab_cases, use) if u]
        labels, xy, t_now, track = labels[use], xy[use], t_now[use], track_all[use]
        signed = _turns(behaviours)
        cross_fit = self.cross_fit and held_out is not None

        def held(o: tuple) -> tuple[np.ndarray, np.ndarray]:
            X_all = window_features(xy_all, t_all, self.dt, scene, o, signed)
            p_lab, p_other = held_out_proba(
                X_all[use], labels, track, feature_names(o, signed), len(cats), self.config,
                CONTEXT_FOLDS, self.seed, X_all[~use], track_all[~use])
            p = np.empty((len(use), len(cats)))
            p[use], p[~use] = p_lab, p_other
            return X_all[use], p

        self.context_scores_ = {}
        self.held_out_proba_ = None
        if self.select_context and context:
            options = [(), context]
            fits = [held(o) for o in options]
            scores = [log_scores(p[use], labels) for _, p in fits]
            choice = choose_context(options, scores, track)
            context, self.context_scores_ = choice.chosen, choice.scores
            X, p = fits[options.index(context)]
            if cross_fit:
                self.held_out_proba_ = p
        elif cross_fit:
            X, self.held_out_proba_ = held(context)
        else:
            X = window_features(xy, t_now, self.dt, scene, context, signed)
        self.context_ = context
        names = feature_names(context, signed)
        self.categorical_, self.feature_mean_, self.feature_scale_ = fit_categorical(
            X, labels, track, names, len(cats), self.config)
        self.categories_ = cats
        self.feature_names_ = names
        self.label_counts_ = {c: int(np.sum(labels == i)) for i, c in enumerate(cats)}
        self.n_windows_ = len(lab_cases)
        return self

    def _spreads(self, labels, behaviours, keep, keep_std, wait, fut, stop, stops):
        """The keep and wait rollouts' std from the windows where each is the correct
        behaviour (the ground truth only), and the wait profile."""
        is_b = {b: labels == i for i, b in enumerate(behaviours)}
        keep_s = (residual_std(keep[is_b["keep"]], fut[is_b["keep"]], keep_std)
                  if "keep" in is_b else keep_std)
        w = is_b.get("wait", stop)
        return keep_s, WaitProfile(tau=float(stops.tau),
                                   std=residual_std(wait[w], fut[w], keep_s),
                                   n_tau=stops.n_tau, n_std=int(w.sum()))

    @staticmethod
    def _turn_spread(labels, behaviours, rolled, fut, turn: TurnProfile | None
                     ) -> TurnProfile | None:
        """The turn profile with the std of the windows whose correct behaviour is a turn
        (each with its own turn's rollout); the profile's own std below a few of them."""
        if turn is None:
            return None
        idx = [i for i, b in enumerate(behaviours) if b in TURN_SIGN]
        hit = np.isin(labels, idx)
        paths = rolled[hit, labels[hit]] if hit.any() else rolled[:0, 0]
        return TurnProfile(turn.angle_deg, turn.tau, residual_std(paths, fut[hit], turn.std),
                           turn.n_fit, int(hit.sum()))

    def _rollouts(self, xy: np.ndarray, behaviours: Sequence[str], tau: float,
                  turn: TurnProfile | None = None) -> np.ndarray:
        """The rollouts ``(N, B, H, 2)`` of ``behaviours`` from observed ``xy (N, n, 2)``."""
        p0, v, H = xy[:, -1], chord_velocity(xy, self.dt), self._H
        paths = []
        for b in behaviours:
            if b == "keep":
                paths.append(keep_paths(p0, v, H, self.dt))
            elif b == "wait":
                paths.append(wait_paths(p0, v, H, self.dt, tau))
            else:
                paths.append(turn_paths(p0, v, H, self.dt, TURN_SIGN[b] * turn.angle_deg,
                                        turn.tau))
        return np.stack(paths, 1) if paths else np.zeros((len(xy), 0, H, 2))

    def _standardise(self, X: np.ndarray) -> np.ndarray:
        return (X - self.feature_mean_) / self.feature_scale_

    def predict(self, xy: np.ndarray, t_now: np.ndarray, scene: Scene | None = None
                ) -> BehaviourPrediction:
        """The categories' probabilities and the behaviours' rollouts of ``P`` windows.

        Parameters
        ----------
        xy : (P, n, 2) observed positions (uniform step ``dt``); t_now : (P,) times
        scene : Scene, when the model reads context

        Returns
        -------
        BehaviourPrediction
        """
        self._check_fitted()
        xy = np.asarray(xy, dtype=np.float64)
        t_now = np.asarray(t_now, dtype=np.float64).reshape(-1)
        behaviours = self.categories_[:-1]
        X = window_features(xy, t_now, self.dt, scene, self.context_, _turns(behaviours))
        proba = self.categorical_.predict_proba(0, self._standardise(X))  # (P, C)
        spread = {"keep": self.keep_std_, "wait": self.wait_.std}
        if self.turn_ is not None:
            spread.update(left=self.turn_.std, right=self.turn_.std)
        std = [np.broadcast_to(spread[b], (len(xy), self._H)) for b in behaviours]
        return BehaviourPrediction(
            proba=proba, paths=self._rollouts(xy, behaviours, self.wait_.tau, self.turn_),
            std=np.stack(std, 1) if std else np.zeros((len(xy), 0, self._H)),
            atoms=np.array([BEHAVIOUR_ATOMS[b] for b in behaviours], dtype=np.int64),
            categories=self.categories_)

    # ------------------------------------------------------------------ persistence
    def to_state(self) -> dict:
        """The fitted model as plain values and tensors (``torch.load(weights_only=True)``)."""
        self._check_fitted()
        return {"behaviours": list(self.behaviours), "context": list(self.context),
                "select_context": bool(self.select_context), "seed": int(self.seed),
                "context_chosen": list(self.context_),
                "context_scores": {k: dict(v) for k, v in self.context_scores_.items()},
                "dt": self.dt, "obs_s": self.obs_s, "horizon_s": self.horizon_s,
                "categorical": self.categorical_.to_state(),
                "feature_mean": self.feature_mean_.tolist(),
                "feature_scale": self.feature_scale_.tolist(),
                "keep_std": self.keep_std_.tolist(),
                "wait": [self.wait_.tau, self.wait_.std.tolist(), self.wait_.n_tau,
                         self.wait_.n_std],
                "turn": None if self.turn_ is None else [
                    self.turn_.angle_deg, self.turn_.tau, self.turn_.std.tolist(),
                    self.turn_.n_fit, self.turn_.n_std],
                "label_counts": [[k, v] for k, v in self.label_counts_.items()],
                "n_windows": self.n_windows_, "n_unlabelled": self.n_unlabelled_,
                "label_source": self.label_source_}

    @classmethod
    def from_state(cls, state: dict) -> BehaviourModel:
        """Rebuild a model written by :meth:`to_state`."""
        for gone in ("pattern_scores", "pattern_agreement"):
            if state.get(gone):
                raise DataError(f"this behaviour model reads the patterns' {gone[8:]}, an "
                                "input measured and removed in bayes_casnsc 0.1 (it did not "
                                "improve the predictions); refit the model")
        cat = BayesianTransitionModel.from_state(state["categorical"])
        model = cls(behaviours=tuple(state["behaviours"]), context=tuple(state["context"]),
                    config=cat.config, dt=state["dt"], obs_s=state["obs_s"],
                    horizon_s=state["horizon_s"],
                    select_context=bool(state.get("select_context", False)),
                    seed=int(state.get("seed", 0)))
        model.categorical_ = cat
        model.context_ = tuple(state.get("context_chosen", state["context"]))
        model.context_scores_ = {str(k): dict(v) for k, v in
                                 state.get("context_scores", {}).items()}
        model.feature_mean_ = np.asarray(state["feature_mean"], dtype=np.float64)
        model.feature_scale_ = np.asarray(state["feature_scale"], dtype=np.float64)
        model.keep_std_ = np.asarray(state["keep_std"], dtype=np.float64)
        tau, std, n_tau, n_std = state["wait"]
        model.wait_ = WaitProfile(float(tau), np.asarray(std, dtype=np.float64), int(n_tau),
                                  int(n_std))
        turn = state.get("turn")
        model.turn_ = None if turn is None else TurnProfile(
            float(turn[0]), float(turn[1]), np.asarray(turn[2], dtype=np.float64),
            int(turn[3]), int(turn[4]))
        model.categories_ = check_behaviours(model.behaviours) + (PATTERN,)
        model.feature_names_ = feature_names(model.context_, _turns(model.categories_))
        model.label_counts_ = {str(k): int(v) for k, v in state["label_counts"]}
        model.n_windows_ = int(state["n_windows"])
        model.n_unlabelled_ = int(state["n_unlabelled"])
        model.label_source_ = str(state["label_source"])
        model.held_out_proba_ = None
        return model
