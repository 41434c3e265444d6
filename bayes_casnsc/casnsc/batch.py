"""The stages of a batched prediction (Algorithm 1, lines 11-13, for ``P`` pedestrians).

1. :func:`observe`: the observation window of every pedestrian, its features ``X'``, unit
   velocities ``v'`` (in the feature set's velocity frame), the likelihood mask, the rollout
   speed and start direction;
2. :func:`source_log_likelihoods`: ``log P(t' | GP^uni_k)`` of every pedestrian under every
   unitary pattern (eq. 3); ``k_hat`` is the argmax;
3. the candidate rows (:mod:`.candidates`) and :func:`candidate_log_likelihoods`,
   ``log P(t' | GP_{k j})`` in the entry layout of the GP bank;
4. the rollouts (:func:`~.rollout.rollout_entries`);
5. :func:`assemble`: back to padded ``(P, J)`` tensors, ``w = softmax(beta ll + log prior)``;
6. :func:`with_behaviours`, then :func:`with_intent_calibration`, when the model has them.

The estimator's :meth:`~bayes_casnsc.casnsc.CASNSC.predict_batch` calls them in this order.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..data.tracks import Track
from ..evaluation.intent import intent_class
from ..exceptions import DataError, DataWarning, ParameterError
from ..features import FeatureSet
from ..kinematics import rollout_speed, start_direction, unit_velocity
from ..patterns.bank import GPEntries
from ..patterns.data import velocity_targets
from ..prediction import BatchPrediction
from .candidates import CandidateRows
from .intent_calibration import IntentCalibration, candidate_ratio

__all__ = ["Observation", "observation_window", "min_observed_samples", "likelihood_mask",
           "observe", "source_log_likelihoods", "candidate_log_likelihoods", "assemble",
           "with_behaviours", "with_intent_calibration", "MIN_OBSERVED_FRACTION", "MIN_OBSERVED_SAMPLES", "MAX_T_NOW_GAP_S"]

#: An observation must hold, in its last ``obs_s`` seconds and before any resampling, at
#: least this share of the ``round(obs_s / dt)`` steps of the window at ``dt``
#: (:func:`min_observed_samples`). A quarter accepts every tracker at 2.5 Hz or faster with
#: the default ``dt = 0.1`` s (ETH/UCY's 2.5 Hz gives 7 samples in 2.5 s, SinD's 10 Hz 26)
#: and refuses a window interpolated from a few points (two points would become 26 samples
#: on a straight line, with a heading and a speed read from nothing).
MIN_OBSERVED_FRACTION = 0.25

#: ... and never fewer than this many samples (a turn needs three points).
MIN_OBSERVED_SAMPLES = 3


def min_observed_samples(dt: float, obs_s: float) -> int:
    r"""Fewest raw samples an observation needs in its last ``obs_s`` seconds:

    .. math:: n_{min} = \max\big(3, \lceil 0.25\, \mathrm{round}(obs_s / dt) \rceil\big)

    (:data:`MIN_OBSERVED_SAMPLES`, :data:`MIN_OBSERVED_FRACTION`): 7 for the defaults
    ``dt = 0.1``, ``obs_s = 2.5``; 3 for ETH/UCY's ``dt = 0.4``, ``obs_s = 3.2``.
    """
    steps = int(round(obs_s / dt))
    return max(MIN_OBSERVED_SAMPLES, math.ceil(MIN_OBSERVED_FRACTION * steps - 1e-9))


def observation_window(observed: Track, dt: float, obs_s: float) -> Track:
    """The last ``obs_s`` seconds of ``observed``, resampled to ``dt`` if needed.

    Raises :class:`~bayes_casnsc.exceptions.DataError` when the track is shorter than the
    window (``round(obs_s / dt) + 1`` samples), or when it has fewer than
    :func:`min_observed_samples` samples of its own in the window
    (``t >= t_last - obs_s``, counted before resampling).
    """
    if not isinstance(observed, Track):
        raise ParameterError(f"observed must be a Track, got {type(observed).__name__}")
    tr = observed if observed.is_uniform(dt) else observed.resample(dt)
    n_obs = int(round(obs_s / dt)) + 1
    if len(tr) < n_obs:
        raise DataError(
            f"observed track {observed.track_id!r} has {len(tr)} samples at dt={dt}; "
            f"the observation window of {obs_s} s needs {n_obs}"
        )
    n_min = min_observed_samples(dt, obs_s)
    t_first = observed.t[-1] - obs_s
    n_raw = int(np.count_nonzero(observed.t >= t_first - 1e-6))
    if n_raw < n_min:
        raise DataError(
            f"observed track {observed.track_id!r} has {n_raw} samples in its last {obs_s:g} s "
            f"(t from {t_first:.6g} to {observed.t[-1]:.6g} s); an observation needs at least "
            f"{n_min} ({MIN_OBSERVED_FRACTION:g} of the window's {int(round(obs_s / dt))} "
            f"steps at dt={dt:g}) before it is resampled: too few observed samples to read a "
            "heading and a speed from")
    return tr.slice_time(tr.t[-n_obs], tr.t[-1]) if len(tr) > n_obs else tr


def likelihood_mask(moving: np.ndarray) -> np.ndarray:
    """Samples that enter the likelihoods: the moving ones, or all of a track with fewer
    than two moving samples (a pedestrian standing still carries no heading).

    ``moving : (..., n)`` bool; returns the same shape.
    """
    mask = np.array(moving, dtype=bool, copy=True)
    mask[mask.sum(-1) < 2] = True
    return mask


@dataclass(frozen=True, eq=False)
class Observation:
    """The observed windows of ``P`` pedestrians (``n`` samples each).

    Attributes
    ----------
    xy : (P, n, 2) array; t : (P, n) array
    X : (P, n, d) tensor, features at each sample's own time
    U : (P, n, 2) tensor, unit velocities in the feature set's velocity frame (with the
        heading prior: their residuals from the causal heading, as the patterns were fitted)
    mask : (P, n) bool tensor, :func:`likelihood_mask`
    speed : (P,) array, rollout speed (m/s); start : (P, 2) array, start direction
    t_now : (P,) array, prediction times
    pace_change : (P,) array, ``|mean speed - chord speed|`` of each observation (m/s; the
        two rules of :func:`~bayes_casnsc.kinematics.rollout_speed`)
    """

    xy: np.ndarray
    t: np.ndarray
    X: torch.Tensor
    U: torch.Tensor
    mask: torch.Tensor
    speed: np.ndarray
    start: np.ndarray
    t_now: np.ndarray
    pace_change: np.ndarray

    def __len__(self) -> int:
        return int(self.xy.shape[0])


#: A prediction starts from the last observed position: ``t_now`` may lie at most this many
#: seconds after the last observed sample (and not before it).
MAX_T_NOW_GAP_S = 1.0


def _prediction_times(t_now, last: np.ndarray, tracks: Sequence[Track] = ()) -> np.ndarray:
    """``t_now (P,)``: the last observed times by default; a given time must lie in
    ``[t_last, t_last + MAX_T_NOW_GAP_S]`` of its track (an earlier one would put future
    samples in the observation, a later one start the rollout from a stale position)."""
    P = last.shape[0]
    if t_now is None:
        return last
    if not (np.ndim(t_now) == 0 or len(t_now) == P):
        raise ParameterError(f"t_now must be one time or {P} times, got {len(t_now)}")
    tn = np.broadcast_to(np.asarray(t_now, dtype=np.float64), (P,)).copy()
    if not np.all(np.isfinite(tn)):
        raise ParameterError(f"t_now must be finite, got {tn}")
    gap = tn - last
    bad = np.flatnonzero((gap < -1e-6) | (gap > MAX_T_NOW_GAP_S + 1e-9))
    if len(bad):
        i = int(bad[0])
        tid = tracks[i].track_id if len(tracks) > i else i
        raise DataError(
            f"t_now = {tn[i]:.6g} s disagrees with observed track {tid!r}, whose last sample "
            f"is at t = {last[i]:.6g} s ({len(bad)} of {P} such): a prediction starts from the "
            f"last observed position, so t_now must lie within {MAX_T_NOW_GAP_S:g} s after it "
            "(pass the track up to t_now, or t_now=None)")
    return tn


def _check_signal_span(scene, tn: np.ndarray) -> None:
    """Warn (:class:`~bayes_casnsc.exceptions.DataWarning`) when prediction times lie outside
    the scene's signal timeline: the signals read ``UNKNOWN`` there."""
    sig = getattr(scene, "signals", None)
    if sig is None or not sig.signal_ids:
        return
    out = (tn < sig.t_start) | (tn > sig.t_end)
    if out.any():  # one message per timeline (shown once by Python's default filter)
        warnings.warn(
            f"prediction times outside the signal timeline [{sig.t_start:.6g}, "
            f"{sig.t_end:.6g}] s: the signals read UNKNOWN there (real recordings often start "
            "before the first known change; elsewhere, is t_now in the recording's clock?)",
            DataWarning, stacklevel=4)


def observe(tracks: Sequence[Track], fs: FeatureSet, scene, t_now, *, dt: float, obs_s: float,
            min_speed: float, dtype: torch.dtype, device: torch.device,
            heading_prior: bool = False, speed_rule: str = "mean") -> Observation:
    """Stage 1: the observation windows of ``P`` tracks and everything read from them
    (the rollouts' speed by ``speed_rule``, :func:`~bayes_casnsc.kinematics.rollout_speed`)."""
    obs = [observation_window(o, dt, obs_s) for o in tracks]
    if not obs:
        raise ParameterError("predict_batch needs at least one observed track")
    xy = np.stack([tr.xy for tr in obs])  # (P, n, 2)
    ts = np.stack([tr.t for tr in obs])  # (P, n)
    P, n = ts.shape
    tn = _prediction_times(t_now, ts[:, -1], obs)
    if fs.needs_scene:
        _check_signal_span(scene, tn)
    u, speed, moving = unit_velocity(xy, dt, min_speed)
    kw = dict(dtype=dtype, device=device)
    X = fs(xy.reshape(-1, 2), ts.reshape(-1), scene)  # (P*n, d)
    U = velocity_targets(xy, u, fs.rotations(xy.reshape(-1, 2), scene), heading_prior)
    by_rule = {r: rollout_speed(xy, dt, speed, moving, r) for r in ("mean", "chord")}  # (P,)
    return Observation(
        xy=xy, t=ts, X=torch.as_tensor(X, **kw).reshape(P, n, -1),
        U=torch.as_tensor(U, **kw).reshape(P, n, 2),
        mask=torch.as_tensor(likelihood_mask(moving), device=device),
        speed=(by_rule[speed_rule] if speed_rule in by_rule
               else rollout_speed(xy, dt, speed, moving, speed_rule)),  # (an unknown rule raises)
        start=start_direction(xy), t_now=tn,
        pace_change=np.abs(by_rule["mean"] - by_rule["chord"]))


def source_log_likelihoods(uni: GPEntries, uni_k: Sequence[int], K: int, obs: Observation,
                           memory_mb: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Stage 2: ``log P(t' | GP^uni_k)``, ``(P, K)`` (``-inf`` for atoms without a pattern),
    and the latent predictive variances at each pedestrian's last sample, ``(K_u, P, 2)``
    (the novelty's support, :func:`~.novelty.support_from_variances`, reads them instead of
    predicting that sample again).

    ``uni`` holds the unitary patterns ``uni_k`` (one entry each); pedestrians are processed
    in chunks that keep one ``(K_u, 2, m, N+1)`` product within ``memory_mb``.
    """
    P, n = obs.mask.shape
    Ku = len(uni_k)
    step = max(1, uni.rows_per_chunk(n, memory_mb) // Ku)
    ll_src = torch.full((P, K), -math.inf, dtype=obs.X.dtype, device=obs.X.device)
    var_last = torch.empty(Ku, P, 2, dtype=obs.X.dtype, device=obs.X.device)
    cols = torch.as_tensor(list(uni_k), device=obs.X.device)
    for a in range(0, P, step):
        b = min(P, a + step)
        m = (b - a) * n
        ll, var = uni.log_likelihood(obs.X[a:b].reshape(1, m, -1).expand(Ku, m, -1),
                                     obs.U[a:b].reshape(1, m, 2).expand(Ku, m, 2),
                                     obs.mask[a:b].reshape(1, m).expand(Ku, m),
                                     return_var=True)  # (Ku, m), (Ku, m, 2)
        ll_src[a:b, cols] = ll.reshape(Ku, b - a, n).sum(-1).T
        var_last[:, a:b] = var.reshape(Ku, b - a, n, 2)[:, :, -1]
    return ll_src, var_last


def candidate_log_likelihoods(ent: GPEntries, ped: torch.Tensor, valid: torch.Tensor,
                              obs: Observation, memory_mb: float) -> torch.Tensor:
    """Stage 3: ``log P(t' | GP_{k j})`` of every candidate row in the entry layout.

    Parameters
    ----------
    ent : the ``E`` entries' GP parameters
    ped : (E, c) long, the pedestrian of each slot; valid : (E, c) bool, real rows

    Returns
    -------
    (E, c) tensor
    """
    E, c = ped.shape
    n = obs.mask.shape[1]
    step = ent.rows_per_chunk(c * n, memory_mb)
    out = torch.empty(E, c, dtype=obs.X.dtype, device=obs.X.device)
    for a in range(0, E, step):
        b = min(E, a + step)
        pe = ped[a:b]
        msk = obs.mask[pe] & valid[a:b, :, None]  # (e, c, n)
        ll = ent[a:b].log_likelihood(obs.X[pe].reshape(b - a, c * n, -1),
                                     obs.U[pe].reshape(b - a, c * n, 2),
                                     msk.reshape(b - a, c * n))
        out[a:b] = ll.reshape(b - a, c, n).sum(-1)
    return out


def assemble(rows: CandidateRows, slot: np.ndarray, paths_e: torch.Tensor, std_e: torch.Tensor,
             ll_e: torch.Tensor, obs: Observation, k_hat: np.ndarray, ll_src: torch.Tensor, *,
             temperature: float, std_scale: float, dt: float, H: int,
             timing: dict) -> BatchPrediction:
    """Stage 5: the entry layout back to padded ``(P, J)`` tensors and the weights
    ``w = softmax_J(beta ll + log prior)`` (padding: weight 0, atom ``-1``)."""
    dev, dtype = paths_e.device, paths_e.dtype
    kw = dict(dtype=dtype, device=dev)
    P = len(obs)
    J = int(rows.slot.max()) + 1
    e_idx, c_idx = np.nonzero(slot >= 0)
    r = slot[e_idx, c_idx]
    pi = torch.as_tensor(rows.ped[r], device=dev)
    pj = torch.as_tensor(rows.slot[r], device=dev)
    ei = torch.as_tensor(e_idx, device=dev)
    ci = torch.as_tensor(c_idx, device=dev)
    paths = torch.zeros(P, J, H, 2, **kw)
    std = torch.zeros(P, J, H, **kw)
    lls = torch.full((P, J), -math.inf, **kw)
    paths[pi, pj] = paths_e[ei, ci]
    std[pi, pj] = std_e[ei, ci]
    lls[pi, pj] = ll_e[ei, ci]
    atoms = torch.full((P, J), -1, dtype=torch.long, device=dev)
    atoms[pi, pj] = torch.as_tensor(rows.atom[r], device=dev)
    cmask = atoms >= 0
    lp = torch.zeros(P, J, **kw)
    lp[pi, pj] = torch.as_tensor(rows.log_prior[r], **kw)
    lp = torch.where(cmask, lp, torch.full_like(lp, -math.inf))
    weights = torch.softmax(float(temperature) * lls.nan_to_num(neginf=0.0) + lp, dim=1)
    return BatchPrediction(
        paths=paths, std=float(std_scale) * std, weights=weights, mask=cmask, atoms=atoms,
        log_likelihoods=lls, log_prior=lp, source_atom=torch.as_tensor(k_hat),
        source_log_likelihoods=ll_src, p0=torch.as_tensor(obs.xy[:, -1], **kw),
        t_now=torch.as_tensor(obs.t_now, **kw), t=torch.as_tensor(dt * np.arange(1, H + 1), **kw),
        timing=timing, pace_change=torch.as_tensor(obs.pace_change, **kw))


def with_behaviours(pred: BatchPrediction, behaviour, temperature: float) -> BatchPrediction:
    r"""Stage 6 (with behaviours): the behaviours' candidates before the patterns'.

    ``behaviour`` is a :class:`~bayes_casnsc.behaviours.BehaviourPrediction` with
    ``proba (P, B + 1)`` over ``(behaviours..., pattern)``. The weights become
    ``(p_1, ..., p_B, p_pattern w_1, ..., p_pattern w_J)``, and the stored log prior is
    rewritten so that ``weights = softmax(beta ll + log prior)`` still holds: a behaviour has
    ``ll = 0`` and ``log prior = log p_b``; a pattern candidate keeps its ``ll`` and gets
    ``lp_j + log p_pattern - logsumexp_j'(beta ll_j' + lp_j')``.
    """
    dev, dtype = pred.paths.device, pred.paths.dtype
    kw = dict(dtype=dtype, device=dev)
    P = len(pred)
    B = int(behaviour.paths.shape[1])
    proba = torch.as_tensor(behaviour.proba, **kw)  # (P, B + 1)
    eta = float(temperature) * pred.log_likelihoods.nan_to_num(neginf=0.0) + pred.log_prior
    lp_pat = pred.log_prior + torch.log(proba[:, B:]) - torch.logsumexp(eta, 1, keepdim=True)
    lp = torch.cat([torch.log(proba[:, :B]), lp_pat], 1)  # (P, B + J)
    ll = torch.cat([torch.zeros(P, B, **kw), pred.log_likelihoods], 1)
    weights = torch.softmax(float(temperature) * ll.nan_to_num(neginf=0.0) + lp, dim=1)
    atoms = torch.as_tensor(behaviour.atoms, dtype=torch.long, device=dev).expand(P, B)
    return BatchPrediction(
        paths=torch.cat([torch.as_tensor(behaviour.paths, **kw), pred.paths], 1),
        std=torch.cat([torch.as_tensor(behaviour.std, **kw), pred.std], 1),
        weights=weights, mask=torch.cat([torch.ones(P, B, dtype=torch.bool, device=dev),
                                         pred.mask], 1),
        atoms=torch.cat([atoms, pred.atoms], 1), log_likelihoods=ll, log_prior=lp,
        source_atom=pred.source_atom, source_log_likelihoods=pred.source_log_likelihoods,
        p0=pred.p0, t_now=pred.t_now, t=pred.t, timing=pred.timing,
        pace_change=pred.pace_change)


def with_intent_calibration(pred: BatchPrediction, calibration: IntentCalibration,
                            observed_xy: np.ndarray, dt: float) -> BatchPrediction:
    r"""Stage 7 (with an intent correction): every candidate's weight scaled by
    :math:`q_{c_j} / p_{c_j}` of its class (:mod:`.intent_calibration`), the class of its mean
    path after the observation (:func:`~bayes_casnsc.evaluation.intent.intent_class`).

    The stored log prior gains :math:`\log(q_{c_j} / p_{c_j})`, so that ``weights =
    softmax(beta ll + log prior)`` still holds.

    Parameters
    ----------
    pred : BatchPrediction of ``P`` pedestrians
    calibration : IntentCalibration
    observed_xy : (P, n, 2) array, the observations the candidates follow
    dt : float, the step (s)
    """
    dev = pred.paths.device
    classes = torch.as_tensor(intent_class(observed_xy, pred.paths.cpu().numpy(), dt),
                              device=dev)  # (P, J)
    ratio = candidate_ratio(pred.weights, classes, calibration)  # (P, J)
    keep = pred.mask & (ratio > 0)
    weights = pred.weights * ratio
    weights = weights / weights.sum(1, keepdim=True)
    lp = torch.where(keep, pred.log_prior + torch.log(torch.where(keep, ratio,
                                                                  torch.ones_like(ratio))),
                     torch.where(pred.mask, torch.full_like(ratio, -torch.inf), pred.log_prior))
    return dataclasses.replace(pred, weights=weights, log_prior=lp)
