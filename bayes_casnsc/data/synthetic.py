"""A seeded simulator of pedestrians at a four-way signalized intersection.

The simulator returns the same :class:`~bayes_casnsc.data.tracks.TrackSet` and
:class:`~bayes_casnsc.scene.scene.Scene` objects as real data, plus the ground truth that real
data lacks: a route-segment label per sample and, per track, the true choice probabilities at
the decision instant (so calibration can be checked against the truth).

Geometry (local frame, metres)
------------------------------
Two roads cross at the origin: the horizontal road ``|y| < W`` and the vertical road
``|x| < W`` (``W = road_half_width``). The four blocks (quadrants) are, counter-clockwise,
``NE (+,+)``, ``NW (-,+)``, ``SW (-,-)`` and ``SE (+,-)``; block ``k`` is block ``NE`` rotated by
``k * 90`` degrees. Each block has a curb made of three polylines: ``<corner>_l`` (straight,
along ``e_l``), ``<corner>_arc`` (a quarter arc of radius ``R = corner_radius``, 8 points) and
``<corner>_r`` (straight, along ``e_r``); the straight parts end ``arm_length`` metres from the
corner point (``(W, W)`` for ``NE``). The arc is a curb of its own so that the map derives the
corner frame ``(e_l, e_r)`` exactly along the straight curbs (a curb that contains the arc
would tilt the derived frame by a few degrees). For ``NE``: ``e_l = +x`` (the curb along the
horizontal road) and ``e_r = +y``, so ``cross(e_l, e_r) > 0``. A sidewalk strip of width ``s``
runs beside every curb (so each block's sidewalk is an L shape with a square outer corner).

Four crosswalks, one per road arm, ids ``E``, ``N``, ``W``, ``S`` (crosswalk ``k`` is crosswalk
``E`` rotated by ``k * 90`` degrees). Crosswalk ``E`` is the rectangle
``x in [W + R + g, W + R + g + crosswalk_width]``, ``|y| <= W`` (``g = crosswalk_setback``):
it crosses the horizontal road just beyond the corner arcs and connects corners ``SE`` and
``NE``. In general crosswalk ``k`` connects corner ``k - 1`` and corner ``k`` (mod 4), and the
crosswalks of corner ``k`` in corner-relative order are ``(k, k + 1)`` (first the one across
the road beside curb ``l``). Signal ``P1`` governs ``N`` and ``S`` (they cross the vertical road,
pedestrians walk east-west), ``P2`` governs ``E`` and ``W``.

Each corner has a zone: the square ``[0, z] x [0, z]`` of its corner frame with
``z = max(s + 0.5, R + g + crosswalk_width + 0.8)``. It is the block's sidewalk square at the
corner, enlarged where needed so that it also reaches past the far edge of the near crosswalk:
the zone entry is the decision instant, and every route-specific motion (including the turn
onto the near crosswalk) starts inside the zone, never before it. A pedestrian arriving over a
crosswalk enters the far corner's zone as it steps onto the far curb (the crosswalk lies within
the zone's extent along that curb): that is the second decision instant.

The whole scene is built in the local frame, then rotated by ``rotation_deg`` and translated
by ``offset`` into the world frame (tracks too), so world x-y is not aligned with the curbs.

Pedestrians
-----------
Each pedestrian spawns at a uniformly random frame of the recording on one of the 8 sidewalk
arms (4 corners x 2 arms), ``start_distance`` metres from the corner, and walks towards the
corner at a lane ``s / 2 + delta`` from the curb (``delta ~ N(0, lateral_std)``, clipped to
keep 0.8 m from both sidewalk edges), with a smooth lateral wander (an Ornstein-Uhlenbeck
process, low-pass filtered and softly clipped) and an OU fluctuation of its preferred speed
(``~ N(speed_mean, speed_std)`` clipped to ``speed_range``). When it enters the corner zone it
chooses one of three routes (:data:`ROUTES`) with the probabilities of
:func:`choice_probabilities`, given the states of the two crosswalks at that instant:

``cross_straight``
    continue ahead across the crosswalk in front (the road beside the *other* curb of the
    corner) to the far corner;
``cross_turn``
    turn 90 degrees towards the road beside it and cross that crosswalk to the far corner;
``walk_on``
    turn 90 degrees away from the road and walk along the block's other arm, no crossing.

After a crossing the pedestrian arrives at the far corner and makes a second decision when it
enters that corner's zone (which it does on stepping onto the far curb), with the
probabilities of :func:`second_choice_probabilities` given the state of the far corner's
other crosswalk at that instant (:data:`SECOND_ROUTES`):

``continue``
    straight on along the far block's sidewalk arm collinear with the crossing;
``turn_away``
    turn 90 degrees away from the other road and walk along the far block's other arm (the
    one beside the road just crossed);
``cross_other``
    turn 90 degrees onto the far corner's other crosswalk, cross it (so the pedestrian ends
    at the corner diagonal to its start), then straight on along the collinear sidewalk arm
    of that block; there is no third decision. Where the sidewalk is too narrow for the
    short cut across the corner (the transfer geometry) the turn follows the sidewalk lanes
    round the corner instead.

A pedestrian who chose a crosswalk that is red at the (first or second) decision instant
waits at the curb with probability ``p_wait`` (it decelerates, stands with tiny jitter until
the signal turns green, then starts after a reaction delay ``~ U(reaction_delay_s)``; it does
not stop when the light turns green before it starts slowing down), else it crosses on red.
Turns are circular fillets of the route polyline (no kinks); every route-specific motion of
the second leg starts at or after the far curb, so the path up to the second decision does
not depend on it. The track ends ``end_distance`` metres beyond the last corner on the final
departure arm (for crossings measured from the far corner of the last crossing). Positions
are sampled on the global ``dt`` frame grid and get i.i.d. ``N(0, measurement_noise)`` noise
per coordinate.

Route-segment labels
--------------------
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

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import shapely

from ..scene.map import Crosswalk, Curb, SceneMap
from ..scene.scene import Scene
from ..scene.signals import SignalState, SignalTimeline
from .tracks import Track, TrackSet

__all__ = [
    "IntersectionGeometry", "SignalPlan", "Behaviour", "SyntheticDataset",
    "DEFAULT_GEOMETRY", "TRANSFER_GEOMETRY",
    "ROUTES", "SECOND_ROUTES", "CORNER_IDS", "ARM_NAMES", "CROSSWALK_IDS", "SIGNAL_IDS",
    "N_SEGMENTS",
    "simulate_intersection", "make_dataset", "choice_probabilities",
    "second_choice_probabilities", "build_scene",
    "walkable_area", "segment_name", "approach_label", "crossing_label", "departure_label",
    "classify_first_route",
]

ROUTES = ("cross_straight", "cross_turn", "walk_on")
SECOND_ROUTES = ("continue", "turn_away", "cross_other")
CORNER_IDS = ("NE", "NW", "SW", "SE")
ARM_NAMES = ("l", "r")
CROSSWALK_IDS = ("E", "N", "W", "S")
SIGNAL_IDS = ("P1", "P2")
N_SEGMENTS = 24

_ARC_POINTS = 8
_LANE_MARGIN = 0.8          # lane centre keeps this distance from both sidewalk edges
_CROSSWALK_MARGIN = 0.7     # crossing line keeps this distance from the crosswalk edges
_SETBACK = 0.6              # a lane shift towards a crosswalk ends this far before the curb
_SHIFT_SLOPE = 2.0          # along-track metres per metre of lateral lane shift
_SHIFT_RADIUS = 2.5         # fillet radius of lane shifts
_WAIT_BEFORE_CURB = 0.4     # a waiting pedestrian stands this far before the curb
_DECEL_DIST = 1.0           # braking distance before standing still
_ACCEL_DIST = 1.0           # distance to regain walking speed after standing
_JITTER_STD = 0.02          # standing jitter (m)
_PATH_STEP = 0.05           # spacing of the densely sampled route centre line (m)


# ---------------------------------------------------------------------------- validation
def _number(name: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
            hi: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ValueError(f"{name} must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and v > hi:
        raise ValueError(f"{name} must be <= {hi}, got {value!r}")
    return v


def _range(name: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
           hi: float | None = None) -> tuple[float, float]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (low, high) pair, got {value!r}") from None
    a = _number(f"{name}[0]", a, lo=lo, lo_open=lo_open, hi=hi)
    b = _number(f"{name}[1]", b, lo=lo, lo_open=lo_open, hi=hi)
    if a > b:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return (a, b)


def _int(name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    if int(value) < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


# ---------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class IntersectionGeometry:
    """Geometry of the orthogonal four-way intersection (metres, degrees).

    Parameters
    ----------
    road_half_width : float
        ``W``: each road spans ``2 W`` between its curbs.
    sidewalk_width : float
        ``s``: width of the sidewalk strip beside every curb (>= 2 m).
    corner_radius : float
        ``R``: radius of the curb arc at each corner (0 gives a sharp corner; at most
        ``1.5 * s`` so the sidewalk stays walkable around the corner).
    crosswalk_width : float
        Width of each crosswalk along the road (>= 1.5 m).
    arm_length : float
        Visible sidewalk length from each corner point along each curb.
    rotation_deg : float
        Rotation of the whole scene in the world frame (counter-clockwise, degrees).
    offset : (2,) tuple
        World translation of the intersection centre.
    crosswalk_setback : float
        Gap between the end of the corner arc and the near edge of the crosswalk.
    """

    road_half_width: float = 5.0
    sidewalk_width: float = 4.0
    corner_radius: float = 1.5
    crosswalk_width: float = 3.0
    arm_length: float = 22.0
    rotation_deg: float = 23.0
    offset: tuple[float, float] = (12.0, -7.0)
    crosswalk_setback: float = 0.2

    def __post_init__(self) -> None:
        _number("road_half_width", self.road_half_width, lo=0.5)
        s = _number("sidewalk_width", self.sidewalk_width, lo=2.0)
        r = _number("corner_radius", self.corner_radius, lo=0.0, hi=1.5 * s)
        _number("crosswalk_width", self.crosswalk_width, lo=1.5)
        g = _number("crosswalk_setback", self.crosswalk_setback, lo=0.0)
        _number("rotation_deg", self.rotation_deg)
        try:
            ox, oy = self.offset
        except (TypeError, ValueError):
            raise ValueError(f"offset must be an (x, y) pair, got {self.offset!r}") from None
        object.__setattr__(self, "offset", (_number("offset[0]", ox), _number("offset[1]", oy)))
        far_edge = r + g + float(self.crosswalk_width)
        _number("arm_length", self.arm_length, lo=max(far_edge, self.zone_size) + 5.0)
        for name in ("road_half_width", "sidewalk_width", "corner_radius", "crosswalk_width",
                     "arm_length", "rotation_deg", "crosswalk_setback"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def crosswalk_center(self) -> float:
        """Distance from a corner point, along the curb, to the crosswalk centre line."""
        return self.corner_radius + self.crosswalk_setback + 0.5 * self.crosswalk_width

    @property
    def zone_size(self) -> float:
        """Side ``z`` of the square corner zone in the corner frame."""
        far_edge = self.corner_radius + self.crosswalk_setback + self.crosswalk_width
        return max(self.sidewalk_width + 0.5, far_edge + 0.8)

    def to_world(self, xy: np.ndarray) -> np.ndarray:
        """Local ``(n, 2)`` points to world ``(n, 2)`` points (rotate, then translate)."""
        return np.asarray(xy, dtype=np.float64) @ _rotation(self.rotation_deg).T + np.asarray(
            self.offset)


DEFAULT_GEOMETRY = IntersectionGeometry()
TRANSFER_GEOMETRY = IntersectionGeometry(
    road_half_width=6.5, sidewalk_width=3.0, corner_radius=4.0, crosswalk_width=2.5,
    arm_length=22.0, rotation_deg=-35.0, offset=(-20.0, 15.0),
)


@dataclass(frozen=True)
class SignalPlan:
    """Fixed-time plan of the two pedestrian signals (seconds).

    Within each cycle (position ``c = (t + phase) mod cycle_s``) ``P1`` is green on
    ``[0, green_s)``, yellow on ``[green_s, green_s + yellow_s)`` and red otherwise; ``P2`` runs
    the same programme shifted by ``p2_shift_s`` (half a cycle by default), which leaves short
    all-red intervals between the two green phases.

    Parameters
    ----------
    cycle_s, green_s, yellow_s : float
    p2_shift_s : float, optional
        Shift of ``P2`` against ``P1``; ``None`` means ``cycle_s / 2``.
    phase_s : float, optional
        Phase offset; ``None`` draws it uniformly on ``[0, cycle_s)`` from the seed.
    """

    cycle_s: float = 60.0
    green_s: float = 22.0
    yellow_s: float = 3.0
    p2_shift_s: float | None = None
    phase_s: float | None = None

    def __post_init__(self) -> None:
        c = _number("cycle_s", self.cycle_s, lo=0.0, lo_open=True)
        g = _number("green_s", self.green_s, lo=0.0, lo_open=True)
        y = _number("yellow_s", self.yellow_s, lo=0.0)
        if g + y >= c:
            raise ValueError(
                f"green_s + yellow_s must be shorter than cycle_s, got {g} + {y} >= {c}")
        if self.p2_shift_s is not None:
            _number("p2_shift_s", self.p2_shift_s, lo=0.0)
        if self.phase_s is not None:
            _number("phase_s", self.phase_s)

    @property
    def shift(self) -> float:
        """Shift of ``P2`` against ``P1`` in seconds."""
        return 0.5 * self.cycle_s if self.p2_shift_s is None else float(self.p2_shift_s)

    def changes(self, phase: float, t_end: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """State changes of both signals on ``[0, t_end]``.

        Returns
        -------
        dict signal id -> (times (m,), states (m,) int SignalState codes); the first row is the
        state at ``t = 0``.
        """
        out = {}
        cyc, g, y = float(self.cycle_s), float(self.green_s), float(self.yellow_s)
        for sid, shift in (("P1", 0.0), ("P2", self.shift)):
            base = -phase + shift  # a green onset
            n0 = math.floor((0.0 - base) / cyc) - 1
            n1 = math.ceil((t_end - base) / cyc) + 1
            rows: list[tuple[float, int]] = []
            for n in range(n0, n1 + 1):
                t_g = base + n * cyc
                rows.append((t_g, int(SignalState.GREEN)))
                if y > 0:
                    rows.append((t_g + g, int(SignalState.YELLOW)))
                rows.append((t_g + g + y, int(SignalState.RED)))
            ts = np.array([r[0] for r in rows])
            ss = np.array([r[1] for r in rows], dtype=np.int64)
            k0 = int(np.searchsorted(ts, 0.0, side="right")) - 1
            keep = (ts > 0.0) & (ts <= t_end)
            times = np.r_[0.0, ts[keep]]
            states = np.r_[ss[k0], ss[keep]]
            out[sid] = (times, states)
        return out


@dataclass(frozen=True)
class Behaviour:
    """Pedestrian behaviour parameters.

    Choice model (see :func:`choice_probabilities`): a softmax over the utilities
    ``U(cross_straight) = utility_straight + bonus(state of the crosswalk ahead)``,
    ``U(cross_turn) = utility_turn + bonus(state of the crosswalk beside)``,
    ``U(walk_on) = utility_walk_on``, with ``bonus`` = ``bonus_green`` / ``bonus_yellow`` /
    ``bonus_red`` (``unknown`` counts as red). With the defaults (the two signals are never
    green together)::

        ahead   turn     cross_straight  cross_turn  walk_on
        green   red      0.896           0.054       0.049
        red     green    0.093           0.844       0.063
        red     red      0.415           0.307       0.278
        yellow  red      0.539           0.242       0.219
        red     yellow   0.346           0.422       0.232

    Second-decision model (see :func:`second_choice_probabilities`), at the far corner after
    a crossing: a softmax over ``U(continue) = utility_continue``,
    ``U(turn_away) = utility_turn_away`` and
    ``U(cross_other) = utility_cross_other + bonus(state of the far corner's other
    crosswalk)``::

        other    continue  turn_away  cross_other
        red      0.571     0.257      0.172
        yellow   0.514     0.231      0.255
        green    0.195     0.088      0.717

    The other crosswalk is red at about 80 % of the arrivals (a pedestrian who crossed on
    green arrives while the perpendicular signal is still red), which gives about 50 / 22 / 28 %
    continue / turn_away / cross_other over many tracks of the default scene.

    Parameters
    ----------
    utility_straight, utility_turn, utility_walk_on : float
        Base utilities of the three routes of the first decision.
    utility_continue, utility_turn_away, utility_cross_other : float
        Base utilities of the three routes of the second decision.
    bonus_green, bonus_yellow, bonus_red : float
        Utility bonus of a crossing route by the state of its crosswalk.
    p_wait : float
        Probability that a pedestrian who chose a red crosswalk waits for green (at either
        decision).
    reaction_delay_s : (2,) tuple
        Uniform range of the start delay after the signal turns green.
    speed_mean, speed_std : float
        Preferred walking speed ``~ N(speed_mean, speed_std)`` (m/s) ...
    speed_range : (2,) tuple
        ... clipped to this range.
    speed_noise : float
        Relative std of the per-step OU speed fluctuation (time constant ``speed_tau_s``).
    speed_tau_s : float
    lateral_std : float
        Std of the per-pedestrian lane offset from the sidewalk centre line (m).
    crosswalk_lateral_std : float
        Std of the per-pedestrian offset from the crosswalk centre line (m).
    wander_std, wander_tau_s : float
        Std (m) and time constant (s) of the smooth lateral wander.
    turn_radius : (2,) tuple
        Uniform range of the preferred turn radius (m); a turn around the curb arc uses at
        least the arc's radius minus the lane offset, so it follows the curb.
    start_distance : (2,) tuple
        Uniform range of the spawn distance from the corner point along the arm (m).
    end_distance : (2,) tuple
        Uniform range of the end distance beyond the last corner on the final departure arm
        (m).
    measurement_noise : float
        Std of the i.i.d. position noise per coordinate (m).
    """

    utility_straight: float = 0.0
    utility_turn: float = -0.3
    utility_walk_on: float = -0.4
    utility_continue: float = 0.0
    utility_turn_away: float = -0.8
    utility_cross_other: float = -1.2
    bonus_green: float = 2.5
    bonus_yellow: float = 0.5
    bonus_red: float = 0.0
    p_wait: float = 0.6
    reaction_delay_s: tuple[float, float] = (0.5, 1.5)
    speed_mean: float = 1.3
    speed_std: float = 0.2
    speed_range: tuple[float, float] = (0.8, 1.9)
    speed_noise: float = 0.05
    speed_tau_s: float = 2.0
    lateral_std: float = 0.4
    crosswalk_lateral_std: float = 0.35
    wander_std: float = 0.1
    wander_tau_s: float = 2.5
    turn_radius: tuple[float, float] = (1.0, 2.0)
    start_distance: tuple[float, float] = (14.0, 22.0)
    end_distance: tuple[float, float] = (10.0, 16.0)
    measurement_noise: float = 0.05

    def __post_init__(self) -> None:
        for name in ("utility_straight", "utility_turn", "utility_walk_on", "utility_continue",
                     "utility_turn_away", "utility_cross_other", "bonus_green",
                     "bonus_yellow", "bonus_red"):
            _number(name, getattr(self, name))
        _number("p_wait", self.p_wait, lo=0.0, hi=1.0)
        rng_fields = {
            "reaction_delay_s": dict(lo=0.0), "speed_range": dict(lo=0.0, lo_open=True),
            "turn_radius": dict(lo=0.3), "start_distance": dict(lo=0.0, lo_open=True),
            "end_distance": dict(lo=0.0, lo_open=True),
        }
        for name, kw in rng_fields.items():
            object.__setattr__(self, name, _range(name, getattr(self, name), **kw))
        _number("speed_mean", self.speed_mean, lo=0.0, lo_open=True)
        for name in ("speed_std", "lateral_std", "crosswalk_lateral_std", "wander_std",
                     "measurement_noise"):
            _number(name, getattr(self, name), lo=0.0)
        _number("speed_noise", self.speed_noise, lo=0.0, hi=0.1)
        _number("speed_tau_s", self.speed_tau_s, lo=0.0, lo_open=True)
        _number("wander_tau_s", self.wander_tau_s, lo=0.0, lo_open=True)
        _number("wander_std", self.wander_std, lo=0.0, hi=0.2)

    def bonus(self, state: Any) -> float:
        """Utility bonus of a crosswalk in ``state`` (name, code or SignalState)."""
        st = SignalState.parse(state)
        if st == SignalState.GREEN:
            return float(self.bonus_green)
        if st == SignalState.YELLOW:
            return float(self.bonus_yellow)
        return float(self.bonus_red)


def choice_probabilities(ahead_state: Any, turn_state: Any,
                         behaviour: Behaviour | None = None) -> dict[str, float]:
    """True route-choice probabilities at the decision instant.

    Parameters
    ----------
    ahead_state, turn_state : SignalState, str or int
        States of the crosswalk ahead (``cross_straight``) and of the crosswalk beside
        (``cross_turn``).
    behaviour : Behaviour, optional

    Returns
    -------
    dict route -> probability over :data:`ROUTES` (sums to 1).
    """
    b = Behaviour() if behaviour is None else behaviour
    if not isinstance(b, Behaviour):
        raise ValueError(f"behaviour must be a Behaviour, got {type(b).__name__}")
    u = np.array([
        b.utility_straight + b.bonus(ahead_state),
        b.utility_turn + b.bonus(turn_state),
        b.utility_walk_on,
    ])
    e = np.exp(u - u.max())
    p = e / e.sum()
    return {r: float(v) for r, v in zip(ROUTES, p)}


def second_choice_probabilities(other_state: Any,
                                behaviour: Behaviour | None = None) -> dict[str, float]:
    """True second-decision probabilities at the far corner's zone entry.

    Parameters
    ----------
    other_state : SignalState, str or int
        State of the far corner's other crosswalk (the one ``cross_other`` takes) when the
        pedestrian enters the far corner's zone.
    behaviour : Behaviour, optional

    Returns
    -------
    dict second route -> probability over :data:`SECOND_ROUTES` (sums to 1).
    """
    b = Behaviour() if behaviour is None else behaviour
    if not isinstance(b, Behaviour):
        raise ValueError(f"behaviour must be a Behaviour, got {type(b).__name__}")
    u = np.array([
        b.utility_continue,
        b.utility_turn_away,
        b.utility_cross_other + b.bonus(other_state),
    ])
    e = np.exp(u - u.max())
    p = e / e.sum()
    return {r: float(v) for r, v in zip(SECOND_ROUTES, p)}


# ---------------------------------------------------------------------------- labels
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
        raise ValueError(f"label must be an integer in [0, {N_SEGMENTS}), got {label!r}")
    lab = int(label)
    if not 0 <= lab < N_SEGMENTS:
        raise ValueError(f"label must be an integer in [0, {N_SEGMENTS}), got {label!r}")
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


# ---------------------------------------------------------------------------- geometry
def _rotation(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _rot90(k: int) -> np.ndarray:
    return np.linalg.matrix_power(np.array([[0.0, -1.0], [1.0, 0.0]]), k % 4)


def _ne_arc(geom: IntersectionGeometry, n: int = _ARC_POINTS) -> np.ndarray:
    """Curb arc of block NE from ``(W + R, W)`` to ``(W, W + R)``: ``(n, 2)`` local points."""
    w, r = geom.road_half_width, geom.corner_radius
    ang = np.linspace(1.5 * np.pi, np.pi, n)
    return np.stack([w + r + r * np.cos(ang), w + r + r * np.sin(ang)], axis=1)


def _ne_block(geom: IntersectionGeometry, arm_length: float) -> np.ndarray:
    """Sidewalk polygon (L shape, rounded at the curb) of block NE: ``(m, 2)`` local points."""
    w, s, r, L = geom.road_half_width, geom.sidewalk_width, geom.corner_radius, arm_length
    pts = [(L, 0.0)]
    if r > 0:
        pts += [tuple(p - w) for p in _ne_arc(geom, 16)]
    else:
        pts.append((0.0, 0.0))
    pts += [(0.0, L), (s, L), (s, s), (L, s)]
    return np.asarray(pts) + w


def _east_crosswalk(geom: IntersectionGeometry) -> np.ndarray:
    w = geom.road_half_width
    x0 = w + geom.corner_radius + geom.crosswalk_setback
    x1 = x0 + geom.crosswalk_width
    return np.array([[x0, -w], [x1, -w], [x1, w], [x0, w]])


def walkable_area(geometry: IntersectionGeometry = DEFAULT_GEOMETRY, frame: str = "world",
                  arm_length: float | None = None):
    """Sidewalks and crosswalks as one shapely geometry.

    Parameters
    ----------
    geometry : IntersectionGeometry
    frame : {"world", "local"}
    arm_length : float, optional
        Sidewalk length from each corner (default ``geometry.arm_length``).

    Returns
    -------
    shapely.Polygon or MultiPolygon
    """
    if not isinstance(geometry, IntersectionGeometry):
        raise ValueError(f"geometry must be an IntersectionGeometry, got {type(geometry).__name__}")
    if frame not in ("world", "local"):
        raise ValueError(f"frame must be 'world' or 'local', got {frame!r}")
    L = geometry.arm_length if arm_length is None else _number("arm_length", arm_length, lo=1.0)
    block, cw = _ne_block(geometry, L), _east_crosswalk(geometry)
    parts = []
    for k in range(4):
        rk = _rot90(k)
        for poly in (block, cw):
            pts = poly @ rk.T
            if frame == "world":
                pts = geometry.to_world(pts)
            parts.append(shapely.Polygon(pts))
    return shapely.union_all(parts)


def build_scene(geometry: IntersectionGeometry = DEFAULT_GEOMETRY,
                signals: SignalTimeline | None = None, scene_id: str = "synthetic",
                info: dict | None = None) -> Scene:
    """The :class:`Scene` of the synthetic intersection (world frame).

    Parameters
    ----------
    geometry : IntersectionGeometry
    signals : SignalTimeline, optional
        Empty when omitted.
    scene_id : str
    info : dict, optional
        Stored in ``Scene.info``.
    """
    g = geometry
    if not isinstance(g, IntersectionGeometry):
        raise ValueError(f"geometry must be an IntersectionGeometry, got {type(g).__name__}")
    w, r, L, z = g.road_half_width, g.corner_radius, g.arm_length, g.zone_size
    curbs, corners, crosswalks = [], [], []
    ne_curbs = {"l": np.array([[w + r, w], [w + L, w]]),
                "arc": _ne_arc(g) if r > 0 else None,
                "r": np.array([[w, w + r], [w, w + L]])}
    zone = np.array([[w, w], [w + z, w], [w + z, w + z], [w, w + z]])
    cw_poly = _east_crosswalk(g)
    for k, cid in enumerate(CORNER_IDS):
        rk = _rot90(k)
        for part in ("l", "arc", "r"):
            if ne_curbs[part] is not None:
                curbs.append(Curb(f"{cid}_{part}", g.to_world(ne_curbs[part] @ rk.T)))
        xid = CROSSWALK_IDS[k]
        crosswalks.append(Crosswalk(xid, g.to_world(cw_poly @ rk.T),
                                    signal_id="P2" if k % 2 == 0 else "P1"))
        corners.append({
            "id": cid, "point": g.to_world(np.array([[w, w]]) @ rk.T)[0],
            "curb_l": f"{cid}_l", "curb_r": f"{cid}_r",
            "zone": g.to_world(zone @ rk.T),
            "crosswalks": (CROSSWALK_IDS[k], CROSSWALK_IDS[(k + 1) % 4]),
        })
    xmin, ymin, xmax, ymax = walkable_area(g).bounds
    roi = (xmin - 2.0, ymin - 2.0, xmax + 2.0, ymax + 2.0)
    smap = SceneMap(curbs=curbs, corners=corners, crosswalks=crosswalks, roi=roi,
                    scene_id=scene_id)
    return Scene(map=smap, signals=SignalTimeline.empty() if signals is None else signals,
                 scene_id=scene_id, info=info or {})


# ---------------------------------------------------------------------------- paths
def _rounded_path(points: list, radii: list, tmax: list) -> tuple[np.ndarray, np.ndarray]:
    """Densely sampled polyline with circular fillets at its interior vertices.

    Parameters
    ----------
    points : list of (2,) vertices (n >= 2)
    radii : list of n fillet radii (ends ignored)
    tmax : list of n caps on the fillet tangent length (ends ignored)

    Returns
    -------
    xy : (M, 2) points about ``_PATH_STEP`` apart; S : (M,) cumulative arc length.
    """
    P = np.asarray(points, dtype=np.float64)
    keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9]
    P = P[keep]
    radii = [r for r, k in zip(radii, keep) if k]
    tmax = [t for t, k in zip(tmax, keep) if k]
    seg = np.diff(P, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    tang = seg / seg_len[:, None]
    n = len(P)
    pieces = []
    cur = P[0]
    for i in range(1, n - 1):
        t_in, t_out = tang[i - 1], tang[i]
        cosang = float(np.clip(t_in @ t_out, -1.0, 1.0))
        theta = math.acos(cosang)
        if theta < 1e-4:
            continue
        avail_in = seg_len[i - 1] * (1.0 if i == 1 else 0.5)
        avail_out = seg_len[i] * (1.0 if i == n - 2 else 0.5)
        tl = min(radii[i] * math.tan(theta / 2), avail_in, avail_out, tmax[i])
        rad = tl / math.tan(theta / 2)
        a = P[i] - tl * t_in
        b = P[i] + tl * t_out
        pieces.append(_line(cur, a))
        turn = t_in[0] * t_out[1] - t_in[1] * t_out[0]
        sign = 1.0 if turn > 0 else -1.0
        nrm = sign * np.array([-t_in[1], t_in[0]])  # towards the arc centre
        c = a + rad * nrm
        a0 = math.atan2(a[1] - c[1], a[0] - c[0])
        m = max(2, int(math.ceil(rad * theta / _PATH_STEP)) + 1)
        ang = a0 + sign * np.linspace(0.0, theta, m)
        pieces.append(np.stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)], axis=1))
        cur = b
    pieces.append(_line(cur, P[-1]))
    xy = np.concatenate(pieces)
    d = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    ok = np.r_[True, d > 1e-9]
    xy = xy[ok]
    S = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    return xy, S


def _line(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    m = max(2, int(math.ceil(np.linalg.norm(b - a) / _PATH_STEP)) + 1)
    f = np.linspace(0.0, 1.0, m)[:, None]
    return a[None] * (1 - f) + b[None] * f


def _shift_start(d: float, target: float, geom: IntersectionGeometry) -> float:
    """Along-track start (from the curb line) of a lane shift from lane ``d`` to ``target``.

    The shift ends ``_SETBACK`` before the curb line; when either lane lies near or beyond the
    sidewalk's outer edge the shift stays within the perpendicular arm's strip.
    """
    s, z = geom.sidewalk_width, geom.zone_size
    x1 = _SETBACK + _SHIFT_SLOPE * abs(target - d)
    x1 = min(x1, z - 0.6)
    if max(d, target) > s - 0.5:
        x1 = min(x1, s - 0.5)
    return max(x1, _SETBACK + 0.3)


def _first_leg(route: str, u0: float, d: float, m: float, d_end: float, rho: float,
               geom: IntersectionGeometry) -> tuple[list, list, list, str | None, float | None]:
    """Waypoints, radii and tangent caps of the first leg in the start corner's canonical frame.

    Canonical frame of corner ``k`` and arm ``a``: origin at the corner point, ``u`` along arm
    ``a`` (away from the corner), ``v`` along the other arm; the pedestrian approaches heading
    ``-u`` on lane ``v = d``. The road beside the approach curb is ``v < 0`` (its crosswalk has
    the centre line ``u = m``), the road ahead is ``u < 0`` (crosswalk centre line ``v = m``).

    ``walk_on`` gives the whole route. A crossing route ends at the far curb (``u = -2 W`` or
    ``v = -2 W``), where the second leg (:func:`_second_leg`) takes over. Returns also the
    axis (``"u"`` or ``"v"``) along which the route crosses a road and the lateral coordinate
    of the crossing line (``None`` for ``walk_on``).
    """
    w, r, z = geom.road_half_width, geom.corner_radius, geom.zone_size
    inf = math.inf
    z_cap = z - 0.05  # the first fillet starts inside the zone
    if route == "walk_on":
        rad = max(r - d, rho)
        pts = [(u0, d), (d, d), (d, d_end)]
        return pts, [0, rad, 0], [0, z_cap - d, 0], None, None
    if route == "cross_straight":
        pts, radii, caps = [(u0, d)], [0.0], [0.0]
        line = d
        if abs(m - d) > 0.05:
            x1 = _shift_start(d, m, geom)
            pts += [(x1, d), (_SETBACK, m)]
            radii += [_SHIFT_RADIUS, _SHIFT_RADIUS]
            caps += [z_cap - x1, inf]
            line = m
        pts.append((-2 * w, line))
        radii.append(0.0)
        caps.append(0.0)
        return pts, radii, caps, "u", line
    if route == "cross_turn":
        rad = float(np.clip(rho, 0.5, min(d, z_cap - m - 0.05)))
        pts = [(u0, d), (m, d), (m, -2 * w)]
        return pts, [0.0, rad, 0.0], [0.0, z_cap - m, 0.0], "v", m
    raise ValueError(f"unknown route {route!r}; expected one of {ROUTES}")


def _second_leg(route: str, line: float, d: float, m: float, d_end: float, rho: float,
                geom: IntersectionGeometry, detour: bool = False) -> tuple[list, list, list]:
    """Waypoints, radii and tangent caps of the second leg in the far corner's canonical frame.

    The far corner's canonical frame is that of the far corner and its departure arm collinear
    with the first crossing: the pedestrian arrives at the far curb point ``(0, line)`` heading
    ``+u`` (the crossed road is ``u < 0``); the other road of the corner is ``v < 0`` and its
    crosswalk has the centre line ``u = m``. Every fillet starts at or after the curb point, so
    the path up to the second decision does not depend on the second route.

    ``continue`` shifts back to lane ``v = d`` and departs along ``+u``; ``turn_away`` turns
    onto lane ``u = d`` of the other arm and departs along ``+v``; ``cross_other`` turns onto
    the crosswalk ``u = m``, crosses the road ``v < 0`` and departs along ``-v`` from the next
    corner (``v = -2 W``). ``cross_other`` cuts the corner in one turn at ``(m, line)``;
    with ``detour`` it instead follows the sidewalk lanes round the corner (for sidewalks too
    narrow for the short cut).
    """
    w, r = geom.road_half_width, geom.corner_radius
    inf = math.inf
    start = (0.0, line)
    if route == "continue":
        pts, radii, caps = [start], [0.0], [0.0]
        if abs(line - d) > 0.05:
            x1 = _shift_start(d, line, geom)
            pts += [(_SETBACK, line), (x1, d)]
            radii += [_SHIFT_RADIUS, _SHIFT_RADIUS]
            caps += [inf, inf]
        pts.append((d_end, d))
        radii.append(0.0)
        caps.append(0.0)
        return pts, radii, caps
    if route == "turn_away":
        return [start, (d, line), (d, d_end)], [0.0, rho, 0.0], [0.0, d - 0.1, 0.0]
    if route == "cross_other":
        if detour:
            pts = [start, (d, line), (d, d), (m, d)]
            radii = [0.0, rho, max(r - d, rho), rho]
            caps = [0.0, d - 0.1, inf, d]
        else:
            pts, radii, caps = [start, (m, line)], [0.0, rho], [0.0, min(m - 0.1, line - 0.3)]
        if abs(m - d) > 0.05:
            x1 = _shift_start(d, m, geom)
            pts += [(m, -2 * w - _SETBACK), (d, -2 * w - x1)]
            radii += [_SHIFT_RADIUS, _SHIFT_RADIUS]
            caps += [inf, inf]
        pts.append((d, -2 * w - d_end))
        radii.append(0.0)
        caps.append(0.0)
        return pts, radii, caps
    raise ValueError(f"unknown second route {route!r}; expected one of {SECOND_ROUTES}")


def _corner_frame(corner: int, arm: int, geom: IntersectionGeometry) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """``(M, c)``: canonical coordinates of ``(corner, arm)`` to local, ``p @ M.T + c``."""
    swap = np.eye(2) if arm == 0 else np.array([[0.0, 1.0], [1.0, 0.0]])
    rk = _rot90(corner)
    w = geom.road_half_width
    return rk @ swap, rk @ np.array([w, w])


def _unit_kernel(dt: float, tau: float) -> np.ndarray:
    a = math.exp(-dt / tau)
    k = a ** np.arange(int(math.ceil(5 * tau / dt)) + 1)
    return k / np.linalg.norm(k)


def _filtered(rng: np.random.Generator, n: int, kernel: np.ndarray) -> np.ndarray:
    """Stationary unit-variance filtered white noise of length ``n``: ``(n,)``."""
    eps = rng.standard_normal(n + len(kernel) - 1)
    return np.convolve(eps, kernel, mode="valid")


# ---------------------------------------------------------------------------- simulator
@dataclass(frozen=True)
class _Context:
    geom: IntersectionGeometry
    beh: Behaviour
    dt: float
    sig: dict
    k_speed: np.ndarray
    k_wander: np.ndarray
    k_jitter: np.ndarray
    check: Any


def _state_at(ctx: _Context, sid: str, t: float) -> int:
    times, states = ctx.sig[sid]
    return int(states[max(0, int(np.searchsorted(times, t, side="right")) - 1)])


def _next_green(ctx: _Context, sid: str, t: float) -> float:
    times, states = ctx.sig[sid]
    idx = int(np.searchsorted(times, t, side="right"))
    later = np.flatnonzero(states[idx:] == int(SignalState.GREEN))
    return float(times[idx + later[0]]) if later.size else math.inf


def _plan_stop(ctx: _Context, sid: str, t_dec: float, s_from: float, s_near: float,
               t0: float, delay: float, shift: float, tau_grid: np.ndarray,
               s_base: np.ndarray, vel: np.ndarray) -> tuple | None:
    """Waiting for green on signal ``sid`` at the curb ``s_near`` (path length).

    The pedestrian decided at ``t_dec`` (path length ``s_from``); ``shift`` is the delay of
    the real clock against the walking clock so far (earlier stops). Returns the stop
    ``(s_b, tau_b, v_b, t2, s_stop, tau_arr, tau_go, t4, shift_after)`` (times relative to
    the spawn time ``t0``) or ``None`` when the signal turns green before braking starts.
    """
    t_green = _next_green(ctx, sid, t_dec)
    s_stop = s_near - _WAIT_BEFORE_CURB
    s_b = max(s_stop - _DECEL_DIST, s_from + 0.05)
    if s_stop - s_b < 0.05:
        return None
    tau_bw = float(np.interp(s_b, s_base, tau_grid))  # walking clock
    tau_b = tau_bw + shift
    if t0 + tau_b >= t_green:
        return None
    v_b = float(np.interp(tau_bw, tau_grid, vel))
    t2 = 2 * (s_stop - s_b) / v_b
    tau_arr = tau_b + t2
    tau_go = max(t_green + delay - t0, tau_arr)
    t4 = 2 * _ACCEL_DIST / v_b
    tau_c = float(np.interp(s_stop + _ACCEL_DIST, s_base, tau_grid))
    return (s_b, tau_b, v_b, t2, s_stop, tau_arr, tau_go, t4, tau_go + t4 - tau_c)


def _progress(tau: np.ndarray, tau_grid: np.ndarray, s_base: np.ndarray,
              stops: list) -> np.ndarray:
    """Path length reached at the times ``tau`` (from the spawn), given the stops in order."""
    def base(x):
        return np.interp(x, tau_grid, s_base)

    prog = base(tau)
    for s_b, tau_b, v_b, t2, s_stop, tau_arr, tau_go, t4, shift in stops:
        x = tau - tau_b
        prog = np.where(tau > tau_b, s_b + v_b * x - 0.5 * (v_b / t2) * x ** 2, prog)
        prog = np.where(tau > tau_arr, s_stop, prog)
        y = tau - tau_go
        prog = np.where(tau > tau_go, s_stop + 0.5 * (v_b / t4) * y ** 2, prog)
        prog = np.where(tau > tau_go + t4, base(tau - shift), prog)
    return np.maximum.accumulate(prog)


def _inside(ctx: _Context, path: np.ndarray) -> bool:
    """Whether a canonical-frame path stays in the (shrunk) walkable area."""
    w = ctx.geom.road_half_width
    return bool(np.all(shapely.contains_xy(ctx.check, path[:, 0] + w, path[:, 1] + w)))


def _sig_of(crosswalk: int) -> str:
    return "P2" if crosswalk % 2 == 0 else "P1"


def _simulate_one(rng: np.random.Generator, frame0: int, ctx: _Context) -> dict:
    g, b, dt = ctx.geom, ctx.beh, ctx.dt
    w, s, cw, z = g.road_half_width, g.sidewalk_width, g.crosswalk_width, g.zone_size
    # ---- per-pedestrian draws (fixed order)
    corner = int(rng.integers(4))
    arm = int(rng.integers(2))
    v0 = float(np.clip(rng.normal(b.speed_mean, b.speed_std), *b.speed_range))
    lim = s / 2 - _LANE_MARGIN
    delta = float(np.clip(rng.normal(0.0, b.lateral_std), -lim, lim))
    lim_x = max(0.0, cw / 2 - _CROSSWALK_MARGIN)
    delta_x = float(np.clip(rng.normal(0.0, b.crosswalk_lateral_std), -lim_x, lim_x))
    u0 = float(rng.uniform(*b.start_distance))
    d_end = float(rng.uniform(*b.end_distance))
    rho = float(rng.uniform(*b.turn_radius))
    delay = float(rng.uniform(*b.reaction_delay_s))
    u_choice, u_wait = float(rng.random()), float(rng.random())
    delay2 = float(rng.uniform(*b.reaction_delay_s))
    u_choice2, u_wait2 = float(rng.random()), float(rng.random())

    # ---- walking-clock processes: speed, progress, lateral wander
    s_bound = u0 + d_end + 4 * w + 6 * z + 2 * s + 10.0
    n_grid = int(math.ceil(s_bound / (0.75 * v0 * dt))) + 2
    fac = np.clip(1.0 + b.speed_noise * _filtered(rng, n_grid, ctx.k_speed), 0.75, 1.25)
    vel = v0 * fac  # (N,)
    tau_grid = dt * np.arange(n_grid)
    s_base = np.r_[0.0, np.cumsum(vel[:-1] * dt)]  # (N,)
    wc = 2.5 * b.wander_std
    wander = b.wander_std * _filtered(rng, n_grid, ctx.k_wander)
    wander = wc * np.tanh(wander / wc) if wc > 0 else wander

    # ---- first decision at zone entry
    t0 = frame0 * dt
    s_dec = u0 - z
    k_dec = int(np.searchsorted(s_base, s_dec, side="left"))
    t_dec = (frame0 + k_dec) * dt
    cw_turn = corner if arm == 0 else (corner + 1) % 4
    cw_ahead = (corner + 1) % 4 if arm == 0 else corner
    st_ahead = _state_at(ctx, _sig_of(cw_ahead), t_dec)
    st_turn = _state_at(ctx, _sig_of(cw_turn), t_dec)
    probs = choice_probabilities(st_ahead, st_turn, b)
    cum = np.cumsum([probs[r] for r in ROUTES])
    route = ROUTES[min(int(np.searchsorted(cum, u_choice, side="right")), 2)]

    if route == "walk_on":
        xw, end_corner, end_arm, crossing = None, corner, 1 - arm, None
    elif route == "cross_straight":
        xw = cw_ahead
        end_corner = (corner + 1) % 4 if arm == 0 else (corner - 1) % 4
        end_arm, crossing = 1 - arm, crossing_label(xw, 0 if arm == 0 else 1)
    else:
        xw = cw_turn
        end_corner = (corner - 1) % 4 if arm == 0 else (corner + 1) % 4
        end_arm, crossing = arm, crossing_label(xw, 1 if arm == 0 else 0)

    # ---- first leg (shrinking the personal offsets if it leaves the safe area)
    for scale in (1.0, 0.5, 0.0):
        d = s / 2 + scale * delta
        m = g.crosswalk_center + scale * delta_x
        pts, radii, caps, axis, line = _first_leg(route, u0, d, m, d_end, rho, g)
        path1, S1 = _rounded_path(pts, radii, caps)
        if _inside(ctx, path1):
            break
    else:
        raise RuntimeError(
            f"route {route!r} leaves the walkable area for geometry {g}; "
            "widen the sidewalk or the crosswalk")
    M1, c1 = _corner_frame(corner, arm, g)

    # ---- first crossing: landmarks and waiting
    s_near = s_exit = math.inf
    stops: list[tuple] = []
    stop1 = None
    if axis is not None:
        col = 0 if axis == "u" else 1
        s_near = float(S1[np.flatnonzero(path1[:, col] < 0.0)[0]])
        s_exit = float(S1[-1])  # the far curb: zone entry of the far corner
        st_chosen = _state_at(ctx, _sig_of(xw), t_dec)
        if st_chosen == int(SignalState.RED) and u_wait < b.p_wait:
            stop1 = _plan_stop(ctx, _sig_of(xw), t_dec, s_dec, s_near, t0, delay, 0.0,
                               tau_grid, s_base, vel)
            if stop1 is not None:
                stops.append(stop1)

    # ---- second decision at the far corner's zone entry (after a crossing)
    route2 = probs2 = st2 = t_dec2 = cw2 = None
    far_corner, far_arm = end_corner, end_arm
    crossing2 = None
    s_near2 = s_exit2 = math.inf
    stop2 = None
    if axis is not None:
        shift1 = 0.0 if stop1 is None else stop1[-1]
        n1 = n_grid + int(math.ceil(shift1 / dt)) + 2
        prog1 = _progress(dt * np.arange(n1), tau_grid, s_base, stops)
        k_dec2 = int(np.flatnonzero(prog1 >= s_exit)[0])
        t_dec2 = (frame0 + k_dec2) * dt
        cw2 = far_corner if far_arm == 0 else (far_corner + 1) % 4
        st2 = _state_at(ctx, _sig_of(cw2), t_dec2)
        probs2 = second_choice_probabilities(st2, b)
        cum2 = np.cumsum([probs2[r] for r in SECOND_ROUTES])
        route2 = SECOND_ROUTES[min(int(np.searchsorted(cum2, u_choice2, side="right")), 2)]
        if route2 == "continue":
            end_corner, end_arm = far_corner, far_arm
        elif route2 == "turn_away":
            end_corner, end_arm = far_corner, 1 - far_arm
        else:
            end_corner = (far_corner - 1) % 4 if far_arm == 0 else (far_corner + 1) % 4
            end_arm = far_arm
            crossing2 = crossing_label(cw2, 1 if far_arm == 0 else 0)
        detours = (False, True) if route2 == "cross_other" else (False,)
        found = False
        for detour in detours:
            for scale in (1.0, 0.5, 0.0):
                d2 = s / 2 + scale * delta
                m2 = g.crosswalk_center + scale * delta_x
                if detour and min(line, m2) - d2 < 0.5:
                    continue
                pts, radii, caps = _second_leg(route2, line, d2, m2, d_end, rho, g, detour)
                path2, S2 = _rounded_path(pts, radii, caps)
                if _inside(ctx, path2):
                    found = True
                    break
            if found:
                break
        if not found:
            raise RuntimeError(
                f"second route {route2!r} leaves the walkable area for geometry {g}; "
                "widen the sidewalk or the crosswalk")
        M2, c2 = _corner_frame(far_corner, far_arm, g)
        if route2 == "cross_other":
            s_near2 = s_exit + float(S2[np.flatnonzero(path2[:, 1] < 0.0)[0]])
            s_exit2 = s_exit + float(S2[np.flatnonzero(path2[:, 1] <= -2 * w)[0]])
            if st2 == int(SignalState.RED) and u_wait2 < b.p_wait and \
                    s_near2 - _WAIT_BEFORE_CURB > s_exit + 0.3:
                stop2 = _plan_stop(ctx, _sig_of(cw2), t_dec2, s_exit, s_near2, t0, delay2,
                                   shift1, tau_grid, s_base, vel)
                if stop2 is not None:
                    stops.append(stop2)
        # both legs in the local frame of the intersection (rigid maps keep arc length);
        # tangents per leg, so that the first leg does not depend on the second one
        legs = [(path1 @ M1.T + c1, S1), (path2 @ M2.T + c2, S2)]
    else:
        legs = [(path1 @ M1.T + c1, S1)]
    tangs = [np.gradient(p, sp, axis=0) for p, sp in legs]
    path = np.vstack([legs[0][0]] + [p[1:] for p, _ in legs[1:]])
    tang = np.vstack([tangs[0]] + [tg[1:] for tg in tangs[1:]])
    S = np.concatenate([S1] + [s_exit + sp[1:] for _, sp in legs[1:]])
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    s_total = float(S[-1])
    if s_total > s_base[-1]:
        raise RuntimeError("internal error: the walking clock is too short for the route")

    # ---- progress s(t) on the frame grid
    tau_total = float(np.interp(s_total, s_base, tau_grid))
    shift = stops[-1][-1] if stops else 0.0
    n_samples = int(math.floor((tau_total + shift) / dt + 1e-9)) + 1
    tau = dt * np.arange(n_samples)
    prog = np.minimum(_progress(tau, tau_grid, s_base, stops), s_total)

    # ---- local positions
    walk_clock = np.interp(prog, s_base, tau_grid)
    lat = np.interp(walk_clock, tau_grid, wander)
    px = np.interp(prog, S, path[:, 0])
    py = np.interp(prog, S, path[:, 1])
    tx = np.interp(prog, S, tang[:, 0])
    ty = np.interp(prog, S, tang[:, 1])
    tn = np.hypot(tx, ty)
    q = np.stack([px - lat * ty / tn, py + lat * tx / tn], axis=1)  # (T, 2)
    standing = np.zeros(n_samples, dtype=bool)
    for st in stops:
        standing |= (tau > st[5]) & (tau <= st[6])
    if standing.any():
        jit = np.stack([_filtered(rng, n_samples, ctx.k_jitter) for _ in range(2)], axis=1)
        q = q + _JITTER_STD * jit * standing[:, None]

    # ---- labels
    labels = np.full(n_samples, approach_label(corner, arm), dtype=np.int64)
    post = prog >= s_dec
    if crossing is None:
        labels[post] = departure_label(end_corner, end_arm)
    else:
        labels[post] = crossing
        if crossing2 is None:
            labels[prog >= s_exit] = departure_label(end_corner, end_arm)
        else:
            labels[prog >= s_exit] = crossing2
            labels[prog >= s_exit2] = departure_label(end_corner, end_arm)

    # ---- world frame and measurement noise
    rw = _rotation(g.rotation_deg)
    xy = q @ rw.T + np.asarray(g.offset) + rng.normal(0.0, b.measurement_noise,
                                                      size=(n_samples, 2))
    t = (frame0 + np.arange(n_samples)) * dt

    def on_red(sid: str, s_curb: float) -> bool:
        k_curb = int(np.searchsorted(prog, s_curb, side="left"))
        t_curb = (frame0 + min(k_curb, n_samples - 1)) * dt
        return _state_at(ctx, sid, t_curb) == int(SignalState.RED)

    def waited(stop: tuple | None) -> float:
        return 0.0 if stop is None else float(stop[6] - stop[5])

    name = lambda code: SignalState(int(code)).name.lower()  # noqa: E731
    info = {
        "route": route,
        "start_corner": CORNER_IDS[corner],
        "start_arm": ARM_NAMES[arm],
        "decision_time": float(t_dec),
        "choice_probs": probs,
        "signal_states": {"ahead": name(st_ahead), "turn": name(st_turn)},
        "crosswalks": {"ahead": CROSSWALK_IDS[cw_ahead], "turn": CROSSWALK_IDS[cw_turn]},
        "crosswalk": None if xw is None else CROSSWALK_IDS[xw],
        "end_corner": CORNER_IDS[end_corner],
        "end_arm": ARM_NAMES[end_arm],
        "waited_s": waited(stop1),
        "crossed_on_red": bool(axis is not None and on_red(_sig_of(xw), s_near)),
        "speed": v0,
        "second_route": route2,
        "second_corner": None if route2 is None else CORNER_IDS[far_corner],
        "second_decision_time": None if t_dec2 is None else float(t_dec2),
        "second_choice_probs": probs2,
        "second_signal_state": None if st2 is None else name(st2),
        "second_crosswalk": None if cw2 is None else CROSSWALK_IDS[cw2],
        "second_waited_s": waited(stop2),
        "second_crossed_on_red": bool(route2 == "cross_other"
                                      and on_red(_sig_of(cw2), s_near2)),
    }
    return {"t": t, "xy": xy, "labels": labels, "info": info}


def simulate_intersection(
    n_tracks: int,
    seed: int = 0,
    geometry: IntersectionGeometry = DEFAULT_GEOMETRY,
    plan: SignalPlan | None = None,
    behaviour: Behaviour | None = None,
    dt: float = 0.1,
    duration_s: float | None = None,
    scene_id: str = "synthetic",
) -> tuple[TrackSet, Scene]:
    """Simulate one recording of pedestrians at the signalized intersection.

    Parameters
    ----------
    n_tracks : int
        Number of pedestrians (>= 1).
    seed : int
        Seed (>= 0) of ``numpy.random.default_rng``; the output is a pure function of the seed
        and the parameters.
    geometry : IntersectionGeometry
    plan : SignalPlan, optional
        Default ``SignalPlan()``; its phase is drawn from the seed unless ``plan.phase_s``.
    behaviour : Behaviour, optional
        Default ``Behaviour()``.
    dt : float
        Sampling step in seconds (0.1: 10 Hz). Times are multiples of ``dt`` (a global frame
        grid), so tracks that overlap in time share sample times.
    duration_s : float, optional
        Length of the window in which pedestrians spawn (default ``8 * n_tracks`` s, so several
        pedestrians are present at any time).
    scene_id : str
        Set on the scene and on every track.

    Returns
    -------
    tracks : TrackSet
        ``n_tracks`` tracks with ids ``syn0000, syn0001, ...`` in order of spawn time; each has
        ``t : (T,)``, ``xy : (T, 2)`` (world frame), ``labels : (T,)`` (see the module
        docstring) and ``info``. First decision: ``route``, ``start_corner``,
        ``start_arm``, ``decision_time``, ``choice_probs``, ``signal_states`` and
        ``crosswalks`` (``ahead`` / ``turn``), ``crosswalk`` (the one crossed first, ``None``
        for ``walk_on``), ``waited_s`` and ``crossed_on_red`` (first crossing). Second
        decision (all ``None`` for ``walk_on``): ``second_route``, ``second_corner`` (the far
        corner), ``second_decision_time``, ``second_choice_probs``, ``second_signal_state``
        and ``second_crosswalk`` (the far corner's other crosswalk, the one ``cross_other``
        takes), ``second_waited_s`` and ``second_crossed_on_red`` (second crossing; 0 /
        ``False`` without one). ``end_corner`` and ``end_arm`` give the final departure
        segment (where the track ends) and ``speed`` the preferred speed.
    scene : Scene
        The map and the signal timeline covering ``[0, t_end]``, ``t_end`` the end of the last
        track.

    Raises
    ------
    ValueError
        On invalid arguments (the message names the value).
    """
    n_tracks = _int("n_tracks", n_tracks, 1)
    seed = _int("seed", seed, 0)
    if not isinstance(geometry, IntersectionGeometry):
        raise ValueError(f"geometry must be an IntersectionGeometry, got {type(geometry).__name__}")
    plan = SignalPlan() if plan is None else plan
    if not isinstance(plan, SignalPlan):
        raise ValueError(f"plan must be a SignalPlan, got {type(plan).__name__}")
    behaviour = Behaviour() if behaviour is None else behaviour
    if not isinstance(behaviour, Behaviour):
        raise ValueError(f"behaviour must be a Behaviour, got {type(behaviour).__name__}")
    dt = _number("dt", dt, lo=0.0, lo_open=True, hi=1.0)
    if duration_s is None:
        duration_s = 8.0 * n_tracks
    duration_s = _number("duration_s", duration_s, lo=0.0, lo_open=True)
    if not isinstance(scene_id, str):
        raise ValueError(f"scene_id must be a string, got {scene_id!r}")
    z = geometry.zone_size
    lo, hi = behaviour.start_distance
    if lo < z + 3.0 or hi > geometry.arm_length:
        raise ValueError(
            f"behaviour.start_distance {behaviour.start_distance} must lie within "
            f"[{z + 3.0:.2f}, {geometry.arm_length}] for this geometry (zone size + 3 m, arm length)")
    if behaviour.end_distance[0] < z or behaviour.end_distance[1] > geometry.arm_length:
        raise ValueError(
            f"behaviour.end_distance {behaviour.end_distance} must lie within "
            f"[{z:.2f}, {geometry.arm_length}] for this geometry (zone size, arm length)")

    root = np.random.SeedSequence(seed)
    ss_global, ss_tracks = root.spawn(2)
    rng = np.random.default_rng(ss_global)
    phase = float(rng.uniform(0.0, plan.cycle_s)) if plan.phase_s is None else float(plan.phase_s)
    n_frames = max(1, int(math.floor(duration_s / dt)))
    frames = np.sort(rng.integers(0, n_frames, size=n_tracks))

    # generous bound of a track's length in time, for the signal programme
    b = behaviour
    s_bound = b.start_distance[1] + b.end_distance[1] + 4 * geometry.road_half_width + 6 * z + \
        2 * geometry.sidewalk_width + 10.0
    t_bound = s_bound / (0.75 * b.speed_range[0]) + 2 * (plan.cycle_s + b.reaction_delay_s[1]) \
        + 10.0
    sig = plan.changes(phase, frames[-1] * dt + t_bound)
    margin = 2.5 * b.wander_std + 0.1
    check = walkable_area(geometry, frame="local", arm_length=geometry.arm_length + 2.0)
    check = check.buffer(-margin)
    shapely.prepare(check)
    ctx = _Context(
        geom=geometry, beh=b, dt=dt, sig=sig,
        k_speed=_unit_kernel(dt, b.speed_tau_s),
        k_wander=_smooth_kernel(dt, b.wander_tau_s),
        k_jitter=_unit_kernel(dt, 1.0), check=check,
    )
    sims = [
        _simulate_one(np.random.default_rng(child), int(f), ctx)
        for child, f in zip(ss_tracks.spawn(n_tracks), frames)
    ]
    t_end = max(float(r["t"][-1]) for r in sims)
    timeline = SignalTimeline(
        {sid: [(float(tt), SignalState(int(st)).name.lower())
               for tt, st in zip(*sig[sid]) if tt <= t_end]
         for sid in SIGNAL_IDS},
        t_end=t_end,
    )
    info = {
        "generator": "bayes_casnsc.data.synthetic",
        "seed": seed,
        "n_tracks": n_tracks,
        "dt": dt,
        "duration_s": duration_s,
        "signal_phase_s": phase,
        "geometry": {k: (list(v) if isinstance(v, tuple) else v)
                     for k, v in asdict(geometry).items()},
        "signal_plan": {"cycle_s": plan.cycle_s, "green_s": plan.green_s,
                        "yellow_s": plan.yellow_s, "p2_shift_s": plan.shift},
        "behaviour": {k: (list(v) if isinstance(v, tuple) else v)
                      for k, v in asdict(b).items()},
    }
    scene = build_scene(geometry, timeline, scene_id=scene_id, info=info)
    digits = max(4, len(str(n_tracks - 1)))
    tracks = TrackSet(
        Track(track_id=f"syn{i:0{digits}d}", t=r["t"], xy=r["xy"], scene_id=scene_id,
              labels=r["labels"], info=r["info"])
        for i, r in enumerate(sims)
    )
    return tracks, scene


def _smooth_kernel(dt: float, tau: float) -> np.ndarray:
    """Unit-norm kernel of an OU process (time constant ``tau``) low-passed at 0.6 s."""
    k = np.convolve(_unit_kernel(dt, tau), _unit_kernel(dt, 0.6))
    return k / np.linalg.norm(k)


# ---------------------------------------------------------------------------- route classification
def _route_templates(d: float, geom: IntersectionGeometry) -> list:
    """Nominal centre lines of the three first routes (canonical frame, lane ``v = d``).

    One shapely geometry per route of :data:`ROUTES`, each starting at the far end of the
    approach arm: ``cross_straight`` is the union of the lane shift onto the crosswalk
    centre line (as the simulator draws it, without fillets) and of keeping the lane (a
    pedestrian's crossing line lies anywhere within the crosswalk), ``cross_turn`` turns at the
    crosswalk centre line ``u = m``, ``walk_on`` at the lane ``u = d``; the crossing routes
    run on across the road and an arm length beyond.
    """
    w, L, m = geom.road_half_width, geom.arm_length, geom.crosswalk_center
    far = -2.0 * w - L
    x1 = _shift_start(d, m, geom)
    straight = shapely.MultiLineString([[(L, d), (x1, d), (_SETBACK, m), (far, m)],
                                        [(L, d), (far, d)]])
    turn = shapely.LineString([(L, d), (m, d), (m, far)])
    walk_on = shapely.LineString([(L, d), (d, d), (d, L)])
    return [straight, turn, walk_on]


def classify_first_route(path: Any, track: Track,
                         geometry: IntersectionGeometry = DEFAULT_GEOMETRY) -> str | list[str]:
    r"""Which first-decision route (:data:`ROUTES`) a future path starting at the decision takes.

    Classifies a (predicted or true) future path of ``track`` that starts at the track's
    first decision instant ``track.info["decision_time"]`` into the route names used in
    ``track.info["choice_probs"]``, purely geometrically. The predicted probability of a
    route is then the sum of the weights of the candidates classified into it, to be
    compared with the simulator's true ``choice_probs``.

    The path is mapped into the canonical frame of the track's start corner and approach arm
    (``info["start_corner"]``, ``info["start_arm"]``): origin at the corner point, ``u``
    along the approach arm (away from the corner; the pedestrian approaches heading ``-u``),
    ``v`` along the corner's other arm. The road ahead is ``u < 0`` (its crosswalk is the
    one ``cross_straight`` takes), the road beside the approach curb is ``v < 0``
    (``cross_turn``) and the other sidewalk arm runs along ``+v`` (``walk_on``). Let
    :math:`q_0` be the track's position at the decision sample (the sample nearest
    ``decision_time``), :math:`d` its ``v`` coordinate (the approach lane) and
    :math:`q_1, \dots, q_H` the path, all in this frame.

    1. *Traversal*: the first point :math:`q_h` (``h >= 0``) that leaves the start corner's
       block decides: ``u < 0`` (onto the road ahead) gives ``cross_straight``, ``v < 0``
       (onto the road beside) gives ``cross_turn``, and ``v > z`` (on the other arm beyond
       the corner zone, ``z = geometry.zone_size``) gives ``walk_on``. A point beyond both
       curb lines goes to the deeper one (``cross_straight`` iff ``u <= v``). This makes
       the class independent of what the path does after it has left the block (the
       second decision of a long horizon).
    2. *Nearest route*, when the path stays in the block (slow walkers, pedestrians waiting
       for green at the curb, paths still in the corner zone): the route :math:`r`
       minimising the directed Hausdorff distance
       :math:`\max_{h = 0..H} \operatorname{dist}(q_h, C_r)` to its nominal centre line
       :math:`C_r` on lane :math:`d`: ``cross_straight`` shifts to the crosswalk centre
       line ``v = m`` (``m = geometry.crosswalk_center``) as the simulator does, or keeps
       the lane, and goes on along ``-u``; ``cross_turn`` turns at ``u = m`` onto ``-v``;
       ``walk_on`` turns at ``u = d`` onto ``+v``. Ties (a path that stands still at the
       decision position) go to the first route in :data:`ROUTES` order.

    Every finite path gets one of the three names. The classification is only as good as
    the path is informative: with the default geometry and behaviour the true 5 s futures
    of simulated tracks get their true route in 99.8 % of the cases (10 000 tracks; the
    errors are slow ``cross_straight`` pedestrians still on the approach lane), but with
    :data:`TRANSFER_GEOMETRY` (narrow sidewalks, wide corner arcs) the crossing line of
    ``cross_straight`` lies up the other arm, so for about 3 s after the decision
    ``cross_straight`` and ``walk_on`` follow the same line, and only about 90 % of the 5 s
    futures (98 % of the 8 s futures) are classified correctly.

    Parameters
    ----------
    path : (H, 2) or (J, H, 2) array-like
        Future positions (world frame, metres) from the step after the decision on, one path
        or ``J`` candidate paths; ``H >= 1``, finite.
    track : Track
        A simulated track (its ``info`` needs ``start_corner``, ``start_arm`` and
        ``decision_time``; the decision instant must lie within the track).
    geometry : IntersectionGeometry, default DEFAULT_GEOMETRY
        The geometry the track was simulated with.

    Returns
    -------
    route : str or list of str
        One of :data:`ROUTES` for a single ``(H, 2)`` path, a list of ``J`` of them for
        ``(J, H, 2)``.

    Raises
    ------
    ValueError
        On a path of the wrong shape, empty or with NaN/inf, a track without the simulator's
        ``info``, or a bad geometry.
    """
    if not isinstance(geometry, IntersectionGeometry):
        raise ValueError(f"geometry must be an IntersectionGeometry, got {type(geometry).__name__}")
    if not isinstance(track, Track):
        raise ValueError(f"track must be a Track, got {type(track).__name__}")
    info = track.info
    missing = [k for k in ("start_corner", "start_arm", "decision_time") if k not in info]
    if missing:
        raise ValueError(
            f"track {track.track_id!r}: info lacks {missing}; expected a track of "
            "simulate_intersection")
    if info["start_corner"] not in CORNER_IDS or info["start_arm"] not in ARM_NAMES:
        raise ValueError(
            f"track {track.track_id!r}: bad start corner/arm {info['start_corner']!r}/"
            f"{info['start_arm']!r}; expected one of {CORNER_IDS} / {ARM_NAMES}")
    t_dec = _number("decision_time", info["decision_time"])
    if not (track.t[0] - 1e-6 <= t_dec <= track.t[-1] + 1e-6):
        raise ValueError(
            f"track {track.track_id!r}: decision_time {t_dec} lies outside the track "
            f"[{track.t[0]}, {track.t[-1]}] s")
    if hasattr(path, "detach") and hasattr(path, "cpu"):  # torch.Tensor (no torch import)
        path = path.detach().cpu().double().numpy()
    try:
        arr = np.asarray(path, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"path must be a numeric (H, 2) or (J, H, 2) array, got {type(path).__name__}"
        ) from None
    if arr.ndim not in (2, 3) or arr.shape[-1] != 2 or 0 in arr.shape:
        raise ValueError(
            f"path must have shape (H, 2) or (J, H, 2) with H, J >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"path contains NaN or inf (first at index {bad}, shape {arr.shape})")
    single = arr.ndim == 2
    paths = arr[None] if single else arr  # (J, H, 2)

    # world = (p @ M.T + c) @ R.T + offset with M, R orthogonal, so p = ((world - offset) @ R - c) @ M
    M, c = _corner_frame(CORNER_IDS.index(info["start_corner"]),
                         ARM_NAMES.index(info["start_arm"]), geometry)
    rw = _rotation(geometry.rotation_deg)
    offset = np.asarray(geometry.offset)
    q0 = ((track.xy[int(np.argmin(np.abs(track.t - t_dec)))] - offset) @ rw - c) @ M  # (2,)
    q = ((paths - offset) @ rw - c) @ M
    q = np.concatenate([np.broadcast_to(q0, (q.shape[0], 1, 2)), q], axis=1)  # (J, H + 1, 2)
    u, v = q[..., 0], q[..., 1]

    z = geometry.zone_size
    left = (u < 0.0) | (v < 0.0) | (v > z)  # (J, H + 1)
    first = np.argmax(left, axis=1)
    rows = np.arange(q.shape[0])
    uf, vf = u[rows, first], v[rows, first]
    by_traversal = np.where(
        (uf < 0.0) & ((vf >= 0.0) | (uf <= vf)), 0, np.where(vf < 0.0, 1, 2))
    pts = shapely.points(q.reshape(-1, 2))
    dist = np.stack([shapely.distance(pts, tpl).reshape(q.shape[:2]).max(axis=1)
                     for tpl in _route_templates(float(q0[1]), geometry)], axis=1)  # (J, 3)
    idx = np.where(left.any(axis=1), by_traversal, np.argmin(dist, axis=1))
    out = [ROUTES[int(i)] for i in idx]
    return out[0] if single else out


# ---------------------------------------------------------------------------- dataset
@dataclass(frozen=True)
class SyntheticDataset:
    """Train/test split of one simulated recording.

    Attributes
    ----------
    train, test : TrackSet
        Disjoint sets of tracks (in id order).
    scene : Scene
    geometry : IntersectionGeometry
    """

    train: TrackSet
    test: TrackSet
    scene: Scene
    geometry: IntersectionGeometry


def make_dataset(seed: int = 0, n_train: int = 218, n_test: int = 55,
                 geometry: IntersectionGeometry = DEFAULT_GEOMETRY,
                 **kwargs: Any) -> SyntheticDataset:
    """Simulate ``n_train + n_test`` pedestrians in one recording and split them.

    The split is a seeded random permutation (independent of the simulation's own draws), so
    train and test tracks share the scene and interleave in time. 218 training trajectories
    match the paper.

    Parameters
    ----------
    seed : int
    n_train : int
        >= 1.
    n_test : int
        >= 0.
    geometry : IntersectionGeometry
    **kwargs
        Passed to :func:`simulate_intersection` (``plan``, ``behaviour``, ``dt``,
        ``duration_s``, ``scene_id``).

    Returns
    -------
    SyntheticDataset
    """
    n_train = _int("n_train", n_train, 1)
    n_test = _int("n_test", n_test, 0)
    seed = _int("seed", seed, 0)
    bad = set(kwargs) - {"plan", "behaviour", "dt", "duration_s", "scene_id"}
    if bad:
        raise ValueError(f"unknown argument(s) for simulate_intersection: {sorted(bad)}")
    tracks, scene = simulate_intersection(n_train + n_test, seed=seed, geometry=geometry,
                                          **kwargs)
    perm = np.random.default_rng([seed, 0x5EED]).permutation(len(tracks))
    ids = tracks.ids
    train_idx, test_idx = np.sort(perm[:n_train]), np.sort(perm[n_train:])
    return SyntheticDataset(
        train=tracks.subset(ids[i] for i in train_idx),
        test=tracks.subset(ids[i] for i in test_idx),
        scene=scene,
        geometry=geometry,
    )
