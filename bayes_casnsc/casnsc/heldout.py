"""The held-out pattern candidates that label the behaviour categorical's windows.

The behaviour categorical of B-CASNSC is trained on the windows of the held-out training
tracks, each labelled against the pattern candidates of the inner model that did not see its
track (:func:`~bayes_casnsc.behaviours.labels.behaviour_labels`). :class:`HeldOutPatterns` is
that one input: the inner models of :class:`~.selection.HeldOutSelector` (predicting with the
chosen rollout rule) and the tracks they held out, read by
:meth:`~bayes_casnsc.behaviours.BehaviourModel.fit` as a
:class:`~bayes_casnsc.behaviours.model.PatternPaths`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..behaviours import BehaviourModel
from ..behaviours.labels import training_windows
from ..data.tracks import TrackSet
from ..evaluation.intent import intent_class, intent_probabilities
from ..evaluation.protocols import MOVING_SPEED, observed_speed
from ..exceptions import DataError, DataWarning
from ..features import get_feature_set
from ..scene.scene import Scene
from .intent_calibration import IntentCalibration, fit_intent_calibration
from .params import behaviour_context
from .tempering import Tempering, tempered_weights

__all__ = ["HeldOutPatterns", "fit_behaviours", "held_out_intent"]


class HeldOutPatterns:
    """The pattern paths of held-out windows.

    Parameters
    ----------
    held_out : sequence of ``(Predictor, TrackSet)``, each inner model with the tracks it did
        not see (:attr:`~.selection.SelectionResult.held_out`)
    scene : Scene or None

    Attributes
    ----------
    tracks : TrackSet, every held-out track (the windows that train the categorical)
    """

    def __init__(self, held_out: Sequence[tuple[object, TrackSet]], scene: Scene | None):
        self.held_out = tuple(held_out)
        self.scene = scene
        self.tracks = TrackSet([tr for _, val in self.held_out for tr in val])

    def _by_model(self, cases: Sequence):
        """``(model, indices)`` of the cases of each inner model's held-out tracks."""
        for model, val in self.held_out:
            ids = set(val.ids)
            idx = [i for i, c in enumerate(cases) if c.track_id in ids]
            if idx:
                yield model, idx

    def sets(self, cases: Sequence, tempering: Tempering) -> list[tuple | None]:
        """Per case, the pattern candidates ``(paths (J_n, H, 2), weights (J_n,))`` of the
        inner model that did not see its track, the weights tempered with ``tempering``'s
        ``beta`` (:func:`~.tempering.tempered_weights`; one batch per inner model), None for
        a case of no held-out track."""
        out: list = [None] * len(cases)
        for model, idx in self._by_model(cases):
            b = model.predict_batch([cases[i].window.observed for i in idx], self.scene,
                                    [cases[i].window.t_now for i in idx])
            for n, i in enumerate(idx):
                m = b.mask[n].numpy()
                out[i] = (b.paths[n].numpy()[m],
                          tempered_weights(b.log_likelihoods[n].numpy()[m],
                                           b.log_prior[n].numpy()[m], tempering.temperature))
        return out

    def paths(self, cases: Sequence) -> list[np.ndarray | None]:
        """Per case (a window of :attr:`tracks`), the ``(J_n, H, 2)`` pattern candidates of
        the inner model that did not see its track
        (:meth:`~.predictor.Predictor.pattern_paths`; one batch per inner model), None for a
        case of no held-out track."""
        out: list = [None] * len(cases)
        for model, idx in self._by_model(cases):
            paths = model.pattern_paths([cases[i].window.observed for i in idx], self.scene,
                                        [cases[i].window.t_now for i in idx])
            for i, p in zip(idx, paths):
                out[i] = p
        return out


def fit_behaviours(params: Mapping[str, Any], plan: Any, tracks: TrackSet,
                   scene: Scene | None, held_out: Sequence[tuple[object, TrackSet]],
                   tempering: Tempering | None = None
                   ) -> tuple[BehaviourModel, IntentCalibration | None]:
    """The behaviour categorical of the estimator parameters ``params`` and ``plan``
    (:class:`~.params.FitPlan`), its rollouts fitted on ``tracks``, its windows labelled on
    the held-out tracks against the patterns of the inner model that did not see them
    (:class:`HeldOutPatterns`; every training window by the behaviours alone when there is
    no held-out model), and with ``params["calibrate_intent"]`` the intent correction fitted
    on the same held-out windows, their pattern weights tempered with ``tempering`` (None:
    untempered) (:func:`held_out_intent`; None without it or without
    held-out models)."""
    fs = get_feature_set(params["feature_set"])
    context = behaviour_context(params["behaviour_context"], fs.needs_scene)
    rule = params["behaviour_labels"]
    if rule != "closest" and not held_out:
        warnings.warn(f"behaviour_labels={rule!r} labels windows against the held-out "
                      "models' candidates, and these training tracks were too few to hold "
                      "any out: the windows are labelled by the behaviours alone",
                      DataWarning, stacklevel=3)
    patterns = HeldOutPatterns(held_out, scene) if held_out else None
    calibrate = bool(params["calibrate_intent"]) and patterns is not None
    bm = BehaviourModel(
        plan.behaviours, context, params["transition_config"], dt=params["dt"],
        obs_s=params["obs_s"], horizon_s=params["horizon_s"],
        select_context=isinstance(params["behaviour_context"], str) and bool(context),
        seed=params["seed"], label_rule=rule, cross_fit=calibrate).fit(tracks, scene, patterns)
    if not calibrate:
        return bm, None
    return bm, fit_intent_calibration(*held_out_intent(bm, patterns, tempering or Tempering(),
                                                        scene))


def held_out_intent(bm: BehaviourModel, patterns: HeldOutPatterns, tempering: Tempering,
                    scene: Scene | None) -> tuple[np.ndarray, np.ndarray]:
    r"""The intent probabilities and true classes of the held-out windows, each set as the
    estimator would predict it from models that did not see the window's track.

    The windows are those of ``patterns.tracks`` (:func:`~bayes_casnsc.behaviours.labels.
    training_windows`) whose pedestrian moves (observed chord speed at least
    :data:`~bayes_casnsc.evaluation.protocols.MOVING_SPEED`, the windows the ``sliding``
    protocol asks for). A window's set is the behaviours' rollouts with the cross-fitted
    categorical's probabilities (``bm.held_out_proba_``) and the held-out inner model's
    pattern candidates (:meth:`HeldOutPatterns.sets`, tempered with ``tempering``) sharing
    ``p(pattern)``, as :func:`~.batch.with_behaviours` composes them; its intent
    probabilities are :func:`~bayes_casnsc.evaluation.intent.intent_probabilities`, the
    truth :func:`~bayes_casnsc.evaluation.intent.intent_class` of the window's future.

    Returns
    -------
    proba : (N, 4) array; truth : (N,) int array (windows of no held-out model, and of
    standing pedestrians, left out)
    """
    cases = training_windows(patterns.tracks, bm.obs_s, bm.horizon_s, bm.dt)
    if bm.held_out_proba_ is None or len(bm.held_out_proba_) != len(cases):
        raise DataError("the behaviour model has no cross-fitted probabilities of these "
                        "windows: fit it with cross_fit=True and held_out=patterns")
    xy = np.stack([c.window.observed.xy for c in cases])  # (N, n, 2)
    t_now = np.array([c.window.t_now for c in cases])
    rolled = bm.predict(xy, t_now, scene).paths  # (N, B, H, 2)
    B = rolled.shape[1]
    duration = np.array([c.window.observed.duration for c in cases])
    moving = np.flatnonzero(observed_speed(xy, duration) >= MOVING_SPEED)
    proba, truth = [], []
    for n, s in zip(moving, patterns.sets([cases[n] for n in moving], tempering)):
        if s is None:
            continue
        cat = bm.held_out_proba_[n]  # (B + 1,)
        paths = np.concatenate([rolled[n], s[0]])
        weights = np.concatenate([cat[:B], cat[B] * s[1]])
        proba.append(intent_probabilities(xy[n], paths, weights, bm.dt))
        truth.append(intent_class(xy[n], cases[n].window.future.xy, bm.dt))
    return np.array(proba).reshape(-1, 4), np.array(truth, dtype=np.int64)
