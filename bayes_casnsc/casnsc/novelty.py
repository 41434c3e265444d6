r"""Novelty flags: observations unlike any the model was fitted on (out of distribution).

A prediction starts from the unitary pattern that explains the observed window best
(:func:`~bayes_casnsc.casnsc.batch.source_log_likelihoods`). Its log likelihood per observed
sample,

.. math:: \ell = \frac{1}{n} \max_k \log P(t' \mid GP^{uni}_k),

with ``n`` the samples of the window that enter the likelihoods (the likelihood mask), says
how well *any* learned pattern explains what was seen, on a scale that does not grow with the
window's length. At ``fit`` the same figure over the training windows gives its usual range;
:func:`fit_novelty` keeps a low quantile of it (1 % by default) as the threshold, and
:func:`novelty_flags` flags a prediction whose ``ell`` lies below: its observation is
explained worse than all but that share of the training windows (a track far off the map, on
another intersection, or moving unlike anyone in the training data). With training windows
drawn like the test windows, about ``quantile`` of them are flagged by construction.

The threshold is a plain frozen dataclass with :meth:`NoveltyThreshold.to_dict` /
:meth:`NoveltyThreshold.from_dict` of plain floats and ints, for model files.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..data.tracks import Track, TrackSet
from ..exceptions import DataError, ParameterError
from ..scene.scene import Scene

__all__ = ["NoveltyThreshold", "DEFAULT_QUANTILE", "fit_novelty", "novelty_flags",
           "best_source_ll_per_sample", "support_scores", "support_from_variances", "Novelty",
           "observation_scores", "window_scores", "fit_model_novelty", "MAX_NOVELTY_WINDOWS"]

#: Share of the training windows below the threshold (:func:`fit_novelty`).
DEFAULT_QUANTILE = 0.01


@dataclass(frozen=True)
class NoveltyThreshold:
    """The novelty threshold fitted on the training windows.

    Attributes
    ----------
    threshold : float, log likelihood per observed sample; below it an observation is novel
    quantile : float, the share of the training windows below ``threshold``
    n_windows : int, training windows it was fitted on
    median : float, the training windows' median (for messages: how far below a flagged
        observation lies)
    """

    threshold: float
    quantile: float
    n_windows: int
    median: float

    def __post_init__(self) -> None:
        for name in ("threshold", "median"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                    or not np.isfinite(v):
                raise ParameterError(f"NoveltyThreshold.{name} must be a finite number, got "
                                     f"{v!r}")
            object.__setattr__(self, name, float(v))
        _check_quantile(self.quantile)
        object.__setattr__(self, "quantile", float(self.quantile))
        if isinstance(self.n_windows, bool) or int(self.n_windows) != self.n_windows \
                or self.n_windows < 1:
            raise ParameterError(f"NoveltyThreshold.n_windows must be a positive integer, got "
                                 f"{self.n_windows!r}")
        object.__setattr__(self, "n_windows", int(self.n_windows))

    def flags(self, best_ll_per_sample: np.ndarray) -> np.ndarray:
        """:func:`novelty_flags` with this threshold: ``(P,)`` bool."""
        return novelty_flags(best_ll_per_sample, self)

    def to_dict(self) -> dict[str, Any]:
        """Plain floats and an int (storable with ``torch.save`` and in JSON)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> NoveltyThreshold:
        """Inverse of :meth:`to_dict`; :class:`~bayes_casnsc.exceptions.DataError` naming
        the missing keys."""
        if not isinstance(d, Mapping):
            raise DataError(f"a novelty threshold must be a mapping, got {type(d).__name__}")
        missing = [k for k in ("threshold", "quantile", "n_windows", "median") if k not in d]
        if missing:
            raise DataError(f"novelty threshold lacks {missing} (has {sorted(d)})")
        return cls(d["threshold"], d["quantile"], d["n_windows"], d["median"])


def _check_quantile(q: Any) -> None:
    if isinstance(q, bool) or not isinstance(q, (int, float, np.floating)) or not (0.0 < q < 1.0):
        raise ParameterError(f"quantile must be a number in (0, 1), got {q!r}")


def _vector(values: Any, name: str) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be numeric, got {type(values).__name__}") from None
    if v.ndim != 1:
        raise ParameterError(f"{name} must have shape (P,), got {v.shape}")
    return v


def best_source_ll_per_sample(source_log_likelihoods: Any, n_samples: Any) -> np.ndarray:
    r"""``ell = max_k ll[p, k] / n[p]`` of each observation: ``(P,)``.

    Parameters
    ----------
    source_log_likelihoods : (P, K) ``log P(t' | GP^uni_k)`` (``-inf`` for atoms without a
        unitary pattern), e.g. ``BatchPrediction.source_log_likelihoods``
    n_samples : (P,) samples of each window that enter the likelihoods (the likelihood
        mask's row sums), positive

    Returns
    -------
    (P,) float array (``-inf`` where no atom has a pattern)
    """
    ll = np.asarray(source_log_likelihoods, dtype=np.float64)
    if ll.ndim != 2 or ll.shape[1] == 0:
        raise ParameterError(f"source_log_likelihoods must have shape (P, K), K >= 1, got "
                             f"{ll.shape}")
    n = _vector(n_samples, "n_samples")
    if n.shape[0] != ll.shape[0]:
        raise ParameterError(f"n_samples has {n.shape[0]} entries for {ll.shape[0]} "
                             "observations")
    if not np.all(n > 0):
        raise ParameterError(f"n_samples must be positive, got {n[~(n > 0)][:5].tolist()}")
    if np.isnan(ll).any():
        raise ParameterError("source_log_likelihoods contain NaN")
    return ll.max(axis=1) / n


def fit_novelty(source_ll_per_sample: np.ndarray,
                quantile: float = DEFAULT_QUANTILE) -> NoveltyThreshold:
    """The novelty threshold: the ``quantile`` of the training windows' best source log
    likelihood per sample.

    ``threshold = numpy.quantile(values, quantile)`` (linear interpolation between order
    statistics: with fewer than ``1 / quantile`` windows it lies between the lowest two).

    Parameters
    ----------
    source_ll_per_sample : (W,) ``ell`` of each training window
        (:func:`best_source_ll_per_sample`), finite
    quantile : share of the training windows below the threshold, in (0, 1)

    Raises
    ------
    DataError
        No window, or a value that is not finite (naming its index).
    ParameterError
        A quantile outside (0, 1), or values of the wrong shape.
    """
    _check_quantile(quantile)
    v = _vector(source_ll_per_sample, "source_ll_per_sample")
    if v.size == 0:
        raise DataError("fit_novelty needs the log likelihoods of at least one training window")
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise DataError(f"training window {int(bad[0])} has log likelihood per sample "
                        f"{v[bad[0]]} ({bad.size} windows not finite): every training window "
                        "needs a unitary pattern that scores it")
    return NoveltyThreshold(threshold=float(np.quantile(v, quantile)), quantile=float(quantile),
                            n_windows=int(v.size), median=float(np.median(v)))


def novelty_flags(best_ll_per_sample: np.ndarray,
                  threshold: NoveltyThreshold | float) -> np.ndarray:
    """Flag observations explained worse than the training windows: ``ell < threshold``.

    Parameters
    ----------
    best_ll_per_sample : (P,) ``ell`` of each observation (:func:`best_source_ll_per_sample`);
        ``-inf`` (no pattern scores it) is flagged
    threshold : NoveltyThreshold, or its ``threshold`` as a float

    Returns
    -------
    (P,) bool array, True where novel
    """
    t = threshold.threshold if isinstance(threshold, NoveltyThreshold) else threshold
    if isinstance(t, bool) or not isinstance(t, (int, float, np.floating)) or not np.isfinite(t):
        raise ParameterError(f"threshold must be a NoveltyThreshold or a finite number, got "
                             f"{threshold!r}")
    v = _vector(best_ll_per_sample, "best_ll_per_sample")
    if np.isnan(v).any():
        raise ParameterError(f"best_ll_per_sample has NaN at index {int(np.flatnonzero(np.isnan(v))[0])}")
    return v < float(t)


#: At most this many windows (an evenly spaced subset) fit a model's thresholds.
MAX_NOVELTY_WINDOWS = 2000


def support_scores(uni, X_last: Any) -> np.ndarray:
    r"""How close each observation ends to the data of the best-supported unitary pattern:

    .. math:: s = -\min_k \frac{1}{2} \sum_{o \in \{x, y\}}
        \frac{\sigma^2_{k,o}(x_*)}{\sigma^2_{f,k,o}} \in [-1, 0],

    the GP's latent predictive variance at the last observed features ``x_*`` relative to
    its prior variance: ``0`` on a pattern's data, ``-1`` far from every pattern's data
    (the GP then predicts its prior, and with the constant-velocity prior mean a walk far
    from the data is explained as well as one on it, so the likelihood alone cannot tell).

    Parameters
    ----------
    uni : GPEntries of the unitary patterns (``Ku`` entries)
    X_last : (P, d) tensor, the last observed sample's features

    Returns
    -------
    (P,) float array
    """
    import torch

    X = torch.as_tensor(X_last)
    _, var = uni.predict(X[None].expand(len(uni), *X.shape))  # (Ku, P, 2)
    return support_from_variances(var, uni.outputscale)


def support_from_variances(var: Any, outputscale: Any) -> np.ndarray:
    """The support of :func:`support_scores` from the latent variances ``var (Ku, P, 2)`` at
    the last observed features and the patterns' prior variances ``outputscale (Ku, 2)``:
    ``(P,)`` float array."""
    rel = (var / outputscale[:, None, :]).mean(-1)  # (Ku, P)
    return -rel.min(0).values.double().cpu().numpy()


@dataclass(frozen=True)
class Novelty:
    """A model's two novelty thresholds: the best source log likelihood per sample
    (:func:`best_source_ll_per_sample`: an observation no pattern explains) and the support
    (:func:`support_scores`: an observation that ends away from every pattern's data). An
    observation below either is ``novel``."""

    likelihood: NoveltyThreshold
    support: NoveltyThreshold

    def flags(self, ell: np.ndarray, support: np.ndarray) -> np.ndarray:
        """``(P,)`` bool: below either threshold."""
        return novelty_flags(ell, self.likelihood) | novelty_flags(support, self.support)

    def to_dict(self) -> dict[str, Any]:
        return {"likelihood": self.likelihood.to_dict(), "support": self.support.to_dict()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Novelty:
        if not isinstance(d, Mapping) or not {"likelihood", "support"} <= set(d):
            raise DataError("a model's novelty needs 'likelihood' and 'support' thresholds, "
                            f"got {sorted(d) if isinstance(d, Mapping) else type(d).__name__}")
        return cls(NoveltyThreshold.from_dict(d["likelihood"]),
                   NoveltyThreshold.from_dict(d["support"]))


def observation_scores(uni, ll_src: Any, obs, var_last: Any = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``(ell, support)`` of a batch's observations, each ``(P,)``: from the source log
    likelihoods ``(P, K)``, the observation (:class:`~.batch.Observation`) and the unitary
    patterns' latent variances at its last samples ``var_last (Ku, P, 2)`` (both from
    :func:`~.batch.source_log_likelihoods`; without ``var_last`` the last samples are
    predicted again, :func:`support_scores`)."""
    ell = best_source_ll_per_sample(np.asarray(ll_src.cpu()), obs.mask.sum(1).cpu().numpy())
    if var_last is None:
        return ell, support_scores(uni, obs.X[:, -1])
    return ell, support_from_variances(var_last, uni.outputscale)


def window_scores(model, observed: Sequence[Track], scene: Scene | None,
                  t_now: Sequence[float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`observation_scores` of observed windows under ``model``, the
    :class:`~.predictor.Predictor` of a fitted state (``CASNSC.predictor()``)."""
    import torch

    with torch.inference_mode():
        state, obs, (ll, var_last) = model.observe_sources(list(observed), scene, t_now,
                                                            torch.float64, "cpu", 64.0)
        return observation_scores(state[3], ll, obs, var_last)


def fit_model_novelty(model, tracks: TrackSet, scene: Scene | None,
                      held_out: Sequence[tuple[object, TrackSet]] = (),
                      quantile: float = DEFAULT_QUANTILE) -> Novelty | None:
    """The novelty thresholds of ``model``, the :class:`~.predictor.Predictor` of a fitted
    state (:class:`Novelty`).

    Fitted on windows the scoring model did not see where there are some: each inner model
    of ``held_out`` (:func:`~.tempering.inner_split`) scores the windows of its held-out
    tracks, whose figures are what a new track of the same scene gives. Without held-out
    models, ``model`` scores the windows of its own training ``tracks``: they are explained
    better than new tracks are, so more than ``quantile`` of new ordinary windows are then
    flagged. Windows: every ``obs_s`` window, one per second, moving or not
    (:func:`~bayes_casnsc.evaluation.protocols.sliding_cases`), at most
    :data:`MAX_NOVELTY_WINDOWS`. ``None`` when there is no window.
    """
    from ..evaluation.protocols import sliding_cases

    ells, sups = [], []
    for m, part in (held_out or [(model, tracks)]):
        cases = sliding_cases(part, obs_s=m.obs_s, future_s=2 * m.dt, dt=m.dt, min_speed=0.0)
        if len(cases) > MAX_NOVELTY_WINDOWS:
            keep = np.linspace(0, len(cases) - 1, MAX_NOVELTY_WINDOWS).round().astype(int)
            cases = [cases[i] for i in keep]
        if cases:
            e, s = window_scores(m, [c.window.observed for c in cases], scene,
                                 [c.window.t_now for c in cases])
            ells.append(e)
            sups.append(s)
    if not ells:
        return None
    e, s = np.concatenate(ells), np.concatenate(sups)
    ok = np.isfinite(e) & np.isfinite(s)
    if not ok.any():
        return None
    return Novelty(fit_novelty(e[ok], quantile), fit_novelty(s[ok], quantile))
