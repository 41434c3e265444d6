"""Baselines behind the prediction-set interface: the constant-velocity model and the
training data's intent base rates.

Schöller et al., "What the constant velocity model can teach us about pedestrian motion
prediction" (RA-L 2020): extrapolate the velocity of the last ``window_s`` seconds.
:class:`BaseRates` answers "will this pedestrian go straight, turn left, turn right or stop?"
without looking at the pedestrian: the class frequencies of the training windows.
"""

from __future__ import annotations

import numpy as np

from .base import Estimator
from .data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, DEFAULT_OBS_S, Track
from .exceptions import DataError, ParameterError
from .kinematics import chord_velocity
from .prediction import PredictionSet
from .validation import check_number

__all__ = ["ConstantVelocity", "BaseRates"]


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


class BaseRates(ConstantVelocity):
    """The training data's intent class frequencies, beside constant velocity's path.

    ``fit`` counts the intent classes (:func:`~bayes_casnsc.evaluation.intent.intent_class`:
    straight, left, right, stop) of every sliding window of the training tracks
    (:func:`~bayes_casnsc.evaluation.protocols.sliding_cases`, one window a second of a
    moving pedestrian, ``obs_s`` observed and ``horizon_s`` ahead); every prediction gives
    these frequencies as its intent probabilities (``info["intent"]``), whatever the
    observation. Its positions are constant velocity's (one candidate), so its spatial
    figures are CVM's by construction: the row separates what the intent probabilities add
    from what the paths add.

    Parameters
    ----------
    obs_s : float, the training windows' observation (default 2.5 s)
    window_s, horizon_s, dt, std0, std_rate : as :class:`ConstantVelocity`

    Attributes (after :meth:`fit`)
    ------------------------------
    rates_ : (4,) array, the class frequencies in the order of
        :data:`~bayes_casnsc.evaluation.intent.INTENTS`
    n_windows_ : int, the training windows counted
    """

    method = "Base rates"

    def __init__(self, obs_s: float = DEFAULT_OBS_S, window_s: float = 0.5,
                 horizon_s: float = DEFAULT_FUTURE_S, dt: float = DEFAULT_DT,
                 std0: float = 0.05, std_rate: float = 0.3):
        super().__init__(window_s=window_s, horizon_s=horizon_s, dt=dt, std0=std0,
                         std_rate=std_rate)
        self.obs_s = obs_s

    def fit(self, tracks=None, scene=None) -> BaseRates:
        """Count the intent classes of the training windows of ``tracks``."""
        from .data.tracks import as_trackset
        from .evaluation.intent import INTENTS, intent_class
        from .evaluation.protocols import sliding_cases

        super().fit()
        check_number("obs_s", self.obs_s)
        if tracks is None:
            raise DataError("Base rates counts the classes of training windows: pass tracks")
        cases = sliding_cases(as_trackset(tracks), obs_s=self.obs_s, future_s=self.horizon_s,
                              dt=self.dt)
        if not cases:
            raise DataError(f"no training window of {self.obs_s} + {self.horizon_s} s of a "
                            "moving pedestrian to count the intent classes of")
        cls = intent_class(np.stack([c.window.observed.xy for c in cases]),
                           np.stack([c.window.future.xy for c in cases]), self.dt)
        self.rates_ = np.bincount(cls, minlength=len(INTENTS)) / len(cls)
        self.n_windows_ = len(cases)
        return self

    def _is_fitted(self) -> bool:
        return hasattr(self, "rates_")

    def predict(self, observed: Track, scene=None, t_now: float | None = None) -> PredictionSet:
        """Constant velocity's path with the base rates as intent probabilities."""
        pred = super().predict(observed, scene, t_now)
        pred.info["intent"] = self.rates_.copy()
        return pred
