"""Smoothed velocities, unit headings and speeds of uniformly sampled positions."""

from __future__ import annotations

import numpy as np

__all__ = ["smoothed_velocity", "unit_velocity"]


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
