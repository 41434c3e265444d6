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
from ..data.tracks import TrackSet
from ..exceptions import DataWarning
from ..features import get_feature_set
from ..scene.scene import Scene
from .params import behaviour_context

__all__ = ["HeldOutPatterns", "fit_behaviours"]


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

    def paths(self, cases: Sequence) -> list[np.ndarray | None]:
        """Per case (a window of :attr:`tracks`), the ``(J_n, H, 2)`` pattern candidates of
        the inner model that did not see its track
        (:meth:`~.predictor.Predictor.pattern_paths`; one batch per inner model), None for a
        case of no held-out track."""
        out: list = [None] * len(cases)
        for model, val in self.held_out:
            ids = set(val.ids)
            idx = [i for i, c in enumerate(cases) if c.track_id in ids]
            if not idx:
                continue
            paths = model.pattern_paths([cases[i].window.observed for i in idx], self.scene,
                                        [cases[i].window.t_now for i in idx])
            for i, p in zip(idx, paths):
                out[i] = p
        return out


def fit_behaviours(params: Mapping[str, Any], plan: Any, tracks: TrackSet,
                   scene: Scene | None, held_out: Sequence[tuple[object, TrackSet]]
                   ) -> BehaviourModel:
    """The behaviour categorical of the estimator parameters ``params`` and ``plan``
    (:class:`~.params.FitPlan`), its rollouts fitted on ``tracks``, its windows labelled on
    the held-out tracks against the patterns of the inner model that did not see them
    (:class:`HeldOutPatterns`; every training window by the behaviours alone when there is
    no held-out model)."""
    fs = get_feature_set(params["feature_set"])
    context = behaviour_context(params["behaviour_context"], fs.needs_scene)
    rule = params["behaviour_labels"]
    if rule != "closest" and not held_out:
        warnings.warn(f"behaviour_labels={rule!r} labels windows against the held-out "
                      "models' candidates, and these training tracks were too few to hold "
                      "any out: the windows are labelled by the behaviours alone",
                      DataWarning, stacklevel=3)
    return BehaviourModel(
        plan.behaviours, context, params["transition_config"], dt=params["dt"],
        obs_s=params["obs_s"], horizon_s=params["horizon_s"],
        select_context=isinstance(params["behaviour_context"], str) and bool(context),
        seed=params["seed"], label_rule=rule).fit(
            tracks, scene, HeldOutPatterns(held_out, scene) if held_out else None)
