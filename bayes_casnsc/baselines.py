"""Baselines behind the prediction-set interface: the constant-velocity model.

Schöller et al., "What the constant velocity model can teach us about pedestrian motion
prediction" (RA-L 2020): extrapolate the velocity of the last ``window_s`` seconds.
"""

from __future__ import annotations

import numpy as np

from .base import Estimator
from .data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, Track
from .exceptions import DataError, ParameterError
from .kinematics import chord_velocity
from .prediction import PredictionSet
from .validation import check_number

__all__ = ["ConstantVelocity"]


class ConstantVelocity(Estimator):
    """Constant-velocity prediction with a growing isotropic positional std.

    ``v = (p_T - p_{T - window_s}) / window_s``, ``p(t) = p_T + v t``, and
    ``std(t) = std0 + std_rate * t`` (documented, not fitted: ``std_rate = 0.3 m/s`` is a
    heading uncertainty of about 13 degrees at 1.3 m/s).

    Parameters
    ----------
    window_s : float, velocity window (default 0.5 s)
    horizon_s : float, prediction horizon (default 5 s)
    dt : float
    std0, std_rate : float, metres and metres per second
    """

    method = "CVM"

    def __init__(self, window_s: float = 0.5, horizon_s: float = DEFAULT_FUTURE_S,
                 dt: float = DEFAULT_DT, std0: float = 0.05, std_rate: float = 0.3):
        self.window_s = window_s
        self.horizon_s = horizon_s
        self.dt = dt
        self.std0 = std0
        self.std_rate = std_rate

    def fit(self, tracks=None, scene=None) -> ConstantVelocity:
        """Nothing to learn; returns ``self`` (for a uniform estimator interface)."""
        for name in ("window_s", "horizon_s", "dt"):
            check_number(name, getattr(self, name))
        for name in ("std0", "std_rate"):
            check_number(name, getattr(self, name), strict=False)
        self.fitted_ = True
        return self

    def predict(self, observed: Track, scene=None, t_now: float | None = None) -> PredictionSet:
        """Predict from an observed track (uniformly sampled at ``dt``)."""
        self._check_fitted()
        if not isinstance(observed, Track):
            raise ParameterError(f"observed must be a Track, got {type(observed).__name__}")
        k = int(round(self.window_s / self.dt))
        if len(observed) < k + 1:
            raise DataError(
                f"observed track {observed.track_id!r} has {len(observed)} samples; the "
                f"constant-velocity window needs {k + 1}"
            )
        t_now = float(observed.t[-1]) if t_now is None else float(t_now)
        p0 = observed.xy[-1]
        v = chord_velocity(observed.xy, self.dt, k + 1)
        H = int(round(self.horizon_s / self.dt))
        t = self.dt * np.arange(1, H + 1)
        paths = (p0[None, :] + t[:, None] * v[None, :])[None]  # (1, H, 2)
        std = (self.std0 + self.std_rate * t)[None]  # (1, H)
        return PredictionSet(paths=paths, std=std, weights=np.ones(1), atoms=np.array([-1]),
                             t=t, t_now=t_now, p0=p0, method=self.method)
