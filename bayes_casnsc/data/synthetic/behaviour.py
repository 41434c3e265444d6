"""Pedestrian behaviour: parameters, the two route-choice models and the per-pedestrian draws.

When a pedestrian enters its start corner's zone it chooses one of three routes
(:data:`ROUTES`) with the probabilities of :func:`choice_probabilities`, given the states of
the two crosswalks at that instant:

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

:func:`_draw_pedestrian` makes every random draw of one pedestrian's personal parameters
(start corner and arm, preferred speed, lane offsets, distances, turn radius, reaction delays
and the uniforms of both decisions) in a fixed order, so the simulation is a pure function of
the seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...scene.signals import SignalState
from ._checks import _instance, _number, _range
from .geometry import IntersectionGeometry
from .labels import crossing_label

__all__ = ["ROUTES", "SECOND_ROUTES", "Behaviour", "choice_probabilities",
           "second_choice_probabilities"]

ROUTES = ("cross_straight", "cross_turn", "walk_on")
SECOND_ROUTES = ("continue", "turn_away", "cross_other")

_LANE_MARGIN = 0.8          # lane centre keeps this distance from both sidewalk edges
_CROSSWALK_MARGIN = 0.7     # crossing line keeps this distance from the crosswalk edges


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


# ---------------------------------------------------------------------------- choice models
def _softmax(u: np.ndarray, names: tuple[str, ...]) -> dict[str, float]:
    e = np.exp(u - u.max())
    p = e / e.sum()
    return {r: float(v) for r, v in zip(names, p)}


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
    b = _instance("behaviour", Behaviour() if behaviour is None else behaviour, Behaviour)
    u = np.array([
        b.utility_straight + b.bonus(ahead_state),
        b.utility_turn + b.bonus(turn_state),
        b.utility_walk_on,
    ])
    return _softmax(u, ROUTES)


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
    b = _instance("behaviour", Behaviour() if behaviour is None else behaviour, Behaviour)
    u = np.array([
        b.utility_continue,
        b.utility_turn_away,
        b.utility_cross_other + b.bonus(other_state),
    ])
    return _softmax(u, SECOND_ROUTES)


def _pick(probs: dict[str, float], names: tuple[str, ...], u: float) -> str:
    """The route of ``names`` that the uniform draw ``u`` selects under ``probs``."""
    cum = np.cumsum([probs[r] for r in names])
    return names[min(int(np.searchsorted(cum, u, side="right")), len(names) - 1)]


# ---------------------------------------------------------------------------- route outcomes
def _first_outcome(route: str, corner: int, arm: int, cw_ahead: int,
                   cw_turn: int) -> tuple[int | None, int, int, int | None]:
    """Where a first route leads: ``(crosswalk, end corner, end arm, crossing label)``.

    For ``walk_on`` the crosswalk and the crossing label are ``None`` and the end is the start
    corner's other arm; for a crossing route the end is the far corner's arm collinear with
    the crossing (where the second decision is made).
    """
    if route == "walk_on":
        return None, corner, 1 - arm, None
    if route == "cross_straight":
        end_corner = (corner + 1) % 4 if arm == 0 else (corner - 1) % 4
        return cw_ahead, end_corner, 1 - arm, crossing_label(cw_ahead, 0 if arm == 0 else 1)
    end_corner = (corner - 1) % 4 if arm == 0 else (corner + 1) % 4
    return cw_turn, end_corner, arm, crossing_label(cw_turn, 1 if arm == 0 else 0)


def _second_outcome(route2: str, far_corner: int, far_arm: int,
                    cw2: int) -> tuple[int, int, int | None]:
    """Where a second route leads: ``(end corner, end arm, crossing label or None)``."""
    if route2 == "continue":
        return far_corner, far_arm, None
    if route2 == "turn_away":
        return far_corner, 1 - far_arm, None
    end_corner = (far_corner - 1) % 4 if far_arm == 0 else (far_corner + 1) % 4
    return end_corner, far_arm, crossing_label(cw2, 1 if far_arm == 0 else 0)


# ---------------------------------------------------------------------------- personal draws
@dataclass(frozen=True)
class _Draws:
    """The personal random draws of one pedestrian (see :func:`_draw_pedestrian`)."""

    corner: int          # start corner index (0-3)
    arm: int             # start arm (0 = l, 1 = r)
    v0: float            # preferred speed (m/s)
    delta: float         # lane offset from the sidewalk centre line (m)
    delta_x: float       # offset from the crosswalk centre line (m)
    u0: float            # spawn distance from the corner point (m)
    d_end: float         # end distance beyond the last corner (m)
    rho: float           # preferred turn radius (m)
    delay: float         # reaction delay at the first crossing (s)
    u_choice: float      # uniform of the first route choice
    u_wait: float        # uniform of waiting at the first crossing
    delay2: float        # reaction delay at the second crossing (s)
    u_choice2: float     # uniform of the second route choice
    u_wait2: float       # uniform of waiting at the second crossing


def _draw_pedestrian(rng: np.random.Generator, geom: IntersectionGeometry,
                     b: Behaviour) -> _Draws:
    """All personal draws of one pedestrian, in a fixed order (the order is part of the
    simulator's output: changing it changes every track)."""
    s, cw = geom.sidewalk_width, geom.crosswalk_width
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
    return _Draws(corner, arm, v0, delta, delta_x, u0, d_end, rho, delay, u_choice, u_wait,
                  delay2, u_choice2, u_wait2)
