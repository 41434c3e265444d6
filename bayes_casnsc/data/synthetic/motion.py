"""The walking clock of one pedestrian: speed fluctuation, progress and lateral wander.

A pedestrian's motion is first simulated on its own *walking clock* (time since spawn as if it
never stopped), on a grid of step ``dt``: the speed is the preferred speed times an
Ornstein-Uhlenbeck (OU) fluctuation (clipped to +-25 %), the progress is its running sum, and
the lateral wander is a low-passed OU process, softly clipped with ``tanh``. Waiting at a
crosswalk (:mod:`.waiting`) later maps the real clock onto this walking clock.

The noise processes are white noise convolved with unit-norm kernels (:func:`_unit_kernel`,
:func:`_smooth_kernel`), so each draws ``n + len(kernel) - 1`` standard normals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .behaviour import Behaviour


def _unit_kernel(dt: float, tau: float) -> np.ndarray:
    """Unit-norm exponential kernel ``(K,)`` of an OU process with time constant ``tau``."""
    a = math.exp(-dt / tau)
    k = a ** np.arange(int(math.ceil(5 * tau / dt)) + 1)
    return k / np.linalg.norm(k)


def _smooth_kernel(dt: float, tau: float) -> np.ndarray:
    """Unit-norm kernel of an OU process (time constant ``tau``) low-passed at 0.6 s."""
    k = np.convolve(_unit_kernel(dt, tau), _unit_kernel(dt, 0.6))
    return k / np.linalg.norm(k)


def _filtered(rng: np.random.Generator, n: int, kernel: np.ndarray) -> np.ndarray:
    """Stationary unit-variance filtered white noise of length ``n``: ``(n,)``."""
    eps = rng.standard_normal(n + len(kernel) - 1)
    return np.convolve(eps, kernel, mode="valid")


@dataclass(frozen=True)
class _Clock:
    """The walking-clock processes of one pedestrian, all ``(N,)`` on the grid ``tau_grid``.

    Attributes
    ----------
    tau_grid : (N,) walking-clock times ``dt * k`` (s)
    vel : (N,) speed (m/s)
    s_base : (N,) path length reached (m)
    wander : (N,) lateral offset from the route centre line (m)
    """

    tau_grid: np.ndarray
    vel: np.ndarray
    s_base: np.ndarray
    wander: np.ndarray

    @property
    def n_grid(self) -> int:
        """Number ``N`` of grid points."""
        return len(self.tau_grid)


def _walking_clock(rng: np.random.Generator, v0: float, s_bound: float, dt: float,
                   b: Behaviour, k_speed: np.ndarray, k_wander: np.ndarray) -> _Clock:
    """Speed, progress and wander of a pedestrian with preferred speed ``v0``.

    The grid is long enough to cover ``s_bound`` metres at 75 % of ``v0``. Draws the speed
    noise, then the wander noise.
    """
    n_grid = int(math.ceil(s_bound / (0.75 * v0 * dt))) + 2
    fac = np.clip(1.0 + b.speed_noise * _filtered(rng, n_grid, k_speed), 0.75, 1.25)
    vel = v0 * fac  # (N,)
    tau_grid = dt * np.arange(n_grid)
    s_base = np.r_[0.0, np.cumsum(vel[:-1] * dt)]  # (N,)
    wc = 2.5 * b.wander_std
    wander = b.wander_std * _filtered(rng, n_grid, k_wander)
    wander = wc * np.tanh(wander / wc) if wc > 0 else wander
    return _Clock(tau_grid=tau_grid, vel=vel, s_base=s_base, wander=wander)
