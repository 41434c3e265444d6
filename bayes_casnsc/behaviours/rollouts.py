r"""The "keep going" and "wait" rollouts and their spreads, fitted on training windows.

With ``p_0`` the last observed position, ``v`` the constant-velocity model's velocity
(:func:`~bayes_casnsc.kinematics.chord_velocity`) and ``t_h = h dt``, ``h = 1..H``:

.. math::

    \text{keep:}\quad x_h = p_0 + v\, t_h, \qquad
    \text{wait:}\quad x_h = p_0 + v\, \tau \bigl(1 - e^{-t_h / \tau}\bigr),

the wait rollout decelerating exponentially to a stop ``|v| tau`` ahead. ``tau`` is fitted by
least squares on the training windows that end in a stop (:func:`fit_wait_profile`).

The turn rollouts keep the speed and turn the heading ``theta_0`` of ``v`` by ``+alpha`` (left)
or ``-alpha`` (right), approaching the new heading exponentially:

.. math::

    \theta_h = \theta_0 \pm \alpha \bigl(1 - e^{-t_h / \tau_t}\bigr), \qquad
    x_h = p_0 + |v|\, dt \sum_{k \le h} (\cos\theta_k, \sin\theta_k),

with ``(alpha, tau_t)`` fitted by least squares on the training windows whose ground truth
turns (:func:`fit_turn_profile`; each window scored by the better of its left and right turn).
The positional std of each rollout is the per-step RMS residual of its training windows per
axis (:func:`residual_std`), so its spread is that of the data, not a set constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["keep_paths", "wait_paths", "turn_paths", "residual_std", "along_track_std",
           "WaitProfile",
           "fit_wait_profile", "TurnProfile", "fit_turn_profile", "TAU_GRID", "DEFAULT_TAU",
           "TURN_ANGLE_GRID", "TURN_TAU_GRID", "DEFAULT_TURN", "MIN_STD", "MIN_WINDOWS"]

#: Candidate decay times ``tau`` of the wait rollout (s), log-spaced.
TAU_GRID = tuple(float(x) for x in np.geomspace(0.1, 5.0, 40))
#: ``tau`` when fewer than :data:`MIN_WINDOWS` moving windows end in a stop (s).
DEFAULT_TAU = 1.0
#: Candidate turn angles ``alpha`` of the turn rollouts (degrees), 30 to 120 by 5.
TURN_ANGLE_GRID = tuple(float(a) for a in range(30, 121, 5))
#: Candidate turn time constants ``tau_t`` (s), log-spaced.
TURN_TAU_GRID = tuple(float(x) for x in np.geomspace(0.2, 5.0, 15))
#: ``(alpha, tau_t)`` when fewer than :data:`MIN_WINDOWS` moving windows turn (degrees, s):
#: a right-angle turn (the corners of an intersection) over about a second.
DEFAULT_TURN = (90.0, 1.0)
#: The smallest positional std of a behaviour rollout (m).
MIN_STD = 0.05
#: Fewest windows from which a spread or ``tau`` is estimated.
MIN_WINDOWS = 3


def _steps(H: int, dt: float) -> np.ndarray:
    return dt * np.arange(1, int(H) + 1)


def keep_paths(p0: np.ndarray, v: np.ndarray, H: int, dt: float) -> np.ndarray:
    """Constant-velocity rollouts ``(P, H, 2)`` from ``p0 (P, 2)`` at ``v (P, 2)``."""
    return np.asarray(p0)[:, None, :] + _steps(H, dt)[None, :, None] * np.asarray(v)[:, None, :]


def wait_paths(p0: np.ndarray, v: np.ndarray, H: int, dt: float, tau: float) -> np.ndarray:
    """Rollouts ``(P, H, 2)`` decelerating to a stop: ``p0 + v tau (1 - exp(-t / tau))``."""
    s = tau * (1.0 - np.exp(-_steps(H, dt) / tau))  # (H,)
    return np.asarray(p0)[:, None, :] + s[None, :, None] * np.asarray(v)[:, None, :]


def turn_paths(p0: np.ndarray, v: np.ndarray, H: int, dt: float, angle_deg: float,
               tau: float) -> np.ndarray:
    """Rollouts ``(P, H, 2)`` at the speed of ``v (P, 2)`` whose heading turns by
    ``angle_deg`` (positive: left, counter-clockwise) with time constant ``tau`` (s)."""
    p0 = np.asarray(p0, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(v, dtype=np.float64).reshape(-1, 2)
    th0 = np.arctan2(v[:, 1], v[:, 0])  # (P,)
    speed = np.linalg.norm(v, axis=-1)  # (P,)
    th = th0[:, None] + np.radians(angle_deg) * (1.0 - np.exp(-_steps(H, dt) / tau))[None]
    step = (speed * dt)[:, None, None] * np.stack([np.cos(th), np.sin(th)], -1)  # (P, H, 2)
    return p0[:, None, :] + np.cumsum(step, axis=1)


def residual_std(paths: np.ndarray, futures: np.ndarray, fallback: np.ndarray | None = None
                 ) -> np.ndarray:
    r"""Per-step RMS residual per axis, ``sigma_h = sqrt(mean_n |f_nh - x_nh|^2 / 2)``: ``(H,)``.

    ``paths, futures : (N, H, 2)``; below :data:`MIN_WINDOWS` windows ``fallback`` (H,) is
    returned (or :data:`MIN_STD` everywhere when None). Floored at :data:`MIN_STD`.
    """
    paths = np.asarray(paths, dtype=np.float64)
    futures = np.asarray(futures, dtype=np.float64)
    H = futures.shape[1] if futures.ndim == 3 else paths.shape[1]
    if paths.shape[0] < MIN_WINDOWS:
        return (np.full(H, MIN_STD) if fallback is None
                else np.maximum(np.asarray(fallback, dtype=np.float64), MIN_STD))
    r2 = np.sum((futures - paths) ** 2, axis=-1)  # (N, H)
    return np.maximum(np.sqrt(r2.mean(0) / 2.0), MIN_STD)


def along_track_std(paths: np.ndarray, futures: np.ndarray, directions: np.ndarray
                    ) -> np.ndarray:
    r"""Per-step RMS of the residual's along-track part, per axis: ``(H,)``,

    .. math:: \sigma_h = \sqrt{\tfrac{1}{2N} \textstyle\sum_n ((f_{nh} - x_{nh}) \cdot u_n)^2}

    (per axis as :func:`residual_std`: an isotropic std with this along-track variance).
    ``paths, futures : (N, H, 2)``, ``directions : (N, 2)`` unit headings ``u_n`` (rows of
    zero are left out); below :data:`MIN_WINDOWS` windows zeros are returned (no spread
    is measured).
    """
    d = np.asarray(directions, dtype=np.float64)
    use = np.linalg.norm(d, axis=-1) > 0.5
    if use.sum() < MIN_WINDOWS:
        return np.zeros(np.asarray(futures).shape[1])
    r = np.asarray(futures, dtype=np.float64)[use] - np.asarray(paths, dtype=np.float64)[use]
    along = np.einsum("nhi,ni->nh", r, d[use])  # (N, H)
    return np.sqrt((along ** 2).mean(0) / 2.0)


@dataclass(frozen=True)
class WaitProfile:
    """The fitted wait rollout: decay time ``tau`` (s), per-step std ``(H,)`` (m) and the
    number of training windows behind each."""

    tau: float
    std: np.ndarray
    n_tau: int
    n_std: int


def fit_wait_profile(p0: np.ndarray, v: np.ndarray, futures: np.ndarray, dt: float,
                     fallback_std: np.ndarray, min_speed: float = 0.2) -> WaitProfile:
    r"""Fit ``tau`` and the spread of the wait rollout on the windows that end in a stop.

    ``tau = argmin_{tau in TAU_GRID} sum_n sum_h |f_nh - x_nh(tau)|^2`` over the windows
    moving at ``t_now`` (``|v_n| >= min_speed``; a standing pedestrian says nothing about
    deceleration); :data:`DEFAULT_TAU` below :data:`MIN_WINDOWS` of them. The std is
    :func:`residual_std` over all the windows, ``fallback_std`` below :data:`MIN_WINDOWS`.

    Parameters
    ----------
    p0 : (N, 2); v : (N, 2); futures : (N, H, 2); dt : float; fallback_std : (H,)
    """
    p0 = np.asarray(p0, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(v, dtype=np.float64).reshape(-1, 2)
    futures = np.asarray(futures, dtype=np.float64)
    H = int(np.asarray(fallback_std).shape[0])
    moving = np.linalg.norm(v, axis=-1) >= min_speed
    tau = DEFAULT_TAU
    if moving.sum() >= MIN_WINDOWS:
        sse = [np.sum((futures[moving] - wait_paths(p0[moving], v[moving], H, dt, t)) ** 2)
               for t in TAU_GRID]
        tau = TAU_GRID[int(np.argmin(sse))]
    std = residual_std(wait_paths(p0, v, H, dt, tau), futures.reshape(-1, H, 2), fallback_std)
    return WaitProfile(tau=float(tau), std=std, n_tau=int(moving.sum()), n_std=int(len(p0)))


@dataclass(frozen=True)
class TurnProfile:
    """The fitted turn rollouts: angle ``angle_deg`` and time constant ``tau`` (s), the
    per-step std ``(H,)`` (m) and the number of training windows behind each."""

    angle_deg: float
    tau: float
    std: np.ndarray
    n_fit: int
    n_std: int


def fit_turn_profile(p0: np.ndarray, v: np.ndarray, futures: np.ndarray, dt: float,
                     fallback_std: np.ndarray, min_speed: float = 0.2) -> TurnProfile:
    r"""Fit ``(alpha, tau_t)`` of the turn rollouts on the windows that turn.

    .. math:: (\alpha, \tau_t) = \arg\min \sum_n \min_\pm \sum_h
        |f_{nh} - x_{nh}(\pm\alpha, \tau_t)|^2

    over :data:`TURN_ANGLE_GRID` x :data:`TURN_TAU_GRID` and the windows moving at ``t_now``
    (``|v_n| >= min_speed``); :data:`DEFAULT_TURN` below :data:`MIN_WINDOWS` of them. The std
    is :func:`residual_std` of the better turn of every window, ``fallback_std`` below
    :data:`MIN_WINDOWS`.

    Parameters
    ----------
    p0 : (N, 2); v : (N, 2); futures : (N, H, 2); dt : float; fallback_std : (H,)
    """
    p0 = np.asarray(p0, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(v, dtype=np.float64).reshape(-1, 2)
    futures = np.asarray(futures, dtype=np.float64).reshape(-1, np.asarray(fallback_std).shape[0], 2)
    H = futures.shape[1]
    moving = np.linalg.norm(v, axis=-1) >= min_speed
    angle, tau = DEFAULT_TURN

    def best(a, t, sel):  # (n, H, 2): each window's better turn
        left = turn_paths(p0[sel], v[sel], H, dt, a, t)
        right = turn_paths(p0[sel], v[sel], H, dt, -a, t)
        el = np.sum((futures[sel] - left) ** 2, axis=(1, 2))
        er = np.sum((futures[sel] - right) ** 2, axis=(1, 2))
        return np.where((el <= er)[:, None, None], left, right), np.minimum(el, er)

    if moving.sum() >= MIN_WINDOWS:
        grid = [(a, t) for a in TURN_ANGLE_GRID for t in TURN_TAU_GRID]
        sse = [best(a, t, moving)[1].sum() for a, t in grid]
        angle, tau = grid[int(np.argmin(sse))]
    paths = best(angle, tau, slice(None))[0]
    std = residual_std(paths, futures, fallback_std)
    return TurnProfile(angle_deg=float(angle), tau=float(tau), std=std,
                       n_fit=int(moving.sum()), n_std=int(len(p0)))
