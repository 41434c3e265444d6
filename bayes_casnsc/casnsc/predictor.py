"""Prediction as a function of a fitted state and the observations (Algorithm 1, lines 11-13).

:class:`Predictor` runs the stages of :mod:`.batch` on a :class:`~.state.FittedState` with
the settings of :class:`PredictConfig`: observe, source likelihoods, candidate rows
(:mod:`.candidates`) with the state's transition prior (:mod:`.priors`) and their
likelihoods, rollouts (:mod:`.rollout`) with the configured rollout rule, weights, the
behaviours, the optional merge of duplicates and the novelty flags. The estimator's
``predict_batch`` is one call of it; the held-out model selection predicts the same inner
state with each rollout rule it compares (a different ``config``, never a patched model).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..data.tracks import Track
from ..exceptions import ParameterError
from ..features import get_feature_set
from ..patterns.bank import GPBank, GPEntries, entry_layout
from ..prediction import BatchPrediction
from ..reduction import merge_duplicates as merge_candidates
from ..scene.scene import Scene
from ..validation import check_number
from . import batch as B
from .candidates import candidate_rows, candidate_set, source_sets
from .novelty import observation_scores
from .provenance import check_scene
from .rollout import observed_speed_spread, rollout_entries, with_speed_spread
from .state import FittedState, RolloutRule

__all__ = ["PredictConfig", "Predictor", "check_merge_level"]


def check_merge_level(level) -> None:
    """``merge_duplicates`` is None or a level in (0, 1)."""
    if level is None:
        return
    check_number("merge_duplicates", level, 0.0)
    if level >= 1.0:
        raise ParameterError(
            f"merge_duplicates is a level in (0, 1) (or None: off), got {level!r}")


@dataclass(frozen=True)
class PredictConfig:
    """The estimator parameters prediction reads.

    Attributes
    ----------
    feature_set : str; dt, obs_s, horizon_s, min_speed : float (the estimator's)
    rule : RolloutRule, the rollout speed and speed spread
    merge_duplicates : float in (0, 1) or None (:func:`~bayes_casnsc.reduction.merge_duplicates`)
    """

    feature_set: str
    dt: float
    obs_s: float
    horizon_s: float
    min_speed: float
    rule: RolloutRule = RolloutRule()
    merge_duplicates: float | None = None

    @property
    def H(self) -> int:
        """Prediction steps ``round(horizon_s / dt)``."""
        return int(round(self.horizon_s / self.dt))


class Predictor:
    """Predict from a fitted state.

    Parameters
    ----------
    state : FittedState
    config : PredictConfig
    """

    def __init__(self, state: FittedState, config: PredictConfig):
        self.state = state
        self.config = config

    # the window sizes that held-out cases and novelty windows are cut with
    dt = property(lambda self: self.config.dt)
    obs_s = property(lambda self: self.config.obs_s)
    horizon_s = property(lambda self: self.config.horizon_s)

    def with_rule(self, rule: RolloutRule) -> Predictor:
        """The same state predicting with another rollout rule."""
        return Predictor(self.state, dataclasses.replace(self.config, rule=rule))

    def candidates(self, k_hat: int) -> list[int]:
        """Next atoms considered from source atom ``k_hat``
        (:func:`~bayes_casnsc.transitions.counts.candidate_set` over the fitted patterns)."""
        s = self.state
        return candidate_set(s.transitions, s.ends, int(k_hat),
                             has_pattern=lambda k, j: (k, j) in s.gps)

    def bank_state(self, dtype: torch.dtype, device: str | torch.device,
                   variance: str = "exact", rank: int | None = None
                   ) -> tuple[GPBank, dict, list[int], GPEntries]:
        """The bank, the bank index of each pattern ``(i, j)``, the atoms with a unitary
        pattern and their entries (built once per state, dtype, device, variance mode and
        rank: :class:`~.state.StateCache`)."""
        cache = self.state.cache.banks
        key = (dtype, str(torch.device(device)), variance, rank)
        if key not in cache:
            gps = self.state.gps
            keys = sorted(gps)
            bank = GPBank([gps[k] for k in keys], dtype=dtype, device=device,
                          variance=variance, rank=rank)
            index = {k: g for g, k in enumerate(keys)}
            uni = [k for k in range(self.state.n_atoms) if (k, k) in gps]
            cache[key] = (bank, index, uni, bank.subset([index[(k, k)] for k in uni]))
        return cache[key]

    def observe_sources(self, observed_tracks, scene, t_now, dtype, device, memory_mb,
                        lap=lambda name: None, variance="exact", rank=None):
        """Stages 1-2: the bank state, the observation, and the source log likelihoods
        ``(P, K)`` with the unitary patterns' latent variances at the last samples ``(K_u, P,
        2)`` (:func:`~.batch.source_log_likelihoods`)."""
        cfg = self.config
        fs = get_feature_set(cfg.feature_set)
        if fs.needs_scene and scene is None:
            raise ParameterError(f"feature set {fs.name!r} needs a scene to predict; got None")
        if isinstance(observed_tracks, Track):
            raise ParameterError("predict_batch takes a sequence of Tracks; use predict for one")
        check_scene(self.state.provenance, self.state.cache.scene_checks, scene)
        state = self.bank_state(dtype, device, variance, rank)
        bank, _, uni_k, uni = state
        obs = B.observe(observed_tracks, fs, scene, t_now, dt=cfg.dt, obs_s=cfg.obs_s,
                        min_speed=cfg.min_speed, dtype=dtype, device=bank.device,
                        heading_prior=self.state.heading_prior, speed_rule=cfg.rule.speed)
        lap("observed_s")
        return state, obs, B.source_log_likelihoods(uni, uni_k, self.state.n_atoms, obs,
                                                    memory_mb)

    @torch.inference_mode()
    def predict_batch(self, observed_tracks: Sequence[Track], scene: Scene | None = None,
                      t_now: Sequence[float] | float | None = None, *,
                      device: str | torch.device = "cpu", dtype: torch.dtype = torch.float64,
                      memory_mb: float = 64.0, variance: str = "exact",
                      variance_rank: int | None = None) -> BatchPrediction:
        """:meth:`CASNSC.predict_batch <bayes_casnsc.casnsc.CASNSC.predict_batch>` (the
        parameters and the returned shapes are documented there)."""
        t_start = time.perf_counter()
        timing: dict[str, float] = {}

        def lap(name: str) -> None:
            timing[name] = time.perf_counter() - t_start - sum(timing.values())

        s, cfg, H = self.state, self.config, self.config.H
        (bank, gidx, _, uni), obs, (ll_src, var_last) = self.observe_sources(
            observed_tracks, scene, t_now, dtype, device, memory_mb, lap, variance,
            variance_rank)  # ll_src (P, K)
        k_hat = ll_src.argmax(1).cpu().numpy()
        lap("source_s")
        rows, slot, ent, sped = self._entry_rows(bank, gidx, k_hat)
        rows = rows.with_log_prior(s.prior.row_log_prior(rows, obs, scene))
        ped_t = torch.as_tensor(sped, device=bank.device)
        valid = torch.as_tensor(slot >= 0, device=bank.device)
        ll_e = B.candidate_log_likelihoods(ent, ped_t, valid, obs, memory_mb)  # (E, c)
        lap("candidates_s")
        paths_e, std_e = self._rollout(ent, obs, sped, scene, memory_mb)
        std_e = self._with_spread(std_e, obs, sped, dtype, bank.device)
        lap("rollout_s")
        pred = B.assemble(rows, slot, paths_e, std_e, ll_e, obs, k_hat, ll_src,
                          temperature=s.tempering.temperature,
                          std_scale=s.tempering.std_scale, dt=cfg.dt, H=H, timing=timing)
        if s.behaviour_model is not None:
            pred = B.with_behaviours(pred, s.behaviour_model.predict(obs.xy, obs.t_now, scene),
                                     s.tempering.temperature)
            lap("behaviours_s")
        if s.intent_calibration is not None and not s.intent_calibration.is_identity:
            pred = B.with_intent_calibration(pred, s.intent_calibration, obs.xy, cfg.dt)
            lap("intent_s")
        if cfg.merge_duplicates is not None:
            check_merge_level(cfg.merge_duplicates)  # may be set after the fit
            pred = merge_candidates(pred, cfg.merge_duplicates)
            lap("merge_s")
        if s.novelty is not None:
            ell, sup = observation_scores(uni, ll_src, obs, var_last)  # (P,), (P,)
            pred = dataclasses.replace(pred, novelty=torch.as_tensor(ell),
                                       support=torch.as_tensor(sup),
                                       novel=torch.as_tensor(s.novelty.flags(ell, sup)))
        timing["total_s"] = time.perf_counter() - t_start
        return pred

    def _with_spread(self, std_e: torch.Tensor, obs: B.Observation, sped: np.ndarray,
                     dtype: torch.dtype, device) -> torch.Tensor:
        """The rule's speed spread added to the pattern candidates' std ``(E, c, H)``."""
        spread, H, kw = self.config.rule.spread, self.config.H, dict(dtype=dtype, device=device)
        if spread == "training":
            sp = self.state.speed_std
            if sp is None or len(sp) != H:
                raise ParameterError(
                    "speed_spread='training' reads the spread fitted with the model "
                    f"(speed_std_ {None if sp is None else len(sp)} steps, the horizon has "
                    f"{H}): refit after changing speed_spread or horizon_s")
            return with_speed_spread(std_e, torch.as_tensor(sp, **kw))
        if spread == "observed":
            t = torch.as_tensor(self.config.dt * np.arange(1, H + 1), **kw)
            return with_speed_spread(std_e, observed_speed_spread(
                torch.as_tensor(obs.pace_change[sped], **kw), t))  # (E, c, H)
        return std_e

    def _entry_rows(self, bank, gidx, k_hat: np.ndarray):
        """Stage 3's layout: the candidate rows of the sources ``k_hat (P,)``, their entries
        in the bank and the pedestrian of each entry slot ``(E, c)``
        (:func:`~.batch.entry_layout`; the log prior is not set)."""
        rows = candidate_rows(source_sets(k_hat), self.candidates, gidx)
        entry_gp, slot = entry_layout(rows.gp)  # (E,), (E, c)
        sped = rows.ped[np.where(slot >= 0, slot, 0)]  # (E, c) pedestrian of each slot
        return rows, slot, bank.subset(entry_gp, gather=False), sped

    def _rollout(self, ent, obs: B.Observation, sped: np.ndarray, scene: Scene | None,
                 memory_mb: float, variances: bool = True):
        """Stage 4: :func:`~.rollout.rollout_entries` of the entries from each slot's
        pedestrian ``sped (E, c)``: paths ``(E, c, H, 2)`` and std ``(E, c, H)`` (None
        without ``variances``)."""
        cfg = self.config
        kw = dict(dtype=obs.X.dtype, device=ent.C.device)
        program = get_feature_set(cfg.feature_set).batch_program(
            scene, obs.t_now, obs.X.dtype, ent.C.device)
        return rollout_entries(
            ent, program, torch.as_tensor(obs.xy[:, -1][sped], **kw),
            torch.as_tensor(sped, device=ent.C.device), torch.as_tensor(obs.speed[sped], **kw),
            torch.as_tensor(obs.start[sped], **kw), cfg.H, cfg.dt, memory_mb,
            heading_prior=self.state.heading_prior, variances=variances)

    @torch.inference_mode()
    def pattern_paths(self, observed_tracks: Sequence[Track], scene: Scene | None,
                      t_now: Sequence[float], memory_mb: float = 64.0) -> list[np.ndarray]:
        """The paths of each pedestrian's pattern candidates, ``(J_p, H, 2)`` each, as
        :meth:`predict_batch` rolls them out, without what only their weights and spreads
        need (the candidates' likelihoods and priors, the rollout's variances): the paths
        that the behaviour labels compare (:func:`~bayes_casnsc.behaviours.labels.
        behaviour_labels`)."""
        (bank, gidx, _, _), obs, (ll_src, _) = self.observe_sources(
            observed_tracks, scene, t_now, torch.float64, "cpu", memory_mb)
        rows, slot, ent, sped = self._entry_rows(bank, gidx, ll_src.argmax(1).cpu().numpy())
        paths_e, _ = self._rollout(ent, obs, sped, scene, memory_mb, variances=False)
        e_idx, c_idx = np.nonzero(slot >= 0)
        r = slot[e_idx, c_idx]
        order = np.lexsort((rows.slot[r], rows.ped[r]))  # by pedestrian, then slot
        flat = paths_e[torch.as_tensor(e_idx[order]), torch.as_tensor(c_idx[order])].numpy()
        bounds = np.searchsorted(rows.ped[r][order], np.arange(len(obs) + 1))  # (P + 1,)
        return [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
