"""Evaluation protocols: which windows of which tracks are test cases, and the K-fold split.

``decision``: the observation window ends when the pedestrian first enters a corner zone of
the scene (the sample before lies outside every zone); ``obs_s`` observed, ``future_s``
predicted. Tracks that do not cover the window around that moment give no case.

``sliding``: a window every ``step_s`` seconds wherever ``obs_s + future_s`` are available and
the pedestrian is moving (mean observed speed >= ``min_speed``).

Every case has a stratum, read from the ground truth only (never from a method's own
estimate, such as the constant-velocity heading): ``stopping`` when the true future's mean
speed (path length over duration) is below ``stop_speed`` (0.3 m/s), otherwise ``turning``
when the angle between the observed chord ``p0 - o(start)`` and the true future chord
``f(end) - p0`` exceeds ``turn_deg`` (30 deg), else ``straight`` (:func:`case_stratum`).

Splits are K-fold by track (a track is never in both train and test) with a fixed seed.

This module is the lower layer of :mod:`bayes_casnsc.evaluation`: it imports neither the
estimator nor the cross-validation loop, so the estimator may use it during its own fit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, DEFAULT_OBS_S, TrackSet, Window, as_trackset
from ..exceptions import DataError, ParameterError
from ..scene.scene import Scene
from ..validation import check_choice, check_number

__all__ = ["Case", "STRATA", "PROTOCOLS", "STOP_SPEED", "MOVING_SPEED", "observed_speed", "case_stratum", "future_mean_speed", "decision_cases", "sliding_cases",
           "make_cases", "cases_by_track", "kfold_split"]

PROTOCOLS = ("decision", "sliding")
STRATA = ("straight", "turning", "stopping")

#: A future slower than this on average (m/s) is ``stopping``.
STOP_SPEED = 0.3
#: The ``sliding`` protocol's moving pedestrians: an observed chord speed (whole observation's
#: displacement over its duration) of at least this (m/s).
MOVING_SPEED = 0.3


@dataclass(frozen=True)
class Case:
    """One test case: a window of one track, with its stratum (one of :data:`STRATA`)."""

    case_id: str
    track_id: Any
    window: Window
    stratum: str


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-9 or nb < 1e-9:
        return 0.0
    c = float(np.clip(a @ b / (na * nb), -1.0, 1.0))
    return float(np.degrees(np.arccos(c)))


def future_mean_speed(future_xy: np.ndarray, duration: float) -> float:
    """Mean speed (m/s) of a true future: its path length ``sum |f_h - f_{h-1}|`` over
    ``duration`` (``future_xy : (H, 2)``, the first point being the last observed one or the
    first future one)."""
    steps = np.diff(np.asarray(future_xy, dtype=np.float64), axis=0)
    return float(np.linalg.norm(steps, axis=-1).sum() / max(float(duration), 1e-9))


def case_stratum(win: Window, turn_deg: float = 30.0, stop_speed: float = STOP_SPEED) -> str:
    r"""The stratum of a window, from its ground truth only.

    With ``o`` the observed positions, ``p_0 = o_{end}`` and ``f`` the true future:

    .. math::

        \text{stopping} &\iff \bar v_f < v_{stop}, \qquad
            \bar v_f = \tfrac{1}{T_f}\textstyle\sum_h |f_h - f_{h-1}|
            \quad (f_0 = p_0) \\
        \text{turning} &\iff \angle(p_0 - o_{start},\ f_{end} - p_0) > \text{turn\_deg}
            \quad\text{(otherwise ``straight``)}

    The observed chord is the whole observation's displacement, not a method's heading
    estimate (the constant-velocity model's last 0.5 s), so that no method is right on a
    stratum by construction. A zero chord gives angle 0 (``straight``).
    """
    obs, fut = win.observed, win.future
    path = np.vstack([obs.xy[-1:], fut.xy])
    duration = float(fut.t[-1] - obs.t[-1])
    if future_mean_speed(path, duration) < stop_speed:
        return "stopping"
    chord = obs.xy[-1] - obs.xy[0]
    disp = fut.xy[-1] - obs.xy[-1]
    return "turning" if _angle_deg(chord, disp) > turn_deg else "straight"


def _check_window(obs_s: float, future_s: float, dt: float, turn_deg: float) -> None:
    check_number("obs_s", obs_s)
    check_number("future_s", future_s)
    check_number("dt", dt)
    check_number("turn_deg", turn_deg, 0.0, strict=False, hi=180.0)


def decision_cases(tracks: TrackSet, scene: Scene, obs_s: float = DEFAULT_OBS_S,
                   future_s: float = DEFAULT_FUTURE_S, dt: float = DEFAULT_DT,
                   turn_deg: float = 30.0) -> list[Case]:
    """Cases of the ``decision`` protocol (first entry into a corner zone), one per track."""
    if scene is None:
        raise ParameterError("the decision protocol needs a scene with corner zones; got None")
    _check_window(obs_s, future_s, dt, turn_deg)
    cases = []
    for tr in as_trackset(tracks):
        tr = tr if tr.is_uniform(dt) else tr.resample(dt)
        zone = scene.map.corner_zone_index(tr.xy)  # (T,)
        inside = zone >= 0
        entries = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1
        if entries.size == 0:
            continue
        t_e = float(tr.t[entries[0]])
        try:
            win = tr.window(t_e, obs_s, future_s, dt)
        except ValueError:
            continue
        cases.append(Case(f"{tr.track_id}@{t_e:.1f}", tr.track_id, win,
                          case_stratum(win, turn_deg)))
    return cases


def observed_speed(xy, duration):
    """The observed chord speed ``|o_n - o_1| / duration`` of ``xy (..., n, 2)`` (``duration``
    in seconds, scalar or ``(...)``): the speed the ``sliding`` protocol compares with
    ``min_speed``."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.linalg.norm(xy[..., -1, :] - xy[..., 0, :], axis=-1) / np.maximum(duration, 1e-9)


def sliding_cases(tracks: TrackSet, obs_s: float = DEFAULT_OBS_S,
                  future_s: float = DEFAULT_FUTURE_S, dt: float = DEFAULT_DT,
                  step_s: float = 1.0, min_speed: float = MOVING_SPEED,
                  turn_deg: float = 30.0) -> list[Case]:
    """Cases of the ``sliding`` protocol: a window every ``step_s`` s of moving pedestrians."""
    _check_window(obs_s, future_s, dt, turn_deg)
    check_number("step_s", step_s)
    check_number("min_speed", min_speed, 0.0, strict=False)
    cases = []
    for tr in as_trackset(tracks):
        tr = tr if tr.is_uniform(dt) else tr.resample(dt)
        t_now = tr.t[0] + obs_s
        while t_now + future_s <= tr.t[-1] + 1e-6:
            win = tr.window(t_now, obs_s, future_s, dt)
            obs = win.observed
            if observed_speed(obs.xy, obs.duration) >= min_speed:
                cases.append(Case(f"{tr.track_id}@{win.t_now:.1f}", tr.track_id, win,
                                  case_stratum(win, turn_deg)))
            t_now += step_s
    return cases


def make_cases(protocol: str, tracks: TrackSet, scene: Scene | None, **kw) -> list[Case]:
    """The cases of one protocol (``"decision"`` or ``"sliding"``); ``kw`` go to its function."""
    check_choice("protocol", protocol, PROTOCOLS)
    if protocol == "decision":
        return decision_cases(tracks, scene, **kw)
    return sliding_cases(tracks, **kw)


def cases_by_track(cases: Sequence[Case]) -> dict[Any, list[Case]]:
    """The cases grouped by track id (in their order)."""
    out: dict[Any, list[Case]] = {}
    for c in cases:
        out.setdefault(c.track_id, []).append(c)
    return out


def kfold_split(ids: Sequence[Any], k: int = 5, seed: int = 0) -> list[tuple[list, list]]:
    """K folds over track ids: ``[(train_ids, test_ids)]``, a seeded permutation split evenly."""
    ids = list(ids)
    check_number("folds", k, 2, integer=True, strict=False)
    if len(ids) < k:
        raise DataError(f"cannot split {len(ids)} tracks into {k} folds")
    perm = np.random.default_rng(seed).permutation(len(ids))
    parts = np.array_split(perm, k)
    out = []
    for f in range(k):
        test = set(parts[f].tolist())
        out.append(([ids[i] for i in range(len(ids)) if i not in test],
                    [ids[i] for i in sorted(test)]))
    return out
