"""Training windows of the behaviour categorical and their labels, from the ground truth.

A window of a training track is labelled with the first of these that holds (only the
enabled behaviours are tried):

``wait``
    the window's stratum is ``stopping`` (true future mean speed below
    :data:`~bayes_casnsc.evaluation.protocols.STOP_SPEED`,
    :func:`~bayes_casnsc.evaluation.protocols.case_stratum`);
``keep``
    the constant-velocity rollout heads the right way: its end point lies within the
    accuracy threshold (40 deg) of the true end point, seen from ``p_0`` (the hit of
    :func:`~bayes_casnsc.evaluation.metrics.classification_accuracy`);
``pattern``
    otherwise: the pedestrian does something the current motion does not say (turns,
    starts, swerves), which the motion patterns are there for.

The rules are those of the evaluation (strata and accuracy), each kept in one place.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..data.tracks import TrackSet
from ..evaluation import metrics as M
from ..evaluation.protocols import Case, sliding_cases
from ..exceptions import ParameterError

__all__ = ["BEHAVIOURS", "PATTERN", "check_behaviours", "training_windows", "behaviour_labels", "WINDOW_STEP_S"]

#: The behaviours that can be enabled, in output order.
BEHAVIOURS = ("keep", "wait")
#: The name of the category "one of the motion patterns".
PATTERN = "pattern"
#: Step between training windows (s).
WINDOW_STEP_S = 0.5


def check_behaviours(behaviours: Sequence[str]) -> tuple[str, ...]:
    """``behaviours`` as a tuple in :data:`BEHAVIOURS` order, checked."""
    if isinstance(behaviours, str):
        behaviours = (behaviours,)
    try:
        names = tuple(behaviours)
    except TypeError:
        raise ParameterError(f"behaviours must be a sequence of names from {BEHAVIOURS}, "
                             f"got {behaviours!r}") from None
    bad = [b for b in names if b not in BEHAVIOURS]
    if bad or len(set(names)) != len(names):
        raise ParameterError(f"behaviours must be distinct names from {BEHAVIOURS}, got "
                             f"{behaviours!r}")
    return tuple(b for b in BEHAVIOURS if b in names)


def training_windows(tracks: TrackSet, obs_s: float, horizon_s: float, dt: float) -> list[Case]:
    """Every window of the training tracks, one each :data:`WINDOW_STEP_S`, standing
    pedestrians included (the categorical must learn when they stay)."""
    return sliding_cases(tracks, obs_s=obs_s, future_s=horizon_s, dt=dt,
                         step_s=WINDOW_STEP_S, min_speed=0.0)


def behaviour_labels(cases: Sequence[Case], keep_paths: np.ndarray,
                     behaviours: Sequence[str]) -> np.ndarray:
    """The label of each window: its index in ``behaviours + ("pattern",)``.

    Parameters
    ----------
    cases : N windows
    keep_paths : (N, H, 2), their constant-velocity rollouts
    behaviours : enabled behaviours (:data:`BEHAVIOURS` order)

    Returns
    -------
    (N,) int array
    """
    cats = tuple(behaviours) + (PATTERN,)
    if not cases:
        return np.zeros(0, dtype=np.int64)
    p0 = np.stack([c.window.observed.xy[-1] for c in cases])
    fut = np.stack([c.window.future.xy for c in cases])
    hit = M.classification_accuracy(keep_paths[:, None], np.ones((len(cases), 1)), p0, fut) > 50
    out = np.full(len(cases), cats.index(PATTERN), dtype=np.int64)
    if "keep" in cats:
        out[hit] = cats.index("keep")
    if "wait" in cats:
        out[np.array([c.stratum == "stopping" for c in cases])] = cats.index("wait")
    return out
