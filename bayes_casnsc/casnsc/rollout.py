"""The rollout step rule of Algorithm 1 (line 13) and its batched form.

From the last observed position ``p_0`` each candidate pattern is followed for ``H`` steps at
the observed speed ``s`` (:func:`~bayes_casnsc.kinematics.rollout_speed`: the paper's mean
speed of the observed moving samples, or the constant-velocity model's speed), starting with the observed direction ``d_0``
(:func:`~bayes_casnsc.kinematics.start_direction`):

.. math::

    d_{h+1} &= \\mu(X_h) / |\\mu(X_h)| \\quad (\\text{else } d_h \\text{ when }
        |\\mu(X_h)| \\le 10^{-6}) \\\\
    p_{h+1} &= p_h + s\\,\\Delta t\\, d_{h+1} \\\\
    \\sigma_h^2 &= \\sum_{h' \\le h} (s \\Delta t)^2\\,
        \\tfrac12 \\big(\\sigma_x^2(X_{h'}) + \\sigma_{n,x}^2 + \\sigma_y^2(X_{h'}) + \\sigma_{n,y}^2\\big)

with ``X_h`` the features at ``p_h`` (signals read at the prediction time) and ``mu`` the
pattern's predictive mean velocity rotated back from the feature set's velocity frame. With the
constant-velocity prior mean the patterns model residuals from the heading, and
``mu(X_h) = d_0 + R_h^T f(X_h)``: a pattern keeps the observed heading ``d_0`` where its GP
``f`` has no data. The GPs are fitted on residuals from the causal heading (the 0.5 s chord at
each training sample); adding the residuals to the rollout's own moving chord instead of
``d_0`` would match training more closely, but it let the patterns turn where pedestrians
walk on and gained little where they turn, so ``d_0`` stays (measured on the synthetic
intersection and SinD when the option existed). The
variance is the GP's predictive velocity variance including the noise that models heading
wander (DPGP's ``sparseGP_trajPredict`` adds ``dt^2 var`` per step).

Positions are kept as ``p_h = p_0 + q_h`` with the displacement ``q_{h+1} = q_h + s dt d_{h+1}``
summed from zero, so coordinates far from the origin round once per position (half an ulp of
``p``: 6e-8 m at 1e9 m) instead of once per step.

:func:`next_direction` and :func:`positional_std` are the rule; :func:`rollout_entries`
applies it to every candidate of every pedestrian at once, and the step-by-step references
(:mod:`bayes_casnsc.casnsc.reference`, ``tests/reference.py``) call the same two functions.
"""

from __future__ import annotations

import numpy as np
import torch

from ..arrays import add_product, as_numpy, namespace, norm_last
from ..exceptions import ParameterError
from ..patterns.bank import GPEntries

__all__ = ["next_direction", "positional_std", "with_speed_spread", "observed_speed_spread",
           "rollout_step", "rollout_entries", "uses_numpy", "MIN_MEAN_NORM", "NUMPY_MAX_ROWS",
           "SPEED_SPREADS"]

#: Below this norm the predicted mean velocity carries no heading: keep the last direction.
MIN_MEAN_NORM = 1e-6
#: Rows up to which a CPU rollout runs on numpy (:func:`uses_numpy`), where its smaller
#: per-operation cost outweighs torch's two-thread arithmetic (measured:
#: ``experiments/README.md``, "Single-prediction latency").
NUMPY_MAX_ROWS = 96


def next_direction(mean, direction, prior=None):
    """The heading of the next step: ``mu / |mu|``, or ``direction`` where ``|mu| <= 1e-6``.

    Array-generic (tensors, or numpy arrays: :mod:`bayes_casnsc.arrays`).

    Parameters
    ----------
    mean : (..., 2) predicted mean velocity (or residual, with ``prior``) in the world frame
    direction : (..., 2) current unit direction
    prior : (..., 2) the prior mean the GP residuals are added to (the constant-velocity
        prior: the start direction ``d_0``), or None (zero mean)

    Returns
    -------
    (..., 2) unit direction
    """
    if prior is not None:
        mean = mean + prior
    # (a zero norm divides to inf/nan only in rows that where() then replaces)
    nrm = norm_last(mean)
    return namespace(mean).where(nrm > MIN_MEAN_NORM, mean / nrm, direction)


def positional_std(step: torch.Tensor, velocity_var: torch.Tensor) -> torch.Tensor:
    """Positional std of a rollout: ``sqrt(cumsum_h step^2 v_h)``.

    Parameters
    ----------
    step : (...) step length ``s dt`` of each row (metres)
    velocity_var : (..., H) predictive velocity variance per step, ``mean_xy(sigma^2 +
        sigma_n^2)``

    Returns
    -------
    (..., H) metres
    """
    return ((step ** 2)[..., None] * velocity_var).cumsum(-1).sqrt()


#: The sources of :func:`with_speed_spread`'s speed error (``CASNSC(speed_spread=...)``).
SPEED_SPREADS = ("none", "training", "observed")


def with_speed_spread(std: torch.Tensor, spread: torch.Tensor | None) -> torch.Tensor:
    """The positional std with a speed error added in quadrature: ``sqrt(std^2 +
    spread^2)``.

    ``std : (..., H)`` metres (:func:`positional_std`); ``spread`` broadcast against it,
    metres per axis: ``(H,)`` from the training windows
    (:func:`~bayes_casnsc.casnsc.fitting.fit_speed_spread`) or ``(..., H)`` per row
    (:func:`observed_speed_spread`); None leaves ``std`` unchanged.
    """
    if spread is None:
        return std
    return (std.square() + spread.square()).sqrt()


def observed_speed_spread(pace_change: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """The speed error read from the observation itself: ``sigma_h = t_h |s_mean - s_chord|
    / sqrt(2)`` per axis, the along-track distance by which the two speed estimates of the
    observation part after ``t_h`` seconds.

    ``pace_change : (...)`` m/s (``Observation.pace_change`` of each row), ``t : (H,)`` s;
    returns ``(..., H)`` metres.
    """
    return pace_change[..., None] * t * (0.5 ** 0.5)


def rollout_step(entries: GPEntries, program, p, flat_ped, ones, direction, prior):
    """One step of the rule for every row: the features at ``p``, the GP mean rotated back to
    the world frame and the next direction (:func:`next_direction`).

    Array-generic: all arguments tensors, or all numpy arrays with an array-generic
    ``program`` (:func:`uses_numpy`).

    Parameters
    ----------
    entries : GP parameters of the ``E`` entries; program : batched feature program
    p, direction : (E, c, 2) positions and current unit directions
    flat_ped : (E*c,) long, the pedestrian of each row; ones : (E, c, 1) ones
    prior : (E, c, 2) the constant-velocity prior mean (``d_0``), or None

    Returns
    -------
    direction : (E, c, 2) and X : (E, c, d), the features at ``p``
    """
    E, c = direction.shape[:2]
    X, R = program(p.reshape(-1, 2), flat_ped)
    X = X.reshape(E, c, -1)
    mean = entries.mean(X, ones)  # (E, c, 2)
    if R is not None:  # back from the velocity frame: mu_world = R^T mu
        # (a sum of products: a batched 1x2 @ 2x2 product costs more than the arithmetic)
        mean = (mean.reshape(-1, 2, 1) * R).sum(1).reshape(E, c, 2)
    return next_direction(mean, direction, prior), X


def uses_numpy(program, rows: int, device: torch.device) -> bool:
    """Whether a rollout of ``rows`` rows runs on numpy: on a CPU, with an array-generic
    program (``program.arrays``), for at most :data:`NUMPY_MAX_ROWS` rows."""
    return (device.type == "cpu" and getattr(program, "arrays", False)
            and rows <= NUMPY_MAX_ROWS)


def rollout_entries(entries: GPEntries, program, p0: torch.Tensor, ped: torch.Tensor,
                    speed: torch.Tensor, init_dir: torch.Tensor, H: int, dt: float,
                    memory_mb: float = 64.0, heading_prior: bool = False,
                    engine: str = "auto", variances: bool = True
                    ) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Roll every entry row out for ``H`` steps (the step rule, batched).

    The positions depend on the GP means only, so the loop over steps evaluates means
    (``O(N d)`` per row and step) and keeps the features of every step; the latent
    variances of all steps follow in one matrix product per chunk of entries afterwards
    (the same numbers as evaluating them step by step, at matrix-matrix speed).

    The loop is the same code on numpy and on torch (:mod:`bayes_casnsc.arrays`); with
    ``engine="auto"`` it runs on numpy where :func:`uses_numpy` says so (few rows on a CPU:
    a step is some 25 small operations, each a third of the cost on numpy), on torch
    otherwise.

    Parameters
    ----------
    entries : GP parameters of the ``E`` entries
    program : batched feature program ``(xy (E*c, 2), ped (E*c,)) -> (X, R | None)``
    p0, init_dir : (E, c, 2) start positions and initial unit directions
    ped : (E, c) long, the pedestrian of each row (for the signal table)
    speed : (E, c) metres per second
    H : number of steps; dt : step in seconds
    memory_mb : budget of the variance products
    heading_prior : the GP means are residuals from ``init_dir`` (the constant-velocity
        prior mean): ``mu = init_dir + R^T f``
    engine : ``"auto"``, ``"torch"`` or ``"numpy"`` (numpy needs a CPU bank and an
        array-generic program)
    variances : compute the std (the paths do not depend on it)

    Returns
    -------
    paths : (E, c, H, 2) and std : (E, c, H), or None without ``variances``
    """
    E, c = ped.shape
    dt = float(dt)  # a numpy float64 would promote a float32 numpy loop
    if engine == "auto":
        engine = "numpy" if uses_numpy(program, E * c, p0.device) else "torch"
    if engine == "numpy":
        if not (uses_numpy(program, 0, p0.device) and entries.C.device.type == "cpu"):
            raise ParameterError("engine='numpy' needs a CPU bank and an array-generic "
                                 "feature program (program.arrays)")
        with np.errstate(divide="ignore", invalid="ignore"):  # see next_direction
            paths, feats = _loop(entries, program, *(as_numpy(t) for t in (p0, ped, speed,
                                                                            init_dir)),
                                 H, dt, heading_prior)
        paths, feats = torch.from_numpy(paths), torch.from_numpy(feats)
    elif engine == "torch":
        paths, feats = _loop(entries, program, p0, ped, speed, init_dir, H, dt, heading_prior)
    else:
        raise ParameterError(f"engine must be 'auto', 'torch' or 'numpy', got {engine!r}")
    if not variances:
        return paths, None
    var = torch.empty(E, c, H, dtype=paths.dtype, device=paths.device)
    n_chunk = entries.rows_per_chunk(c * H, memory_mb)
    for a in range(0, E, n_chunk):
        sub = entries[a:a + n_chunk]
        e = len(sub)
        _, v = sub.predict(feats[a:a + e].reshape(e, c * H, -1))  # (e, c*H, 2)
        var[a:a + e] = v.reshape(e, c, H, 2).mean(-1) + sub.noise.mean(-1)[:, None, None]
    return paths, positional_std(speed * dt, var)


def _loop(entries, program, p0, ped, speed, init_dir, H: int, dt: float, heading_prior: bool):
    """The ``H`` steps of :func:`rollout_entries`, on the namespace of its arrays: paths
    ``(E, c, H, 2)`` and the features of every step ``(E, c, H, d)``."""
    xp = namespace(p0)
    E, c = ped.shape
    q = p0 * 0  # displacement from p0 (see the module docstring)
    p = p0
    direction = init_dir
    step3 = (speed * dt)[..., None]  # (E, c, 1)
    flat_ped = ped.reshape(-1)
    ones = p0[..., :1] * 0 + 1  # (E, c, 1)
    prior = init_dir if heading_prior else None
    steps, xs = [], []  # per step: positions (E, c, 2) and features (E, c, d), stacked once
    for _ in range(H):
        direction, X = rollout_step(entries, program, p, flat_ped, ones, direction, prior)
        xs.append(X)
        q = add_product(q, step3, direction)
        p = p0 + q
        steps.append(p)
    return xp.stack(steps, 2), xp.stack(xs, 2)
