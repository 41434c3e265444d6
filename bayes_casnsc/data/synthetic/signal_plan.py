"""The fixed-time programme of the two pedestrian signals and look-ups in it.

:class:`SignalPlan` turns a cycle (green, yellow, red) and a phase into the state changes of
``P1`` and ``P2``; :func:`_state_at` and :func:`_next_green` read such a change table, the
``sig`` mapping ``signal id -> (times (m,), states (m,))`` the simulator keeps.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ...exceptions import ParameterError
from ...scene.signals import SignalState
from ._checks import _number

__all__ = ["SignalPlan"]

_Changes = Mapping[str, tuple[np.ndarray, np.ndarray]]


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
            raise ParameterError(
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


def _state_at(sig: _Changes, sid: str, t: float) -> int:
    """State code of signal ``sid`` at time ``t`` in the change table ``sig``."""
    times, states = sig[sid]
    return int(states[max(0, int(np.searchsorted(times, t, side="right")) - 1)])


def _next_green(sig: _Changes, sid: str, t: float) -> float:
    """First green onset of signal ``sid`` after ``t`` (``inf`` when the table has none)."""
    times, states = sig[sid]
    idx = int(np.searchsorted(times, t, side="right"))
    later = np.flatnonzero(states[idx:] == int(SignalState.GREEN))
    return float(times[idx + later[0]]) if later.size else math.inf
