"""Route-segment labels of the synthetic intersection.

Corners ``NE, NW, SW, SE`` have indices 0-3, arms ``l, r`` 0-1, crosswalks ``E, N, W, S`` 0-3.
Crossing direction 0 goes from corner ``j - 1`` to corner ``j`` over crosswalk ``j``
(counter-clockwise around the intersection), direction 1 the other way. Labels:

* ``approach(corner, arm)   = 2 * corner + arm``            (0-7)
* ``crossing(crosswalk, d)  = 8 + 2 * crosswalk + d``        (8-15)
* ``departure(corner, arm)  = 16 + 2 * corner + arm``        (16-23)

Every sample before the (first) decision (zone entry) is ``approach``; from the decision
sample on, a crossing route is ``crossing`` (waiting included) until the pedestrian passes
the far curb (the second decision); ``walk_on`` is ``departure`` of the start corner's other
arm from the decision sample on (the turn inside the zone belongs to the post-decision
segment). From the second decision sample on, ``continue`` and ``turn_away`` are
``departure`` of the far corner's collinear / other arm, and ``cross_other`` is ``crossing``
of the other crosswalk (waiting included) until it passes that crosswalk's far curb, then
``departure`` of the next corner's collinear arm. Label sequences are therefore
``approach -> departure`` (``walk_on``), ``approach -> crossing -> departure`` (``continue``,
``turn_away``) and ``approach -> crossing -> crossing -> departure`` (``cross_other``): 56
routes over the same 24 segments. :func:`segment_name` turns a label into text.
"""

from __future__ import annotations

import numpy as np

from ...exceptions import ParameterError
from .geometry import ARM_NAMES, CORNER_IDS, CROSSWALK_IDS

__all__ = ["N_SEGMENTS", "approach_label", "crossing_label", "departure_label", "segment_name"]

N_SEGMENTS = 24


def approach_label(corner: int, arm: int) -> int:
    """Label of the approach segment on ``arm`` (0 = l, 1 = r) of ``corner`` (0-3)."""
    return 2 * int(corner) + int(arm)


def crossing_label(crosswalk: int, direction: int) -> int:
    """Label of crossing ``crosswalk`` (0-3) in ``direction`` (0: from corner k-1 to k)."""
    return 8 + 2 * int(crosswalk) + int(direction)


def departure_label(corner: int, arm: int) -> int:
    """Label of the departure segment on ``arm`` of ``corner``."""
    return 16 + 2 * int(corner) + int(arm)


def segment_name(label: int) -> str:
    """Readable name of a route-segment label, e.g. ``"crossing(N,NE->NW)"``."""
    if isinstance(label, bool) or not isinstance(label, (int, np.integer)):
        raise ParameterError(f"label must be an integer in [0, {N_SEGMENTS}), got {label!r}")
    lab = int(label)
    if not 0 <= lab < N_SEGMENTS:
        raise ParameterError(f"label must be an integer in [0, {N_SEGMENTS}), got {label!r}")
    kind, rest = divmod(lab, 8)
    idx, sub = divmod(rest, 2)
    if kind == 0:
        return f"approach({CORNER_IDS[idx]},{ARM_NAMES[sub]})"
    if kind == 2:
        return f"departure({CORNER_IDS[idx]},{ARM_NAMES[sub]})"
    a, b = CORNER_IDS[(idx - 1) % 4], CORNER_IDS[idx]
    if sub == 1:
        a, b = b, a
    return f"crossing({CROSSWALK_IDS[idx]},{a}->{b})"


def _sample_labels(prog: np.ndarray, approach: int, first_crossing: int | None,
                   second_crossing: int | None, departure: int, s_dec: float, s_exit: float,
                   s_exit2: float) -> np.ndarray:
    """Route-segment label of every sample of one track.

    Parameters
    ----------
    prog : (T,) path length reached at each sample
    approach, departure : labels of the approach and of the final departure segment
    first_crossing, second_crossing : crossing labels, ``None`` without that crossing
    s_dec : path length of the first decision (zone entry)
    s_exit, s_exit2 : path lengths of the far curbs of the first and second crossing

    Returns
    -------
    labels : (T,) int64
    """
    labels = np.full(len(prog), approach, dtype=np.int64)
    post = prog >= s_dec
    if first_crossing is None:
        labels[post] = departure
    else:
        labels[post] = first_crossing
        if second_crossing is None:
            labels[prog >= s_exit] = departure
        else:
            labels[prog >= s_exit] = second_crossing
            labels[prog >= s_exit2] = departure
    return labels
