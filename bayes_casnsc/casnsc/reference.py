"""Algorithm 1 step by step with the stock gpytorch models: the benchmark's baseline and a
reference of the batched path.

Every GP evaluation (source likelihoods, candidate likelihoods, each rollout step) calls the
fitted pattern's gpytorch ``ExactGP`` in eval mode, one call per GP and step. Slow on
purpose. The rules are the library's own (observation window, likelihood mask, start
direction and speed, candidate set, count prior, velocity log likelihood, step rule), so
only the GP arithmetic differs from the batched path.
"""

from __future__ import annotations

import numpy as np
import torch

from ..features import get_feature_set
from ..kinematics import rollout_speed, start_direction, unit_velocity
from ..patterns.data import velocity_targets
from ..patterns.gp import velocity_log_likelihood
from ..prediction import PredictionSet
from ..transitions.counts import count_log_prior
from .batch import likelihood_mask, observation_window
from .rollout import next_direction, positional_std

__all__ = ["gpytorch_reference_predict", "observed_features"]


def observed_features(model, tr, scene) -> tuple[torch.Tensor, torch.Tensor]:
    """Features ``X (m, d)`` and frame velocities ``U (m, 2)`` of the samples of an
    observation window that enter the likelihoods (:func:`~.batch.likelihood_mask`)."""
    fs = get_feature_set(model.feature_set)
    u, _, moving = unit_velocity(tr.xy, model.dt, model.min_speed)
    m = likelihood_mask(moving)
    X = fs(tr.xy[m], tr.t[m], scene)
    U = velocity_targets(tr.xy, u, fs.rotations(tr.xy, scene), model._heading_prior)[m]
    return torch.from_numpy(X), torch.from_numpy(U)


def gpytorch_reference_predict(model, observed, scene=None, t_now: float | None = None):
    """Algorithm 1 for one track with one gpytorch call per GP evaluation.

    Count-model weights (``transition_model="counts"``); returns a PredictionSet with the
    same fields as :meth:`CASNSC.predict`.
    """
    import gpytorch

    model._check_fitted()
    fs = get_feature_set(model.feature_set)
    cache: dict = {}

    def gp_eval(key, X):
        if key not in cache:
            cache[key] = model.gps_[key].gpytorch_model()
        m, _lik = cache[key]
        with torch.no_grad(), gpytorch.settings.fast_computations(False, False, False):
            out = m(X.expand(1, 2, *X.shape))
        return out.mean[0].T, out.variance[0].T  # (m, 2) each

    def loglik(key, X, U):
        mean, var = gp_eval(key, X)
        return float(velocity_log_likelihood(U, mean, var, model.gps_[key].noise[None, :]).sum())

    tr = observation_window(observed, model.dt, model.obs_s)
    t_now = float(tr.t[-1]) if t_now is None else float(t_now)
    X, U = observed_features(model, tr, scene)
    K = int(model.atoms_.shape[0])
    ll_src = np.array([loglik((k, k), X, U) if (k, k) in model.gps_ else -np.inf
                       for k in range(K)])
    k_hat = int(np.argmax(ll_src))
    post = np.exp(ll_src - ll_src.max())
    post /= post.sum()
    cands = model.candidates(k_hat)
    _, speed, moving = unit_velocity(tr.xy, model.dt, model.min_speed)
    step = float(rollout_speed(tr.xy, model.dt, speed, moving, model.rollout_rule)) * model.dt
    H = int(round(model.horizon_s / model.dt))
    paths, stds, lls = [], [], []
    for j in cands:
        key = (k_hat, j)
        lls.append(loglik(key, X, U))
        p0 = p = torch.tensor(tr.xy[-1], dtype=torch.float64)
        q = torch.zeros(2, dtype=torch.float64)  # displacement from p0, as the batched path
        d0 = torch.as_tensor(start_direction(tr.xy), dtype=torch.float64)
        direction = d0
        path, var = np.empty((H, 2)), np.empty(H)
        noise = float(model.gps_[key].noise.mean())
        for h in range(H):
            mu, v = gp_eval(key, torch.from_numpy(fs(p.numpy()[None], np.array([t_now]), scene)))
            mu = mu[0]
            R = fs.rotations(p.numpy()[None], scene)
            if R is not None:
                mu = torch.from_numpy(R[0].T) @ mu
            direction = next_direction(mu, direction, d0 if model._heading_prior else None)
            q = q + step * direction
            p = p0 + q
            path[h], var[h] = p.numpy(), float(v[0].mean()) + noise
        paths.append(path)
        stds.append(positional_std(torch.tensor(step, dtype=torch.float64), torch.from_numpy(var)).numpy())
    lls_arr = np.array(lls)
    logw = lls_arr.copy()
    if model.count_prior:
        logw = logw + count_log_prior(model.transitions_, model.ends_,
                                      np.full(len(cands), k_hat), np.array(cands))
    w = np.exp(logw - logw.max())
    w /= w.sum()
    return PredictionSet(
        paths=np.stack(paths), std=np.stack(stds), weights=w, atoms=np.array(cands),
        t=model.dt * np.arange(1, H + 1), t_now=t_now, p0=tr.xy[-1], method=model.method,
        source_atom=k_hat, source_posterior=post, log_likelihoods=lls_arr,
    )
