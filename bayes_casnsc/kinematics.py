"""Smoothed velocities, unit headings and speeds of uniformly sampled positions."""

from __future__ import annotations

import numpy as np

__all__ = ["smoothed_velocity", "unit_velocity", "start_direction", "causal_heading",
           "observed_speed", "chord_velocity", "START_SAMPLES"]

#: Samples whose chord gives the start direction of a rollout (0.5 s at 10 Hz).
START_SAMPLES = 6


def smoothed_velocity(xy: np.ndarray, dt: float, half_window: int = 3) -> np.ndarray:
    """Velocity ``(T, 2)`` in m/s by a symmetric difference over ``+-half_window`` samples.

    ``v_t = (p_{t+k} - p_{t-k}) / (2 k dt)`` with ``k = half_window``, shrinking ``k`` near
    the ends (one-sided at the very first/last sample). With 10 Hz positions and 5 cm
    measurement noise a plain first difference has ~0.7 m/s of noise; ``k = 3`` brings it to
    about 0.12 m/s.

    Parameters
    ----------
    xy : (..., T, 2) array, uniformly sampled positions (leading batch dimensions allowed)
    dt : float, sampling step in seconds
    half_window : int
    """
    xy = np.asarray(xy, dtype=np.float64)
    T = xy.shape[-2]
    if T < 2:
        raise ValueError(f"need at least 2 samples for a velocity, got {T}")
    idx = np.arange(T)
    k = np.minimum(np.minimum(idx, T - 1 - idx), half_window)  # (T,)
    lo = idx - k
    hi = idx + k
    one_sided = k == 0
    lo[one_sided & (idx == 0)] = 0
    hi[one_sided & (idx == 0)] = 1
    lo[one_sided & (idx == T - 1)] = T - 2
    hi[one_sided & (idx == T - 1)] = T - 1
    return (xy[..., hi, :] - xy[..., lo, :]) / ((hi - lo)[:, None] * dt)


def unit_velocity(
    xy: np.ndarray, dt: float, min_speed: float = 0.2, half_window: int = 3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit headings, speeds and the moving mask of a uniformly sampled path.

    ``xy : (..., T, 2)``; leading batch dimensions carry through.

    Returns
    -------
    u : (..., T, 2) unit velocity (zero where not moving)
    speed : (..., T) m/s
    moving : (..., T) bool, ``speed >= min_speed``
    """
    v = smoothed_velocity(xy, dt, half_window)
    speed = np.linalg.norm(v, axis=-1)
    moving = speed >= min_speed
    u = np.zeros_like(v)
    u[moving] = v[moving] / speed[moving][:, None]
    return u, speed, moving


def start_direction(xy: np.ndarray, n_last: int = START_SAMPLES) -> np.ndarray:
    """Unit direction of the chord over the last ``n_last`` samples: the rollouts' start.

    ``d = (p_T - p_{T - n + 1}) / |p_T - p_{T - n + 1}|`` with ``n = min(n_last, T)`` (zero
    when the pedestrian has not moved over the chord).

    Parameters
    ----------
    xy : (..., T, 2) positions

    Returns
    -------
    (..., 2) array
    """
    xy = np.asarray(xy, dtype=np.float64)
    n = min(xy.shape[-2], int(n_last))
    disp = xy[..., -1, :] - xy[..., -n, :]
    return disp / np.maximum(np.linalg.norm(disp, axis=-1, keepdims=True), 1e-9)


def chord_velocity(xy: np.ndarray, dt: float, n_last: int = START_SAMPLES) -> np.ndarray:
    """Velocity (m/s) of the chord over the last ``n_last`` samples: the constant-velocity
    model's velocity.

    ``v = (p_T - p_{T - n + 1}) / ((n - 1) dt)`` with ``n = min(n_last, T)``, ``T >= 2``
    (0.5 s at 10 Hz with the default ``n_last``).

    Parameters
    ----------
    xy : (..., T, 2) uniformly sampled positions; dt : float, their step (s)

    Returns
    -------
    (..., 2) array
    """
    xy = np.asarray(xy, dtype=np.float64)
    n = min(xy.shape[-2], int(n_last))
    if n < 2:
        raise ValueError(f"a chord velocity needs at least 2 samples, got {xy.shape[-2]}")
    return (xy[..., -1, :] - xy[..., -n, :]) / ((n - 1) * dt)


def causal_heading(xy: np.ndarray, n_last: int = START_SAMPLES) -> np.ndarray:
    """The start direction as it would have been read at every sample: ``(..., T, 2)``.

    Sample ``t`` gets :func:`start_direction` of ``xy[..., :t + 1, :]``: the unit chord from
    sample ``max(t - n_last + 1, 0)`` to ``t`` (zero at ``t = 0``). It uses no later sample,
    so a training sample sees the heading a prediction made at its time would see.

    Parameters
    ----------
    xy : (..., T, 2) positions
    """
    xy = np.asarray(xy, dtype=np.float64)
    T = xy.shape[-2]
    lo = np.maximum(np.arange(T) - int(n_last) + 1, 0)
    disp = xy - xy[..., lo, :]
    return disp / np.maximum(np.linalg.norm(disp, axis=-1, keepdims=True), 1e-9)


def observed_speed(speed: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """The speed of a rollout: the mean speed of the moving samples (all samples when none
    moves).

    Parameters
    ----------
    speed, moving : (..., T) from :func:`unit_velocity`

    Returns
    -------
    (...) array, m/s
    """
    speed = np.asarray(speed, dtype=np.float64)
    moving = np.asarray(moving, dtype=bool)
    n = moving.sum(-1)
    return np.where(n > 0, (speed * moving).sum(-1) / np.maximum(n, 1), speed.mean(-1))


#: The rules of :func:`rollout_speed`.
ROLLOUT_SPEEDS = ("mean", "chord")


def rollout_speed(xy: np.ndarray, dt: float, speed: np.ndarray, moving: np.ndarray,
                  rule: str = "mean") -> np.ndarray:
    """The speed a pattern candidate is rolled out at.

    ``"mean"`` (the paper's "observed speed"): :func:`observed_speed`, the mean speed of the
    moving samples of the whole observation. ``"chord"``: ``|v|`` of
    :func:`chord_velocity`, the constant-velocity model's speed over the last 0.5 s, so that
    a pattern that reverts to keeping on (the constant-velocity prior mean) keeps on as the
    constant-velocity model does; a pedestrian who slows down over the observation is
    rolled out at the slower speed.

    Parameters
    ----------
    xy : (..., T, 2) observed positions, uniform step ``dt``
    speed, moving : (..., T) from :func:`unit_velocity` of ``xy``
    rule : ``"mean"`` or ``"chord"``

    Returns
    -------
    (...) array, m/s
    """
    if rule == "mean":
        return observed_speed(speed, moving)
    if rule == "chord":
        return np.linalg.norm(chord_velocity(xy, dt), axis=-1)
    raise ValueError(f"rollout speed rule must be one of {ROLLOUT_SPEEDS}, got {rule!r}")
