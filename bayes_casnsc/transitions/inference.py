"""Posterior inference for :func:`~.model.pyro_model`: SVI or NUTS.

``inference="svi"`` (:func:`fit_svi`): ``Trace_ELBO`` with ``ClippedAdam`` and
:class:`~pyro.infer.autoguide.AutoNormal` (``guide="normal"``, mean field),
``"lowrank"`` (:class:`~pyro.infer.autoguide.AutoLowRankMultivariateNormal`) or ``"mvn"``
(:class:`~pyro.infer.autoguide.AutoMultivariateNormal`); then ``num_samples`` draws from
the guide. ``inference="nuts"`` (:func:`fit_nuts`): :class:`~pyro.infer.NUTS`, one chain of
``nuts_warmup`` + ``nuts_samples`` draws, with ESS, split R-hat and divergences.

The SVI steps after the first and the draws from the normal guide run in plain torch by
default (``svi_engine``, :func:`fit_svi`), with the same numbers as Pyro's ``SVI.step`` and
``Predictive`` to rounding.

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
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pyro
import torch
from pyro.infer import MCMC, NUTS, SVI, Predictive, Trace_ELBO
from pyro.infer.autoguide import AutoLowRankMultivariateNormal, AutoMultivariateNormal, AutoNormal
from pyro.infer.autoguide.initialization import init_to_median
from pyro.optim import ClippedAdam
from pyro.optim.clipped_adam import ClippedAdam as _ClippedAdamUpdate
from torch.distributions import biject_to, transform_to

from .model import DTYPE, ModelArgs, latent_priors, log_joint, pyro_model

if TYPE_CHECKING:
    from .config import TransitionModelConfig

__all__ = ["fit_posterior", "fit_svi", "fit_nuts", "isolated_rng"]

#: AutoNormal's map from its unconstrained scale parameters to the scales.
_SCALE = transform_to(AutoNormal.scale_constraint)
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

    With ``config.svi_engine`` ``"torch"`` (the default ``"auto"`` with the normal guide),
    the first step is Pyro's ``SVI.step`` (which builds the guide, initialises its
    parameters and the optimiser, with argument validation) and the other steps and the
    draws run in plain torch (:func:`_torch_steps`, :func:`_guide_draws`): the same
    estimator, draws and optimiser, without the model and guide traces that cost most of
    a Pyro step for a model this small. The two engines give the same draws to rounding
    (``tests/test_transition_model.py``); the timings are in ``experiments/README.md``,
    "Transition fits".

    Returns
    -------
    samples : dict site -> (num_samples, ...) tensor
    diagnostics : ``{"losses": list of float}``, the ELBO loss of each step
    """
    engine = config.svi_engine
    if engine == "auto":
        engine = "torch" if config.guide == "normal" else "pyro"
    steps = int(config.svi_steps)
    with isolated_rng(config.seed):
        guide = _GUIDES[config.guide](pyro_model, init_loc_fn=init_to_median, init_scale=0.1)
        optim = ClippedAdam({"lr": float(config.svi_lr), "clip_norm": 10.0})
        svi = SVI(pyro_model, guide, optim, Trace_ELBO())
        # the first step runs with Pyro's argument validation (a bad model input fails there),
        # the rest without: the checks cost much of an SVI fit and change no number. What they
        # would catch later (a guide parameter turned non-finite) shows in the loss, checked
        # below. (The switch is process-wide: a thread running beside this fit runs
        # unvalidated meanwhile, with the same numbers.)
        losses = [float(svi.step(*args)) for _ in range(min(1, steps))]
        with pyro.validation_enabled(False):
            if engine == "torch":
                sites = _normal_guide_sites(guide)
                losses += _torch_steps(sites, optim, args, steps - 1)
            else:
                losses += [float(svi.step(*args)) for _ in range(steps - 1)]
        bad = [i for i, v in enumerate(losses) if not math.isfinite(v)]
        if bad:
            raise FloatingPointError(
                f"SVI diverged: the ELBO loss is {losses[bad[0]]} at step {bad[0] + 1} of "
                f"{len(losses)}; lower svi_lr (now {config.svi_lr}) or check the features "
                "for extreme values")
        with torch.no_grad():
            if engine == "torch":
                out = _guide_draws(sites, int(config.num_samples))
            else:
                pred = Predictive(guide, num_samples=int(config.num_samples),
                                  return_sites=("zeta", "z", "tau_f"))
                out = pred(*args)
    return {k: v.detach() for k, v in out.items()}, {"losses": losses}


class _GuideSite(NamedTuple):
    """One latent site of a fitted AutoNormal guide: the unconstrained tensors that Pyro's
    optimiser updates (``loc``, and ``raw`` with ``scale = transform_to(softplus_positive)
    (raw)``), and the bijection from the unconstrained space to the site's support."""

    name: str
    loc: torch.Tensor
    raw: torch.Tensor
    transform: Any


def _normal_guide_sites(guide: AutoNormal) -> list[_GuideSite]:
    """The sites of ``guide`` (set up by a first SVI step) in its order, which is the
    model's."""
    store = pyro.get_param_store()
    prefix = guide._pyro_name

    def unconstrained(kind: str, name: str) -> torch.Tensor:
        return store.get_param(f"{prefix}.{kind}.{name}").unconstrained()

    return [_GuideSite(name, unconstrained("locs", name), unconstrained("scales", name),
                       biject_to(site["fn"].support))
            for name, site in guide.prototype_trace.iter_stochastic_nodes()]


def _guide_sample(sites: list[_GuideSite], density: bool = True
                  ) -> tuple[dict, torch.Tensor | float]:
    """One draw of the guide, as AutoNormal's ``forward`` makes it: per site ``u = loc +
    scale eps`` (``Normal.rsample``, the same random stream), ``value = T(u)``; returns the
    values and (``density``, else 0) ``log q = sum log N(u; loc, scale) + log |d T^-1 /
    d value|``."""
    values, log_q = {}, 0.0
    for s in sites:
        q = torch.distributions.Normal(s.loc, _SCALE(s.raw), validate_args=False)
        u = q.rsample()
        values[s.name] = value = s.transform(u)
        if density:
            log_q = log_q + q.log_prob(u).sum() + s.transform.inv.log_abs_det_jacobian(
                value, u).sum()
    return values, log_q


def _torch_steps(sites: list[_GuideSite], optim: ClippedAdam, args: ModelArgs,
                 steps: int) -> list[float]:
    """``steps`` SVI steps of the single-particle ``Trace_ELBO`` estimator: the loss
    ``log q(v) - log p(v, y)`` at one reparameterised draw ``v`` of the guide
    (:func:`_guide_sample`, :func:`~.model.log_joint`), its gradient, and Pyro's
    ClippedAdam update, continued from the states that the first step created in ``optim``
    (one optimiser over all parameters: the update is per element, so this is the same
    arithmetic as Pyro's optimiser per parameter); returns the losses."""
    params = [t for s in sites for t in (s.loc, s.raw)]
    adam = _ClippedAdamUpdate(params, **_optim_defaults(optim, params[0]))
    for p in params:
        adam.state[p] = optim.optim_objs[p].state[p]
    priors = latent_priors(args.H.shape[1], args.phi.shape[1], args.tau, args.pooling)
    idx, mask = args.table[args.rows], args.mask[args.rows]  # (N, J_max)
    losses = []
    for _ in range(steps):
        values, log_q = _guide_sample(sites)
        loss = log_q - log_joint(values, priors, args, idx, mask)
        loss.backward()
        adam.step()
        for p in params:
            p.grad = None
        losses.append(float(loss.detach()))
    return losses


def _optim_defaults(optim: ClippedAdam, p: torch.Tensor) -> dict:
    """The hyper-parameters of Pyro's per-parameter optimiser of ``p``."""
    group = optim.optim_objs[p].param_groups[0]
    return {k: v for k, v in group.items() if k != "params"}


def _guide_draws(sites: list[_GuideSite], num_samples: int) -> dict[str, torch.Tensor]:
    """``num_samples`` draws of the guide's values, as ``Predictive(guide, num_samples)``
    makes them: it runs the guide twice before drawing (to guess the plate nesting and to
    read the sites' shapes), so the draws here skip two as well and use the same random
    stream. Returns dict site -> ``(num_samples, ...)``."""
    draws = [_guide_sample(sites, False)[0] for _ in range(num_samples + 2)][2:]
    return {s.name: torch.stack([d[s.name] for d in draws]) for s in sites}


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

