"""Traffic-signal timelines: piecewise-constant states per signal id, queried at any time."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

__all__ = ["SignalState", "SignalTimeline"]


def _is_number(value: Any) -> bool:
    """A JSON number (not a bool, not a string)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


class SignalState(IntEnum):
    """Signal states. ``UNKNOWN`` is returned outside a timeline's known span."""

    RED = 0
    GREEN = 1
    YELLOW = 2
    UNKNOWN = 3

    @classmethod
    def parse(cls, value: Any) -> SignalState:
        """Accept a ``SignalState``, its name (any case) or its integer code."""
        if isinstance(value, SignalState):
            return value
        if isinstance(value, str):
            try:
                return cls[value.strip().upper()]
            except KeyError:
                raise ValueError(
                    f"unknown signal state {value!r}; expected one of red, green, yellow, unknown"
                ) from None
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            try:
                return cls(int(value))
            except ValueError:
                raise ValueError(f"unknown signal state code {value!r}; expected 0-3") from None
        raise TypeError(f"signal state must be a name or an int, got {type(value).__name__}")


@dataclass(frozen=True, eq=False)
class SignalTimeline:
    """Piecewise-constant states of named signals.

    Each signal ``sid`` has change times ``times[sid] : (m,)`` (strictly increasing, seconds)
    and states ``states[sid] : (m,)``; the state ``states[sid][k]`` holds on
    ``[times[sid][k], times[sid][k+1])`` and the last one until ``t_end``. Queries before a
    signal's first change time or after ``t_end`` return ``SignalState.UNKNOWN`` (documented
    behaviour, not an error: real recordings start and stop mid-phase).

    Parameters
    ----------
    changes : mapping of signal id -> sequence of (time, state)
        State changes; states as names (``"red"``), codes or :class:`SignalState`.
        Repeated rows (same time and state) are dropped; repeated states collapse.
    t_end : float, optional
        End of the known span (``inf`` when omitted).
    """

    changes: Mapping[str, Sequence[tuple[float, Any]]]
    t_end: float = float("inf")

    def __post_init__(self) -> None:
        if not isinstance(self.changes, Mapping):
            raise TypeError(f"changes must be a mapping of signal id -> [(t, state)], got {type(self.changes).__name__}")
        times: dict[str, np.ndarray] = {}
        states: dict[str, np.ndarray] = {}
        for sid, rows in self.changes.items():
            sid = str(sid)
            rows = list(rows)
            if not rows:
                raise ValueError(f"signal {sid!r} has no state changes")
            ts = np.array([float(r[0]) for r in rows])
            ss = np.array([int(SignalState.parse(r[1])) for r in rows])
            if not np.all(np.isfinite(ts)):
                raise ValueError(f"signal {sid!r}: non-finite change time in {ts.tolist()}")
            order = np.argsort(ts, kind="stable")
            ts, ss = ts[order], ss[order]
            keep = np.ones(len(ts), dtype=bool)
            for k in range(1, len(ts)):
                if ts[k] == ts[k - 1]:
                    if ss[k] != ss[k - 1]:
                        raise ValueError(
                            f"signal {sid!r}: two different states at the same time {ts[k]}"
                        )
                    keep[k] = False
            ts, ss = ts[keep], ss[keep]
            # collapse repeated states: keep only real changes
            change = np.r_[True, ss[1:] != ss[:-1]]
            times[sid], states[sid] = ts[change], ss[change]
        object.__setattr__(self, "_times", times)
        object.__setattr__(self, "_states", states)

    # ------------------------------------------------------------------ queries
    @property
    def signal_ids(self) -> list[str]:
        return list(self._times)

    def __contains__(self, sid: object) -> bool:
        return str(sid) in self._times

    @property
    def t_start(self) -> float:
        """Earliest first-change time over all signals."""
        return float(min(t[0] for t in self._times.values())) if self._times else float("inf")

    def _check(self, sid: str) -> str:
        sid = str(sid)
        if sid not in self._times:
            raise KeyError(f"signal {sid!r} is not in the timeline (known: {self.signal_ids})")
        return sid

    def state(self, signal_id: str, t: Any) -> np.ndarray:
        """States of one signal at times ``t``.

        Parameters
        ----------
        signal_id : str
        t : float or (n,) array of seconds

        Returns
        -------
        (n,) int array of :class:`SignalState` codes (a 0-d array for scalar ``t``).
        """
        sid = self._check(signal_id)
        t = np.asarray(t, dtype=np.float64)
        ts, ss = self._times[sid], self._states[sid]
        idx = np.searchsorted(ts, t, side="right") - 1  # (n,)
        out = np.where(idx >= 0, ss[np.clip(idx, 0, None)], int(SignalState.UNKNOWN))
        out = np.where(np.isfinite(t) & (t <= self.t_end), out, int(SignalState.UNKNOWN))
        return out.astype(np.int64)

    def states(self, signal_ids: Iterable[str], t: Any) -> np.ndarray:
        """States of several signals: ``(n, S)`` for ``t : (n,)``."""
        ids = list(signal_ids)
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if not ids:
            return np.zeros((t.shape[0], 0), dtype=np.int64)
        return np.stack([self.state(s, t) for s in ids], axis=-1)

    def change_times(self, signal_id: str) -> np.ndarray:
        """Times ``(m,)`` at which the signal changes state."""
        return self._times[self._check(signal_id)].copy()

    def change_states(self, signal_id: str) -> np.ndarray:
        """States ``(m,)`` entered at each change time."""
        return self._states[self._check(signal_id)].copy()

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict:
        return {
            "t_end": None if not np.isfinite(self.t_end) else float(self.t_end),
            "signals": {
                sid: {"t": self._times[sid].tolist(),
                      "state": [SignalState(int(s)).name.lower() for s in self._states[sid]]}
                for sid in self._times
            },
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SignalTimeline:
        """The timeline of a scene JSON document's ``"signals"`` object (schema in
        :mod:`bayes_casnsc.data.io`); a ``ValueError`` naming the signal and field that do
        not follow it."""
        if not isinstance(d, Mapping) or not isinstance(d.get("signals"), Mapping):
            raise ValueError("signal timeline JSON needs a 'signals' object "
                             "{id: {'t': [...], 'state': [...]}}")
        changes = {}
        for sid, spec in d["signals"].items():
            if not isinstance(spec, Mapping) or not all(
                    isinstance(spec.get(k), list) for k in ("t", "state")):
                raise ValueError(f"signal {sid!r} needs 't' and 'state' lists")
            if len(spec["t"]) != len(spec["state"]):
                raise ValueError(
                    f"signal {sid!r}: 't' has {len(spec['t'])} entries, 'state' {len(spec['state'])}"
                )
            for v in spec["t"]:
                if not _is_number(v):
                    raise ValueError(f"signal {sid!r}: change time {v!r} is not a number")
            changes[sid] = list(zip(spec["t"], spec["state"]))
        t_end = d.get("t_end")
        if t_end is not None and (not _is_number(t_end) or np.isnan(float(t_end))):
            raise ValueError(f"signal timeline JSON: t_end must be a number or null, got "
                             f"{t_end!r}")
        return cls(changes, t_end=float("inf") if t_end is None else float(t_end))

    @classmethod
    def empty(cls) -> SignalTimeline:
        return cls({})
