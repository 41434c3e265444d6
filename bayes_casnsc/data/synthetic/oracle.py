r"""The route oracle: the simulator's own route probabilities over its routes.

At a track's first decision the simulator draws the route from ``info["choice_probs"]``
(:func:`~bayes_casnsc.data.synthetic.choice_probabilities`). :class:`RouteOracle` predicts
that decision with the truth a predictor can at best learn: one candidate per route of
:data:`~bayes_casnsc.data.synthetic.ROUTES`, weighted by the true choice probabilities; the
candidate of the route taken is the track's true future, the others walk the nominal centre
line of their route (the templates of :func:`~bayes_casnsc.data.synthetic.
classify_first_route`) from the decision position at the pedestrian's speed. Its accuracy,

.. math:: \mathrm{acc} = 100 \bigl(p(r^*) + \textstyle\sum_{r \ne r^*} p(r)\,
          [\theta_r < 40^\circ]\bigr),

is the best a predictor of the route can reach in expectation on the ``decision``
protocol, so that a table with an ``Oracle`` row shows how far every method is from it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely

from ...base import Estimator
from ...data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, Track, as_trackset
from ...exceptions import DataError, ParameterError
from ...prediction import PredictionSet
from ...validation import check_instance, check_number
from .behaviour import ROUTES
from .classify import _decision_of, _route_templates
from .geometry import DEFAULT_GEOMETRY, IntersectionGeometry, _corner_frame, _rotation

__all__ = ["RouteOracle"]


class RouteOracle(Estimator):
    """Predicts a simulated track's first decision with the simulator's route probabilities.

    Parameters
    ----------
    tracks : TrackSet of simulated tracks (with their ``info``) that will be predicted: the
        oracle looks each observed track up by id for its truth
    geometry : IntersectionGeometry the tracks were simulated with
    horizon_s, dt : float
    std0, std_rate : float, the positional std ``std0 + std_rate t`` of every candidate (the
        constant-velocity model's)
    """

    method = "Oracle"

    def __init__(self, tracks: Any = None, geometry: IntersectionGeometry = DEFAULT_GEOMETRY,
                 horizon_s: float = DEFAULT_FUTURE_S, dt: float = DEFAULT_DT,
                 std0: float = 0.05, std_rate: float = 0.3):
        self.tracks = tracks
        self.geometry = geometry
        self.horizon_s = horizon_s
        self.dt = dt
        self.std0 = std0
        self.std_rate = std_rate

    def fit(self, tracks: Any = None, scene: Any = None) -> RouteOracle:
        """Nothing is learned; keeps the truth of ``self.tracks``. Returns ``self``."""
        if self.tracks is None:
            raise ParameterError("RouteOracle needs the simulated tracks it will predict "
                                 "(tracks=...)")
        check_instance("geometry", self.geometry, IntersectionGeometry)
        for name in ("horizon_s", "dt"):
            check_number(name, getattr(self, name))
        self.truth_ = {tr.track_id: tr for tr in as_trackset(self.tracks)}
        return self

    def _is_fitted(self) -> bool:
        return hasattr(self, "truth_")

    def predict(self, observed: Track, scene: Any = None, t_now: float | None = None
                ) -> PredictionSet:
        """The three routes of the first decision of ``observed``'s track, with their true
        probabilities: ``paths (3, H, 2)``."""
        self._check_fitted()
        tr = self.truth_.get(observed.track_id)
        if tr is None:
            raise DataError(f"track {observed.track_id!r} is not among the oracle's tracks")
        t_now = float(observed.t[-1]) if t_now is None else float(t_now)
        corner, arm, t_dec = _decision_of(tr)
        if abs(t_now - t_dec) > 1.5 * self.dt:
            raise DataError(f"the oracle knows track {tr.track_id!r} at its first decision "
                            f"(t = {t_dec:.2f} s), not at t_now = {t_now:.2f} s")
        H = int(round(self.horizon_s / self.dt))
        t = self.dt * np.arange(1, H + 1)
        p0 = observed.xy[-1]
        future = tr.resample(self.dt) if not tr.is_uniform(self.dt) else tr
        k = int(np.argmin(np.abs(future.t - t_now)))
        true_path = future.xy[k + 1:k + 1 + H]
        if len(true_path) < H:
            raise DataError(f"track {tr.track_id!r} ends before the {self.horizon_s} s horizon")
        g = self.geometry
        M, c = _corner_frame(corner, arm, g)
        rw = _rotation(g.rotation_deg)
        offset = np.asarray(g.offset)
        q0 = ((p0 - offset) @ rw - c) @ M
        speed = float(tr.info.get("speed", np.linalg.norm(observed.xy[-1] - observed.xy[-6]) / 0.5))
        probs = tr.info["choice_probs"]
        paths = []
        for r, line in zip(ROUTES, _route_templates(float(q0[1]), g)):
            if r == tr.info["route"]:
                paths.append(true_path)
                continue
            line = line.geoms[0] if isinstance(line, shapely.MultiLineString) else line
            s0 = line.project(shapely.Point(q0))
            q = np.array([[p.x, p.y] for p in (line.interpolate(s0 + speed * ti) for ti in t)])
            paths.append((q @ M.T + c) @ rw.T + offset)
        w = np.array([float(probs[r]) for r in ROUTES])
        std = np.broadcast_to(self.std0 + self.std_rate * t, (len(ROUTES), H))
        return PredictionSet(paths=np.stack(paths), std=std, weights=w / w.sum(),
                             atoms=np.full(len(ROUTES), -1), t=t, t_now=t_now, p0=p0,
                             method=self.method, info={"routes": list(ROUTES)})
