"""Step-by-step reference implementations the batched path is checked against.

Algorithm 1 for one track with :class:`~bayes_casnsc.patterns.GPPosterior` calls and a
numpy/torch loop over rollout steps. The rules themselves (observation window, likelihood
mask, start direction and speed, candidate set, velocity log likelihood, step rule) are the
library's own functions: only the evaluation order and the GP arithmetic differ from
``predict_batch``. (``bayes_casnsc.casnsc.reference`` is the same with the stock gpytorch
models.)
"""

from __future__ import annotations

import numpy as np
import torch

from bayes_casnsc.casnsc.batch import observation_window
from bayes_casnsc.casnsc.reference import observed_features
from bayes_casnsc.casnsc.rollout import next_direction, positional_std
from bayes_casnsc.features import get_feature_set
from bayes_casnsc.kinematics import rollout_speed, start_direction, unit_velocity


def rollout(model, gp, p0, speed: float, t_now: float, scene, init_dir):
    """Roll one GP pattern out for ``horizon_s``: path ``(H, 2)`` and std ``(H,)``."""
    fs = get_feature_set(model.feature_set)
    H = int(round(model.horizon_s / model.dt))
    step = speed * model.dt
    p0 = p = torch.tensor(np.asarray(p0, dtype=np.float64))
    q = torch.zeros(2, dtype=torch.float64)  # displacement from p0, as the batched path
    d0 = torch.tensor(np.asarray(init_dir, dtype=np.float64))
    direction = d0
    path, var = np.empty((H, 2)), np.empty(H)
    for h in range(H):
        X = torch.from_numpy(fs(p.numpy()[None], np.array([t_now]), scene))
        mean, v = gp.predict(X)
        mu = mean[0]
        R = fs.rotations(p.numpy()[None], scene)
        if R is not None:
            mu = torch.from_numpy(R[0].T) @ mu  # back from the velocity frame to the world
        direction = next_direction(mu, direction, d0 if model._heading_prior else None)
        q = q + step * direction
        p = p0 + q
        path[h] = p.numpy()
        var[h] = float((v[0] + gp.noise).mean())
    return path, positional_std(torch.tensor(step, dtype=torch.float64), torch.from_numpy(var)).numpy()


def source_log_likelihoods(model, X, U) -> np.ndarray:
    """``log P(t' | GP^uni_k)`` for every atom, one GPPosterior call each: ``(K,)``."""
    ll = np.full(int(model.atoms_.shape[0]), -np.inf)
    for k in range(ll.size):
        gp = model.gps_.get((k, k))
        if gp is not None:
            ll[k] = float(gp.log_likelihood(X, U))
    return ll


def loop_predict(model, observed, scene, t_now):
    """Algorithm 1 for one track, candidate by candidate and step by step.

    Returns ``k_hat`` and a list of ``(j, log likelihood, path (H, 2), std (H,))``.
    """
    tr = observation_window(observed, model.dt, model.obs_s)
    X, U = observed_features(model, tr, scene)
    k_hat = int(np.argmax(source_log_likelihoods(model, X, U)))
    _, speed, moving = unit_velocity(tr.xy, model.dt, model.min_speed)
    v = float(rollout_speed(tr.xy, model.dt, speed, moving, model.rollout_rule))
    d0 = start_direction(tr.xy)
    out = []
    for j in model.candidates(k_hat):
        gp = model.gps_[(k_hat, j)]
        out.append((j, float(gp.log_likelihood(X, U)),
                    *rollout(model, gp, tr.xy[-1], v, t_now, scene, d0)))
    return k_hat, out


def assert_predict_matches_loop(model, win, scene):
    """``model.predict`` equals :func:`loop_predict` on window ``win``: the same source atom
    and candidates, log likelihoods to 1e-9 (relative), paths to 1e-9 m, std to 1e-9
    (relative). Returns the prediction."""
    pred = model.predict(win.observed, scene, win.t_now)
    k_hat, ref = loop_predict(model, win.observed, scene, win.t_now)
    assert pred.source_atom == k_hat
    assert pred.atoms.tolist() == [r[0] for r in ref]
    for j, (_, ll, path, std) in enumerate(ref):
        np.testing.assert_allclose(pred.log_likelihoods[j], ll, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(pred.paths[j], path, atol=1e-9)
        np.testing.assert_allclose(pred.std[j], std, rtol=1e-9, atol=1e-12)
    return pred
