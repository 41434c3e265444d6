r"""Calibration in space: highest-density-region coverage and the energy score of the
predictive Gaussian mixture.

The predictive distribution
---------------------------
The one :func:`~bayes_casnsc.evaluation.metrics.mixture_nll` scores: at step ``h`` the
position is the mixture

.. math::

    p_h(x) = \sum_j w_j\, \mathcal N\bigl(x;\ m_{j,h},\ s_{j,h}^2 I_2\bigr), \qquad
    s_{j,h} = \max(\mathrm{std}_{j,h},\ \mathrm{min\_std}),

``std`` being the isotropic standard deviation of each axis (metres), ``min_std = 0.1`` m
the NLL's floor by default, :math:`w_j` the normalised weights (0 marks padding).

Monte Carlo
-----------
Both scores draw ``n_samples`` positions from :math:`p_h` with a numpy
:class:`~numpy.random.Generator` (``seed``: an int for ``numpy.random.default_rng(seed)``
or a Generator, whose stream the call advances). The base draws (one uniform choosing the
candidate by inverse CDF of the weights and one standard 2-D normal per sample) are shared by
every case and step: a case's result does not depend on the other cases of the batch, and
two methods scored with the same seed share their random numbers (paired differences carry
less Monte Carlo noise). Sample ``m`` at step ``h`` is :math:`m_{c_m,h} + s_{c_m,h} z_m`: a
draw of the whole-trajectory mixture, so each step's marginal is :math:`p_h`.

:func:`hdr_coverage`
    Whether the true position lies in the mixture's highest-density region at each level
    and step. scoringrules has no HDR; this is written here.
:func:`energy_score`
    The 2-D energy score, by :func:`scoringrules.es_ensemble` on the samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scoringrules

from ..exceptions import ParameterError
from ..validation import check_choice, check_number
from .metrics import _check_batch, _check_std, _scalar, _set_inputs, _to_numpy

__all__ = ["HDR_LEVELS", "HDR_SAMPLES", "ENERGY_SAMPLES", "hdr_coverage", "energy_score"]

#: Default levels of :func:`hdr_coverage`.
HDR_LEVELS = (0.5, 0.8, 0.95)

#: Default Monte Carlo samples of :func:`hdr_coverage` per case and step (the threshold's
#: coverage error is about ``sqrt(level (1 - level) / n)``: 0.005 at 95%).
HDR_SAMPLES = 2000

#: Default Monte Carlo samples of :func:`energy_score` per case and step.
ENERGY_SAMPLES = 1000

#: Estimators of :func:`energy_score` (scoringrules' names).
_ES_ESTIMATORS = ("akr_circperm", "fair", "nrg")

#: Float64 values per temporary of a batch block (about 2 MB: larger blocks were several
#: times slower, memory-bound).
_BLOCK = 2**18


def _mixture_inputs(paths: Any, std: Any, weights: Any, future: Any, min_std: float,
                    strict: bool) -> tuple[np.ndarray, ...]:
    """Validated ``(paths, s, w, future)`` flattened to one case dimension, and the batch."""
    paths, w = _set_inputs(paths, weights)
    std = _check_std(std, paths)
    future = _to_numpy(future, "future")
    _check_batch(future, "future", paths.shape[:-3] + paths.shape[-2:],
                 f"paths {paths.shape} as (..., H, 2) (same horizon H)")
    check_number("min_std", min_std, strict=strict)
    batch = paths.shape[:-3]
    J, H = paths.shape[-3:-1]
    s = np.maximum(std, float(min_std))
    return (paths.reshape((-1, J, H, 2)), s.reshape((-1, J, H)), w.reshape((-1, J)),
            future.reshape((-1, H, 2)), batch)


def _base_draws(seed: Any, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """``(u (M,), z (M, 2))``: uniforms choosing the candidate and standard normals."""
    check_number("n_samples", n_samples, 1, integer=True)
    if isinstance(seed, np.random.Generator):
        rng = seed
    else:
        check_number("seed", seed, strict=False, integer=True)
        rng = np.random.default_rng(int(seed))
    return rng.random(int(n_samples)), rng.standard_normal((int(n_samples), 2))


def _samples(paths: np.ndarray, s: np.ndarray, w: np.ndarray, u: np.ndarray,
             z: np.ndarray) -> np.ndarray:
    """Mixture samples ``(B, M, H, 2)`` of a block: candidate ``c`` with ``cum_{c-1} <= u <
    cum_c`` (zero weights never chosen), then ``m_{c,h} + s_{c,h} z``."""
    cum = np.cumsum(w, axis=-1)  # (B, J)
    comp = (cum[:, None, :] <= u[None, :, None]).sum(-1)  # (B, M)
    last = w.shape[-1] - 1 - np.argmax(w[:, ::-1] > 0, axis=-1)  # rounding of cum_J below 1
    comp = np.minimum(comp, last[:, None])
    rows = np.arange(w.shape[0])[:, None]
    return paths[rows, comp] + s[rows, comp][..., None] * z[None, :, None, :]


def _density(x: np.ndarray, paths: np.ndarray, s: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``p_h(x)`` of ``x : (B, M, H, 2)`` under each case's mixture: ``(B, M, H)``.

    Densities, not their logs: a sample's own candidate gives it at least
    ``w_c exp(-|z|^2 / 2) / (2 pi s^2)``, far from underflow; a true position so far away that
    its density underflows to 0 lies outside every region, as it should."""
    inv = -0.5 / s**2  # (B, J, H)
    coef = w[:, :, None] / (2.0 * np.pi * s**2)  # (B, J, H), 0 for padding
    d2 = x[:, :, None, :, 0] - paths[:, None, :, :, 0]  # (B, M, J, H)
    d2 *= d2
    dy = x[:, :, None, :, 1] - paths[:, None, :, :, 1]
    dy *= dy
    d2 += dy
    d2 *= inv[:, None]
    np.exp(d2, out=d2)
    return np.einsum("bjh,bmjh->bmh", coef, d2)


def _blocks(n_cases: int, per_case: int):
    """Slices of at most ``_BLOCK`` values of ``per_case`` each (one case at least)."""
    step = max(1, _BLOCK // max(per_case, 1))
    for start in range(0, n_cases, step):
        yield slice(start, min(start + step, n_cases))


def _check_levels(levels: Sequence[float]) -> np.ndarray:
    try:
        lv = np.asarray(levels, dtype=np.float64)
    except (TypeError, ValueError):
        lv = np.empty((0,))
    if lv.ndim != 1 or lv.size == 0:
        raise ParameterError(f"levels must be a non-empty sequence of numbers in (0, 1), "
                             f"got {levels!r}")
    if not np.all(np.isfinite(lv) & (lv > 0) & (lv < 1)):
        raise ParameterError(f"levels must lie in (0, 1), got {levels!r}")
    return lv


def _check_steps(steps: Any, H: int, name: str) -> np.ndarray:
    """Step indices in ``[-H, H)`` (an int or a non-empty sequence), as non-negative ints."""
    idx = np.atleast_1d(np.asarray(steps))
    if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu":
        raise ParameterError(f"{name} must be None, an int or a sequence of ints, got {steps!r}")
    if np.any((idx < -H) | (idx >= H)):
        raise ParameterError(f"{name} must lie in [-{H}, {H}) (horizon H = {H}), got {steps!r}")
    return idx.astype(np.int64) % H


def hdr_coverage(paths: Any, std: Any, weights: Any, future: Any,
                 levels: Sequence[float] = HDR_LEVELS, n_samples: int = HDR_SAMPLES,
                 seed: Any = 0, min_std: float = 0.1, steps: Any = None) -> np.ndarray:
    r"""Whether the true position lies in the mixture's highest-density region, per level
    and step.

    The level-:math:`\alpha` highest-density region of :math:`p_h` is
    :math:`R_\alpha = \{x : p_h(x) \ge t_\alpha\}`, the smallest region of probability
    :math:`\alpha`, with :math:`t_\alpha` the :math:`(1 - \alpha)` quantile of
    :math:`p_h(X)`, :math:`X \sim p_h`. It is estimated from ``n_samples`` draws
    :math:`X_m` (module docstring) as the empirical quantile of their densities
    (``numpy.quantile``, linear interpolation), and

    .. math::

        \mathrm{covered}_{\alpha,h} = \bigl[p_h(f_h) \ge \hat t_\alpha\bigr].

    The fraction of covered cases is the coverage; a calibrated predictor covers a fraction
    :math:`\alpha` at every step. For one Gaussian, :math:`R_\alpha` is the disc
    :math:`\lVert x - m_h \rVert \le s_h \sqrt{-2 \ln(1 - \alpha)}` (the
    :math:`\chi^2_2` quantile); the estimate agrees with it but near the boundary (the
    threshold's error is about :math:`\sqrt{\alpha(1-\alpha)/M}` in coverage: 0.005 at
    95% with the default ``M``). Cost :math:`O(N M J H')` for ``H'`` steps, in blocks of
    bounded memory (measured: about 40 ms per case with 10 candidates and 50 steps, 4 ms
    with 5 steps): pass ``steps`` (e.g. the last step and a few for a curve) when the
    horizon is long.

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
        Candidate means (metres).
    std : (..., J, H) array-like
        Positional standard deviation per axis (metres, >= 0), floored at ``min_std``.
    weights : (..., J) array-like
        Non-negative, positive sum per case; 0 marks padding.
    future : (..., H, 2) array-like
        True future.
    levels : sequence of float, default (0.5, 0.8, 0.95)
        In ``(0, 1)``.
    n_samples : int, default 2000
        Monte Carlo draws per case (shared by its steps), >= 2.
    seed : int or numpy.random.Generator, default 0
    min_std : float, default 0.1
        Floor of ``std`` (metres), > 0 (a density needs a positive spread).
    steps : None, int or sequence of int, default None
        The steps scored (indices in ``[-H, H)``, ``-1`` the last); None for all ``H``.

    Returns
    -------
    covered : (..., L, H') bool array
        ``L = len(levels)`` in the order given, ``H'`` the steps (``H`` for None).
    """
    paths, s, w, future, batch = _mixture_inputs(paths, std, weights, future, min_std, True)
    lv = _check_levels(levels)
    if steps is not None:
        keep = _check_steps(steps, s.shape[-1], "steps")
        paths, s, future = paths[:, :, keep], s[:, :, keep], future[:, keep]
    u, z = _base_draws(seed, n_samples)
    B, J, H = s.shape
    out = np.empty((B, lv.size, H), dtype=bool)
    for b in _blocks(B, int(n_samples) * J * H):
        x = _samples(paths[b], s[b], w[b], u, z)
        px = _density(x, paths[b], s[b], w[b])  # (b, M, H)
        py = _density(future[b][:, None], paths[b], s[b], w[b])[:, 0]  # (b, H)
        thresh = np.quantile(px, 1.0 - lv, axis=1)  # (L, b, H)
        out[b] = np.moveaxis(py[None] >= thresh, 0, 1)
    return out.reshape(batch + (lv.size, H))


def energy_score(paths: Any, std: Any, weights: Any, future: Any,
                 n_samples: int = ENERGY_SAMPLES, seed: Any = 0, step: int | None = None,
                 min_std: float = 0.1, estimator: str = "akr_circperm") -> Any:
    r"""Energy score of the predictive mixture against the true future (metres).

    The 2-D energy score (Gneiting and Raftery 2007) of :math:`p_h` at the true position,

    .. math::

        \mathrm{ES}_h = \mathbb E \lVert X - f_h \rVert
            - \tfrac12\, \mathbb E \lVert X - X' \rVert, \qquad X, X' \sim p_h
            \text{ independent},

    averaged over the horizon, :math:`\frac1H \sum_h \mathrm{ES}_h` (``step=None``), or at
    one step (``step=h``; ``-1`` the last). Lower is better; for a point mass (``std = 0``,
    ``min_std = 0``) it is the Euclidean error :math:`\lVert m_h - f_h \rVert`, for one
    Gaussian centred on the truth :math:`s \sqrt{\pi} (1/\sqrt2 - 1/2) \approx 0.367 s`.
    The expectations are taken over ``n_samples`` draws (module docstring) by
    :func:`scoringrules.es_ensemble` with its numpy backend and ``estimator``:
    ``"akr_circperm"`` (default; the spread term pairs draw ``m`` with draw ``m + M/2``:
    unbiased for independent draws, :math:`O(M)`), ``"fair"`` (all pairs, unbiased,
    :math:`O(M^2)` memory) or ``"nrg"`` (all pairs with the diagonal, biased by
    :math:`O(1/M)`).

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
    std : (..., J, H) array-like
        Positional standard deviation per axis (metres, >= 0), floored at ``min_std``.
    weights : (..., J) array-like
    future : (..., H, 2) array-like
    n_samples : int, default 1000
        Draws per case (shared by its steps), >= 2.
    seed : int or numpy.random.Generator, default 0
    step : int or None, default None
        None for the mean over the horizon, else a step index in ``[-H, H)``.
    min_std : float, default 0.1
        Floor of ``std`` (metres), >= 0 (the NLL's, so that every score reads the same
        mixture).
    estimator : str, default "akr_circperm"

    Returns
    -------
    es : (...) float
    """
    paths, s, w, future, batch = _mixture_inputs(paths, std, weights, future, min_std, False)
    check_choice("estimator", estimator, _ES_ESTIMATORS)
    B, J, H = s.shape
    if step is not None:
        if not isinstance(step, (int, np.integer)) or isinstance(step, bool):
            raise ParameterError(f"step must be None or an int, got {step!r}")
        keep = _check_steps(step, H, "step")
        paths, s, future = paths[:, :, keep], s[:, :, keep], future[:, keep]
    u, z = _base_draws(seed, n_samples)
    n_h = s.shape[-1]
    per_case = int(n_samples) * n_h * 2 * (int(n_samples) if estimator != "akr_circperm" else 1)
    out = np.empty(B)
    for b in _blocks(B, per_case):
        x = _samples(paths[b], s[b], w[b], u, z)  # (b, M, n_h, 2)
        es = scoringrules.es_ensemble(future[b], np.moveaxis(x, 1, 2), m_axis=-2,
                                      v_axis=-1, estimator=estimator, backend="numpy")
        out[b] = np.asarray(es).mean(axis=-1)
    return _scalar(out.reshape(batch))
