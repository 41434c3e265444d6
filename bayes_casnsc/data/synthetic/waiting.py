"""Waiting for green at a crosswalk, and the progress along the path it gives.

A pedestrian who waits brakes uniformly over ``_DECEL_DIST`` metres to stand
``_WAIT_BEFORE_CURB`` metres before the curb, stands until the signal has been green for its
reaction delay, then accelerates uniformly over ``_ACCEL_DIST`` metres back onto its walking
clock (:mod:`.motion`), which from then on runs late by the time lost. A :class:`_Stop` holds
one such wait; :func:`_progress` gives the path length reached on the real clock given the
stops in order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .motion import _Clock
from .signal_plan import _Changes, _next_green

_WAIT_BEFORE_CURB = 0.4     # a waiting pedestrian stands this far before the curb
_DECEL_DIST = 1.0           # braking distance before standing still
_ACCEL_DIST = 1.0           # distance to regain walking speed after standing


@dataclass(frozen=True)
class _Stop:
    """One wait for green; times are real-clock seconds since the spawn.

    Attributes
    ----------
    s_brake : path length (m) where braking starts
    tau_brake : time (s) braking starts
    v_brake : speed (m/s) when braking starts
    brake_s : duration (s) of the braking
    s_stop : path length (m) where the pedestrian stands
    tau_arrive : time (s) it comes to a stand
    tau_go : time (s) it starts again
    accel_s : duration (s) of the acceleration
    shift_after : delay (s) of the real clock against the walking clock after this stop
    """

    s_brake: float
    tau_brake: float
    v_brake: float
    brake_s: float
    s_stop: float
    tau_arrive: float
    tau_go: float
    accel_s: float
    shift_after: float

    @property
    def waited_s(self) -> float:
        """Time spent standing (s)."""
        return float(self.tau_go - self.tau_arrive)


def _plan_stop(sig: _Changes, sid: str, t_dec: float, s_from: float, s_near: float,
               t0: float, delay: float, shift: float, clock: _Clock) -> _Stop | None:
    """Waiting for green on signal ``sid`` at the curb ``s_near`` (path length).

    The pedestrian decided at ``t_dec`` (path length ``s_from``); ``shift`` is the delay of
    the real clock against the walking clock so far (earlier stops), ``t0`` the spawn time and
    ``delay`` the reaction delay. Returns the stop, or ``None`` when the signal turns green
    before braking starts (or there is no room to brake).
    """
    tau_grid, s_base, vel = clock.tau_grid, clock.s_base, clock.vel
    t_green = _next_green(sig, sid, t_dec)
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
    return _Stop(s_brake=s_b, tau_brake=tau_b, v_brake=v_b, brake_s=t2, s_stop=s_stop,
                 tau_arrive=tau_arr, tau_go=tau_go, accel_s=t4, shift_after=tau_go + t4 - tau_c)


def _progress(tau: np.ndarray, clock: _Clock, stops: Sequence[_Stop]) -> np.ndarray:
    """Path length ``(n,)`` reached at the real-clock times ``tau : (n,)`` (from the spawn),
    given the stops in order."""
    tau_grid, s_base = clock.tau_grid, clock.s_base

    def base(x):
        return np.interp(x, tau_grid, s_base)

    prog = base(tau)
    for st in stops:
        x = tau - st.tau_brake
        prog = np.where(tau > st.tau_brake,
                        st.s_brake + st.v_brake * x - 0.5 * (st.v_brake / st.brake_s) * x ** 2,
                        prog)
        prog = np.where(tau > st.tau_arrive, st.s_stop, prog)
        y = tau - st.tau_go
        prog = np.where(tau > st.tau_go, st.s_stop + 0.5 * (st.v_brake / st.accel_s) * y ** 2,
                        prog)
        prog = np.where(tau > st.tau_go + st.accel_s, base(tau - st.shift_after), prog)
    return np.maximum.accumulate(prog)


def _standing(tau: np.ndarray, stops: Sequence[_Stop]) -> np.ndarray:
    """``(n,)`` bool: whether the pedestrian stands (waits) at each time of ``tau : (n,)``."""
    standing = np.zeros(len(tau), dtype=bool)
    for st in stops:
        standing |= (tau > st.tau_arrive) & (tau <= st.tau_go)
    return standing
