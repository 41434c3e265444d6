"""Training windows of the behaviour categorical and their labels, from the ground truth.

A window is labelled by the rule that makes a candidate "correct" in the evaluation
(:func:`~bayes_casnsc.evaluation.metrics.correct_candidate`): among the candidates whose
rollout heads the right way (end point within 40 deg of the true end point, seen from
``p_0``), the one closest to the true future by modified Hausdorff distance. The candidates
are the behaviours' rollouts and the motion patterns' candidates of a model fitted *without*
the window's track (the estimator holds out a fifth of its training tracks), so that a
pattern is not right merely because it memorised the track; ``pattern`` when a pattern
candidate is correct. So the categorical's probability of a behaviour is the probability that
it is the correct candidate, which is what the calibration metrics score. Without pattern
candidates, ``pattern`` stands for "no behaviour heads the right way".

That is the rule ``"closest"``. The rule ``"behaviours first"`` (:data:`LABEL_RULES`) labels a
window with its closest correct behaviour whenever one is correct, and ``pattern`` only when
no behaviour is but a pattern candidate is: the simplest hypothesis that explains the window
(a pattern that reverts to keeping on, under the constant-velocity prior mean, is often a
little closer than keeping on itself, and the closest rule then credits the pattern).

The wait rollout's decay time is fitted on the windows whose stratum is ``stopping`` (true
future mean speed below :data:`~bayes_casnsc.evaluation.protocols.STOP_SPEED`,
:func:`~bayes_casnsc.evaluation.protocols.case_stratum`) before the labels are read.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..data.tracks import TrackSet
from ..evaluation import metrics as M
from ..evaluation.protocols import Case, sliding_cases
from ..exceptions import DataError
from ..validation import check_names

__all__ = ["BEHAVIOURS", "PATTERN", "check_behaviours", "training_windows", "behaviour_labels",
           "WINDOW_STEP_S", "LABEL_RULES"]

#: The behaviours that can be enabled, in output order.
BEHAVIOURS = ("keep", "wait", "left", "right")
#: The name of the category "one of the motion patterns".
PATTERN = "pattern"
#: Step between training windows (s).
WINDOW_STEP_S = 0.5
#: The rules that label a window (see the module docstring).
LABEL_RULES = ("closest", "behaviours first")


def check_behaviours(behaviours: Sequence[str]) -> tuple[str, ...]:
    """``behaviours`` as a tuple in :data:`BEHAVIOURS` order, checked."""
    names = check_names("behaviours", behaviours, BEHAVIOURS)
    return tuple(b for b in BEHAVIOURS if b in names)


def training_windows(tracks: TrackSet, obs_s: float, horizon_s: float, dt: float) -> list[Case]:
    """Every window of the training tracks, one each :data:`WINDOW_STEP_S`, standing
    pedestrians included (the categorical must learn when they stay)."""
    return sliding_cases(tracks, obs_s=obs_s, future_s=horizon_s, dt=dt,
                         step_s=WINDOW_STEP_S, min_speed=0.0)


def behaviour_labels(cases: Sequence[Case], paths: np.ndarray,
                     pattern_paths: Sequence[np.ndarray] | None = None,
                     rule: str = "closest") -> np.ndarray:
    """The label of each window: the index of its correct behaviour, ``B`` (pattern) or -1.

    The correct candidate (:func:`~bayes_casnsc.evaluation.metrics.correct_candidate`) is
    taken over the behaviours' rollouts and, when given, the window's pattern candidates (a
    model's predictions on tracks it was not fitted on): ``B`` then means that a pattern is
    correct and ``-1`` that no candidate is (such a window says nothing about which one to
    trust). Without ``pattern_paths``, ``B`` means that no behaviour heads the right way.

    Parameters
    ----------
    cases : N windows
    paths : (N, B, H, 2), the rollouts of the ``B`` enabled behaviours
    pattern_paths : N arrays ``(J_n, H, 2)``, optional
    rule : ``"closest"`` (the closest correct candidate of all) or ``"behaviours first"``
        (a correct behaviour before any pattern; :data:`LABEL_RULES`)

    Returns
    -------
    (N,) int array in ``[-1, B]``
    """
    if rule not in LABEL_RULES:
        raise ValueError(f"rule must be one of {LABEL_RULES}, got {rule!r}")
    paths = np.asarray(paths, dtype=np.float64)
    N, B = paths.shape[:2]
    if N == 0:
        return np.zeros(0, dtype=np.int64)
    p0 = np.stack([c.window.observed.xy[-1] for c in cases])
    fut = np.stack([c.window.future.xy for c in cases])
    if pattern_paths is None:
        if B == 0:
            return np.zeros(N, dtype=np.int64)
        idx = np.asarray(M.correct_candidate(paths, np.ones((N, B)), p0, fut)).reshape(N)
        return np.where(idx >= 0, idx, B).astype(np.int64)
    if len(pattern_paths) != N:
        raise DataError(f"{N} windows but {len(pattern_paths)} sets of pattern candidates")
    first = None
    if rule == "behaviours first" and B:
        first = np.asarray(M.correct_candidate(paths, np.ones((N, B)), p0, fut)).reshape(N)
    out = np.empty(N, dtype=np.int64)
    for n in range(N):
        if first is not None and first[n] >= 0:
            out[n] = first[n]
            continue
        cand = np.concatenate([paths[n], np.asarray(pattern_paths[n], dtype=np.float64)])
        i = int(M.correct_candidate(cand, np.ones(len(cand)), p0[n], fut[n]))
        out[n] = -1 if i < 0 else min(i, B)
    return out
