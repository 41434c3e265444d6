"""Simulation of one pedestrian: draws, decisions, path, waiting, samples, labels and info.

Each pedestrian spawns at a uniformly random frame of the recording on one of the 8 sidewalk
arms (4 corners x 2 arms), ``start_distance`` metres from the corner, and walks towards the
corner at a lane ``s / 2 + delta`` from the curb (``delta ~ N(0, lateral_std)``, clipped to
keep 0.8 m from both sidewalk edges), with a smooth lateral wander and an OU fluctuation of its
preferred speed (``~ N(speed_mean, speed_std)`` clipped to ``speed_range``; see
:mod:`.motion`). On entering the corner zone it chooses its first route, and after a crossing
its second route at the far corner (:mod:`.behaviour`).

A pedestrian who chose a crosswalk that is red at the (first or second) decision instant
waits at the curb with probability ``p_wait`` (it decelerates, stands with tiny jitter until
the signal turns green, then starts after a reaction delay ``~ U(reaction_delay_s)``; it does
not stop when the light turns green before it starts slowing down), else it crosses on red
(:mod:`.waiting`). Turns are circular fillets of the route polyline (:mod:`.paths`); every
route-specific motion of the second leg starts at or after the far curb, so the path up to
the second decision does not depend on it. The track ends ``end_distance`` metres beyond the
last corner on the final departure arm (for crossings measured from the far corner of the
last crossing). Positions are sampled on the global ``dt`` frame grid and get i.i.d.
``N(0, measurement_noise)`` noise per coordinate.

The steps of :func:`_simulate_one` draw random numbers in a fixed order: the personal draws,
the speed and wander noise, the standing jitter (only when the pedestrian waits), the
measurement noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from ...scene.signals import SignalState
from .behaviour import (
    ROUTES,
    SECOND_ROUTES,
    Behaviour,
    _draw_pedestrian,
    _Draws,
    _first_outcome,
    _pick,
    _second_outcome,
    choice_probabilities,
    second_choice_probabilities,
)
from .geometry import (
    ARM_NAMES,
    CORNER_IDS,
    CROSSWALK_IDS,
    IntersectionGeometry,
    _corner_frame,
    _rotation,
    _sig_of,
)
from .labels import _sample_labels, approach_label, departure_label
from .motion import _Clock, _filtered, _walking_clock
from .paths import _first_leg, _rounded_path, _second_leg
from .signal_plan import _state_at
from .waiting import _WAIT_BEFORE_CURB, _plan_stop, _progress, _standing, _Stop

_JITTER_STD = 0.02          # standing jitter (m)
_SCALES = (1.0, 0.5, 0.0)   # personal offsets are shrunk in these steps until a leg fits
_RED = int(SignalState.RED)


@dataclass(frozen=True)
class _Context:
    """What every pedestrian of one recording shares.

    Attributes
    ----------
    geom, beh : the geometry and the behaviour parameters
    dt : frame step (s)
    sig : signal id -> (times (m,), states (m,)) state changes
    k_speed, k_wander, k_jitter : noise kernels (see :mod:`.motion`)
    check : prepared shapely geometry, the walkable area (local frame) shrunk by the wander
    """

    geom: IntersectionGeometry
    beh: Behaviour
    dt: float
    sig: dict
    k_speed: np.ndarray
    k_wander: np.ndarray
    k_jitter: np.ndarray
    check: Any


@dataclass(frozen=True)
class _Leg:
    """One leg of the route: ``path : (n, 2)`` in a canonical corner frame, ``S : (n,)`` its
    arc length, and the frame map ``p @ M.T + c`` to the local frame."""

    path: np.ndarray
    S: np.ndarray
    M: np.ndarray
    c: np.ndarray

    def local(self) -> np.ndarray:
        """``(n, 2)`` path in the intersection's local frame."""
        return self.path @ self.M.T + self.c


@dataclass(frozen=True)
class _First:
    """The first decision and the first leg."""

    route: str
    probs: dict
    t_dec: float            # decision time (s), on the frame grid
    s_dec: float            # path length of the decision (zone entry)
    cw_ahead: int
    cw_turn: int
    st_ahead: int           # signal state codes at the decision
    st_turn: int
    xw: int | None          # crosswalk crossed (None for walk_on)
    far_corner: int         # end corner / arm after this leg
    far_arm: int
    crossing: int | None    # crossing label (None for walk_on)
    leg: _Leg
    axis: str | None        # "u" / "v": the canonical axis along which the leg crosses a road
    line: float | None      # lateral coordinate of the crossing line (None for walk_on)


@dataclass(frozen=True)
class _Crossing:
    """Landmarks of one crossing along the whole path, and the wait at it."""

    sid: str                # governing signal
    s_near: float           # path length at the near curb
    s_exit: float           # path length at the far curb
    stop: _Stop | None


@dataclass(frozen=True)
class _Second:
    """The second decision (after a crossing) and the second leg."""

    route: str
    probs: dict
    t_dec: float
    state: int              # state code of the far corner's other crosswalk at the decision
    cw: int                 # that crosswalk
    end_corner: int
    end_arm: int
    crossing: int | None    # crossing label of cross_other, else None
    leg: _Leg


def _inside(ctx: _Context, path: np.ndarray) -> bool:
    """Whether a canonical-frame path stays in the (shrunk) walkable area."""
    w = ctx.geom.road_half_width
    return bool(np.all(shapely.contains_xy(ctx.check, path[:, 0] + w, path[:, 1] + w)))


# ---------------------------------------------------------------------------- first decision
def _first_decision(ctx: _Context, p: _Draws, clock: _Clock, frame0: int) -> _First:
    """Route choice at the start corner's zone entry, and the first leg's path.

    The personal offsets are shrunk (:data:`_SCALES`) while the leg leaves the walkable area.
    """
    g, b = ctx.geom, ctx.beh
    corner, arm = p.corner, p.arm
    s_dec = p.u0 - g.zone_size
    k_dec = int(np.searchsorted(clock.s_base, s_dec, side="left"))
    t_dec = (frame0 + k_dec) * ctx.dt
    cw_turn = corner if arm == 0 else (corner + 1) % 4
    cw_ahead = (corner + 1) % 4 if arm == 0 else corner
    st_ahead = _state_at(ctx.sig, _sig_of(cw_ahead), t_dec)
    st_turn = _state_at(ctx.sig, _sig_of(cw_turn), t_dec)
    probs = choice_probabilities(st_ahead, st_turn, b)
    route = _pick(probs, ROUTES, p.u_choice)
    xw, far_corner, far_arm, crossing = _first_outcome(route, corner, arm, cw_ahead, cw_turn)

    for scale in _SCALES:
        d = g.sidewalk_width / 2 + scale * p.delta
        m = g.crosswalk_center + scale * p.delta_x
        pts, radii, caps, axis, line = _first_leg(route, p.u0, d, m, p.d_end, p.rho, g)
        path1, S1 = _rounded_path(pts, radii, caps)
        if _inside(ctx, path1):
            break
    else:
        raise RuntimeError(
            f"route {route!r} leaves the walkable area for geometry {g}; "
            "widen the sidewalk or the crosswalk")
    M1, c1 = _corner_frame(corner, arm, g)
    return _First(route, probs, t_dec, s_dec, cw_ahead, cw_turn, st_ahead, st_turn, xw,
                  far_corner, far_arm, crossing, _Leg(path1, S1, M1, c1), axis, line)


def _first_crossing(ctx: _Context, p: _Draws, clock: _Clock, first: _First,
                    t0: float) -> _Crossing:
    """Near and far curb of the first crossing, and the wait for green there (if any)."""
    leg = first.leg
    col = 0 if first.axis == "u" else 1
    s_near = float(leg.S[np.flatnonzero(leg.path[:, col] < 0.0)[0]])
    s_exit = float(leg.S[-1])  # the far curb: zone entry of the far corner
    sid = _sig_of(first.xw)
    stop = None
    if _state_at(ctx.sig, sid, first.t_dec) == _RED and p.u_wait < ctx.beh.p_wait:
        stop = _plan_stop(ctx.sig, sid, first.t_dec, first.s_dec, s_near, t0, p.delay, 0.0,
                          clock)
    return _Crossing(sid, s_near, s_exit, stop)


# ---------------------------------------------------------------------------- second decision
def _second_decision(ctx: _Context, p: _Draws, clock: _Clock, first: _First,
                     cross1: _Crossing, frame0: int) -> _Second:
    """Route choice at the far corner's zone entry (stepping onto the far curb of the first
    crossing, after any wait there), and the second leg's path."""
    dt = ctx.dt
    stops = [] if cross1.stop is None else [cross1.stop]
    shift1 = 0.0 if cross1.stop is None else cross1.stop.shift_after
    n1 = clock.n_grid + int(math.ceil(shift1 / dt)) + 2
    prog1 = _progress(dt * np.arange(n1), clock, stops)
    k_dec2 = int(np.flatnonzero(prog1 >= cross1.s_exit)[0])
    t_dec2 = (frame0 + k_dec2) * dt
    far_corner, far_arm = first.far_corner, first.far_arm
    cw2 = far_corner if far_arm == 0 else (far_corner + 1) % 4
    st2 = _state_at(ctx.sig, _sig_of(cw2), t_dec2)
    probs2 = second_choice_probabilities(st2, ctx.beh)
    route2 = _pick(probs2, SECOND_ROUTES, p.u_choice2)
    end_corner, end_arm, crossing2 = _second_outcome(route2, far_corner, far_arm, cw2)
    leg2 = _second_leg_path(ctx, p, route2, first.line, far_corner, far_arm)
    return _Second(route2, probs2, t_dec2, st2, cw2, end_corner, end_arm, crossing2, leg2)


def _second_leg_path(ctx: _Context, p: _Draws, route2: str, line: float, far_corner: int,
                     far_arm: int) -> _Leg:
    """The second leg in the far corner's canonical frame.

    The personal offsets are shrunk (:data:`_SCALES`) while the leg leaves the walkable area;
    ``cross_other`` then tries the detour round the corner (where the lanes leave room).
    """
    g = ctx.geom
    detours = (False, True) if route2 == "cross_other" else (False,)
    for detour in detours:
        for scale in _SCALES:
            d2 = g.sidewalk_width / 2 + scale * p.delta
            m2 = g.crosswalk_center + scale * p.delta_x
            if detour and min(line, m2) - d2 < 0.5:
                continue
            pts, radii, caps = _second_leg(route2, line, d2, m2, p.d_end, p.rho, g, detour)
            path2, S2 = _rounded_path(pts, radii, caps)
            if _inside(ctx, path2):
                M2, c2 = _corner_frame(far_corner, far_arm, g)
                return _Leg(path2, S2, M2, c2)
    raise RuntimeError(
        f"second route {route2!r} leaves the walkable area for geometry {g}; "
        "widen the sidewalk or the crosswalk")


def _second_crossing(ctx: _Context, p: _Draws, clock: _Clock, second: _Second,
                     cross1: _Crossing, t0: float) -> _Crossing | None:
    """Near and far curb of the ``cross_other`` crossing and the wait there; ``None`` for the
    other second routes."""
    if second.route != "cross_other":
        return None
    w = ctx.geom.road_half_width
    leg, s_exit = second.leg, cross1.s_exit
    s_near2 = s_exit + float(leg.S[np.flatnonzero(leg.path[:, 1] < 0.0)[0]])
    s_exit2 = s_exit + float(leg.S[np.flatnonzero(leg.path[:, 1] <= -2 * w)[0]])
    sid = _sig_of(second.cw)
    stop = None
    if second.state == _RED and p.u_wait2 < ctx.beh.p_wait and \
            s_near2 - _WAIT_BEFORE_CURB > s_exit + 0.3:
        shift1 = 0.0 if cross1.stop is None else cross1.stop.shift_after
        stop = _plan_stop(ctx.sig, sid, second.t_dec, s_exit, s_near2, t0, p.delay2, shift1,
                          clock)
    return _Crossing(sid, s_near2, s_exit2, stop)


# ---------------------------------------------------------------------------- samples
def _joined_path(legs: list[_Leg], s_exit: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The legs joined in the local frame: ``path (n, 2)``, unit tangents ``(n, 2)``, arc
    length ``S (n,)``; the second leg starts at path length ``s_exit``.

    Rigid frame maps keep arc length; tangents are taken per leg, so that the first leg does
    not depend on the second one.
    """
    local = [(leg.local(), leg.S) for leg in legs]
    tangs = [np.gradient(pt, sp, axis=0) for pt, sp in local]
    path = np.vstack([local[0][0]] + [pt[1:] for pt, _ in local[1:]])
    tang = np.vstack([tangs[0]] + [tg[1:] for tg in tangs[1:]])
    S = np.concatenate([local[0][1]] + [s_exit + sp[1:] for _, sp in local[1:]])
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    return path, tang, S


def _sample_positions(rng: np.random.Generator, ctx: _Context, clock: _Clock,
                      path: np.ndarray, tang: np.ndarray, S: np.ndarray,
                      stops: list[_Stop]) -> tuple[np.ndarray, np.ndarray]:
    """Progress ``prog (T,)`` and local positions ``q (T, 2)`` on the frame grid.

    The wander shifts each point along the path normal; standing samples get a filtered
    jitter (drawn only when the pedestrian waits).
    """
    dt, tau_grid, s_base = ctx.dt, clock.tau_grid, clock.s_base
    s_total = float(S[-1])
    tau_total = float(np.interp(s_total, s_base, tau_grid))
    shift = stops[-1].shift_after if stops else 0.0
    n_samples = int(math.floor((tau_total + shift) / dt + 1e-9)) + 1
    tau = dt * np.arange(n_samples)
    prog = np.minimum(_progress(tau, clock, stops), s_total)
    walk_clock = np.interp(prog, s_base, tau_grid)
    lat = np.interp(walk_clock, tau_grid, clock.wander)
    px = np.interp(prog, S, path[:, 0])
    py = np.interp(prog, S, path[:, 1])
    tx = np.interp(prog, S, tang[:, 0])
    ty = np.interp(prog, S, tang[:, 1])
    tn = np.hypot(tx, ty)
    q = np.stack([px - lat * ty / tn, py + lat * tx / tn], axis=1)  # (T, 2)
    standing = _standing(tau, stops)
    if standing.any():
        jit = np.stack([_filtered(rng, n_samples, ctx.k_jitter) for _ in range(2)], axis=1)
        q = q + _JITTER_STD * jit * standing[:, None]
    return prog, q


def _track_info(ctx: _Context, p: _Draws, first: _First, cross1: _Crossing | None,
                second: _Second | None, cross2: _Crossing | None, end: tuple[int, int],
                prog: np.ndarray, frame0: int) -> dict:
    """The ground-truth ``info`` of one track (keys listed in
    :func:`~bayes_casnsc.data.synthetic.simulate_intersection`)."""
    dt, n_samples = ctx.dt, len(prog)

    def on_red(cross: _Crossing | None) -> bool:
        if cross is None:
            return False
        k_curb = int(np.searchsorted(prog, cross.s_near, side="left"))
        t_curb = (frame0 + min(k_curb, n_samples - 1)) * dt
        return _state_at(ctx.sig, cross.sid, t_curb) == _RED

    def waited(cross: _Crossing | None) -> float:
        return 0.0 if cross is None or cross.stop is None else cross.stop.waited_s

    def name(code: int) -> str:
        return SignalState(int(code)).name.lower()

    return {
        "route": first.route,
        "start_corner": CORNER_IDS[p.corner],
        "start_arm": ARM_NAMES[p.arm],
        "decision_time": float(first.t_dec),
        "choice_probs": first.probs,
        "signal_states": {"ahead": name(first.st_ahead), "turn": name(first.st_turn)},
        "crosswalks": {"ahead": CROSSWALK_IDS[first.cw_ahead],
                       "turn": CROSSWALK_IDS[first.cw_turn]},
        "crosswalk": None if first.xw is None else CROSSWALK_IDS[first.xw],
        "end_corner": CORNER_IDS[end[0]],
        "end_arm": ARM_NAMES[end[1]],
        "waited_s": waited(cross1),
        "crossed_on_red": bool(on_red(cross1)),
        "speed": p.v0,
        "second_route": None if second is None else second.route,
        "second_corner": None if second is None else CORNER_IDS[first.far_corner],
        "second_decision_time": None if second is None else float(second.t_dec),
        "second_choice_probs": None if second is None else second.probs,
        "second_signal_state": None if second is None else name(second.state),
        "second_crosswalk": None if second is None else CROSSWALK_IDS[second.cw],
        "second_waited_s": waited(cross2),
        "second_crossed_on_red": bool(on_red(cross2)),
    }


# ---------------------------------------------------------------------------- one pedestrian
def _simulate_one(rng: np.random.Generator, frame0: int, ctx: _Context) -> dict:
    """One pedestrian spawning at frame ``frame0``: ``{"t": (T,), "xy": (T, 2) world,
    "labels": (T,), "info": dict}``."""
    g, b, dt = ctx.geom, ctx.beh, ctx.dt
    p = _draw_pedestrian(rng, g, b)
    s_bound = p.u0 + p.d_end + 4 * g.road_half_width + 6 * g.zone_size + \
        2 * g.sidewalk_width + 10.0
    clock = _walking_clock(rng, p.v0, s_bound, dt, b, ctx.k_speed, ctx.k_wander)
    t0 = frame0 * dt

    first = _first_decision(ctx, p, clock, frame0)
    cross1 = second = cross2 = None
    legs = [first.leg]
    if first.axis is not None:
        cross1 = _first_crossing(ctx, p, clock, first, t0)
        second = _second_decision(ctx, p, clock, first, cross1, frame0)
        cross2 = _second_crossing(ctx, p, clock, second, cross1, t0)
        legs.append(second.leg)
    stops = [c.stop for c in (cross1, cross2) if c is not None and c.stop is not None]
    s_exit = math.inf if cross1 is None else cross1.s_exit
    s_exit2 = math.inf if cross2 is None else cross2.s_exit
    path, tang, S = _joined_path(legs, s_exit)
    if float(S[-1]) > clock.s_base[-1]:
        raise RuntimeError("internal error: the walking clock is too short for the route")

    prog, q = _sample_positions(rng, ctx, clock, path, tang, S, stops)
    end = (first.far_corner, first.far_arm) if second is None else \
        (second.end_corner, second.end_arm)
    labels = _sample_labels(prog, approach_label(p.corner, p.arm), first.crossing,
                            None if second is None else second.crossing,
                            departure_label(*end), first.s_dec, s_exit, s_exit2)
    n_samples = len(prog)
    rw = _rotation(g.rotation_deg)
    xy = q @ rw.T + np.asarray(g.offset) + rng.normal(0.0, b.measurement_noise,
                                                      size=(n_samples, 2))
    t = (frame0 + np.arange(n_samples)) * dt
    info = _track_info(ctx, p, first, cross1, second, cross2, end, prog, frame0)
    return {"t": t, "xy": xy, "labels": labels, "info": info}
