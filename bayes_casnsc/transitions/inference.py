"""Posterior inference for :func:`~.model.pyro_model`: SVI or NUTS.

``inference="svi"`` (:func:`fit_svi`): ``Trace_ELBO`` with ``ClippedAdam`` and
:class:`~pyro.infer.autoguide.AutoNormal` (``guide="normal"``, mean field),
``"lowrank"`` (:class:`~pyro.infer.autoguide.AutoLowRankMultivariateNormal`) or ``"mvn"``
(:class:`~pyro.infer.autoguide.AutoMultivariateNormal`); then ``num_samples`` draws from
the guide. ``inference="nuts"`` (:func:`fit_nuts`): :class:`~pyro.infer.NUTS`, one chain of
``nuts_warmup`` + ``nuts_samples`` draws, with ESS, split R-hat and divergences.

SVI is the fast default; the predictor uses the posterior predictive means as mixture weights,
which SVI gets close to NUTS's. The mean-field guide under-disperses, as usual for
hierarchical models (smaller posterior sds of ``w``, shrunk ``tau_f``), and the richer guides
do not fix that: use NUTS for reference posteriors and intervals. Timings, convergence and
the agreement of the methods on the synthetic data are measured by
``experiments/transition_posterior.py --measure`` in
``experiments/figures/transition_inference.md``.

Determinism: each fit seeds Pyro (``pyro.set_rng_seed(seed)``) inside a forked RNG state, so
the caller's torch, numpy and ``random`` streams are restored afterwards, and runs in its own
Pyro parameter-store scope (the global store is untouched and fits never share parameters).
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import numpy as np
import pyro
import torch
from pyro.infer import MCMC, NUTS, SVI, Predictive, Trace_ELBO
from pyro.infer.autoguide import AutoLowRankMultivariateNormal, AutoMultivariateNormal, AutoNormal
from pyro.infer.autoguide.initialization import init_to_median
from pyro.optim import ClippedAdam

from .model import DTYPE, ModelArgs, pyro_model

if TYPE_CHECKING:
    from .config import TransitionModelConfig

__all__ = ["fit_posterior", "fit_svi", "fit_nuts", "isolated_rng"]

_GUIDES = {"normal": AutoNormal, "lowrank": AutoLowRankMultivariateNormal,
           "mvn": AutoMultivariateNormal}


@contextmanager
def isolated_rng(seed: int) -> Iterator[None]:
    """Seed Pyro with ``seed`` inside forked torch, numpy and ``random`` states and a fresh
    Pyro parameter-store scope; everything is restored on exit."""
    py_state, np_state = random.getstate(), np.random.get_state()
    try:
        with torch.random.fork_rng(devices=[]), pyro.get_param_store().scope():
            pyro.set_rng_seed(int(seed))
            yield
    finally:
        random.setstate(py_state)
        np.random.set_state(np_state)


def fit_posterior(args: ModelArgs, config: TransitionModelConfig) -> tuple[dict, dict]:
    """Posterior draws of the latent sites by ``config.inference``.

    Returns
    -------
    samples : dict site -> (S, ...) tensor (``zeta``, ``z``, ``tau_f`` with pooling); one
        empty draw when no source has two candidates (``M = 0``)
    diagnostics : dict, see :func:`fit_svi` and :func:`fit_nuts` (empty for ``M = 0``)
    """
    if args.b0.shape[0] == 0:
        p = args.phi.shape[1]
        return {"zeta": torch.zeros(1, 0, dtype=DTYPE), "z": torch.zeros(1, 0, p, dtype=DTYPE)}, {}
    if config.inference == "svi":
        return fit_svi(args, config)
    return fit_nuts(args, config)


def fit_svi(args: ModelArgs, config: TransitionModelConfig) -> tuple[dict, dict]:
    """SVI with the guide ``config.guide``, then ``config.num_samples`` draws from it.

    Returns
    -------
    samples : dict site -> (num_samples, ...) tensor
    diagnostics : ``{"losses": list of float}``, the ELBO loss of each step
    """
    with isolated_rng(config.seed):
        guide = _GUIDES[config.guide](pyro_model, init_loc_fn=init_to_median, init_scale=0.1)
        svi = SVI(pyro_model, guide,
                  ClippedAdam({"lr": float(config.svi_lr), "clip_norm": 10.0}), Trace_ELBO())
        # the first step runs with Pyro's argument validation (a bad model input fails there),
        # the rest without: the checks cost much of an SVI fit and change no number. What they
        # would catch later (a guide parameter turned non-finite) shows in the loss, checked
        # below. (The switch is process-wide: a thread running beside this fit runs
        # unvalidated meanwhile, with the same numbers.)
        losses = [float(svi.step(*args)) for _ in range(min(1, int(config.svi_steps)))]
        with pyro.validation_enabled(False):
            losses += [float(svi.step(*args)) for _ in range(int(config.svi_steps) - 1)]
        bad = [i for i, v in enumerate(losses) if not math.isfinite(v)]
        if bad:
            raise FloatingPointError(
                f"SVI diverged: the ELBO loss is {losses[bad[0]]} at step {bad[0] + 1} of "
                f"{len(losses)}; lower svi_lr (now {config.svi_lr}) or check the features "
                "for extreme values")
        with torch.no_grad():
            pred = Predictive(guide, num_samples=int(config.num_samples),
                              return_sites=("zeta", "z", "tau_f"))
            out = pred(*args)
    return {k: v.detach() for k, v in out.items()}, {"losses": losses}


def fit_nuts(args: ModelArgs, config: TransitionModelConfig) -> tuple[dict, dict]:
    """One NUTS chain of ``config.nuts_warmup`` + ``config.nuts_samples`` draws.

    Returns
    -------
    samples : dict site -> (nuts_samples, ...) tensor
    diagnostics : dict site -> ``{"ess_min", "ess_median", "r_hat_max"}``, plus
        ``"divergences"`` (int) and ``"step_size"`` (the adapted step size)
    """
    with isolated_rng(config.seed):
        kernel = NUTS(pyro_model, init_strategy=init_to_median, target_accept_prob=0.8)
        mcmc = MCMC(kernel, num_samples=int(config.nuts_samples),
                    warmup_steps=int(config.nuts_warmup), num_chains=1, disable_progbar=True)
        mcmc.run(*args)
        samples = {k: v.detach() for k, v in mcmc.get_samples().items()}
        diagnostics = _mcmc_diagnostics(mcmc.diagnostics())
    diagnostics["step_size"] = float(kernel.step_size)
    return samples, diagnostics


def _mcmc_diagnostics(diag: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for site, d in diag.items():
        if not isinstance(d, dict) or "n_eff" not in d:
            continue
        ess = d["n_eff"].reshape(-1)
        rh = d["r_hat"].reshape(-1)
        out[site] = {"ess_min": float(torch.nanquantile(ess, 0.0)),
                     "ess_median": float(torch.nanmedian(ess)),
                     "r_hat_max": float(torch.max(torch.nan_to_num(rh, nan=1.0)))}
    div = diag.get("divergences", {})
    out["divergences"] = int(sum(len(v) for v in div.values())) if isinstance(div, dict) else 0
    return out

