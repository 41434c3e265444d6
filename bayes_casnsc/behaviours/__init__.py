"""Behaviours beside the motion patterns: "keep going" and "wait at the curb".

The dictionary's candidates describe where a pedestrian goes *next* among the patterns seen
in training. Two hypotheses are missing from that set: keeping on with the current motion
(the constant-velocity rollout) and decelerating to a stop. This package adds them as
categories of a context-conditioned categorical (the Pyro model of
:mod:`bayes_casnsc.transitions`) over ``(behaviours..., "pattern")``, fitted on windows of the
training tracks labelled from their ground truth (:mod:`.labels`); the patterns' own weights
share the probability of ``"pattern"``.

- :mod:`.features`: the window features the categorical is conditioned on;
- :mod:`.rollouts`: the keep and wait rollouts and their spreads, fitted on data;
- :mod:`.labels`: the training windows and their labels;
- :mod:`.model`: :class:`BehaviourModel`, the fitted categorical with its rollouts.
"""

from .features import KINEMATIC_FEATURES, window_features
from .labels import BEHAVIOURS, PATTERN, behaviour_labels, training_windows
from .model import BEHAVIOUR_ATOMS, BehaviourModel, BehaviourPrediction
from .rollouts import WaitProfile, fit_wait_profile, keep_paths, residual_std, wait_paths

__all__ = ["KINEMATIC_FEATURES", "window_features", "BEHAVIOURS", "PATTERN", "behaviour_labels",
           "training_windows", "BEHAVIOUR_ATOMS", "BehaviourModel", "BehaviourPrediction",
           "WaitProfile", "fit_wait_profile", "keep_paths", "residual_std", "wait_paths"]
