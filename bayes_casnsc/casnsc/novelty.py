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

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..exceptions import DataError, ParameterError

__all__ = ["NoveltyThreshold", "DEFAULT_QUANTILE", "fit_novelty", "novelty_flags",
           "best_source_ll_per_sample"]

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
