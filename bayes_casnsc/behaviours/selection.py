r"""The behaviour categorical's context chosen on its labelled windows
(``behaviour_context="select"``).

The categorical can read the nearest corner's signals and curb distances beside the observed
motion. Whether that context predicts the behaviours, or only describes the intersection it
was fitted on, is measured on the labelled windows themselves: for each option ``o`` (a tuple
of context groups, the simplest first), the categorical is cross-fitted over the windows'
tracks (K folds by track, :func:`~bayes_casnsc.evaluation.protocols.kfold_split`) and every
window ``n`` gets its held-out log score :math:`s_{o,n} = \log p_o(y_n \mid c_n)`. With
:math:`\bar s_{o,t}` the mean over the windows of track ``t``, the rule is the
one-standard-error rule (Hastie, Tibshirani & Friedman, *The Elements of Statistical
Learning*, 2nd ed., sec. 7.10) with the track as the unit:

.. math::

    o^\star_s = \arg\max_o \bar s_o, \qquad
    o^\star = \min\{\, o : \bar s_{o^\star_s} - \bar s_o \le
        \mathrm{se}_t(\bar s_{o^\star_s, t} - \bar s_{o, t}) \,\},

the first (simplest) option whose score is within one standard error of the best, so a
context group enters only when it predicts held-out tracks' behaviours better by more than
its noise. With fewer than two tracks nothing is cross-fitted and the first option is kept.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..evaluation.protocols import kfold_split
from ..transitions import BayesianTransitionModel, TransitionData, TransitionModelConfig

__all__ = ["ContextChoice", "fit_categorical", "held_out_proba", "held_out_log_scores",
           "log_scores", "choose_context",
           "CONTEXT_FOLDS", "MIN_SCALE"]

#: Folds (by track) of the cross-fitted log scores.
CONTEXT_FOLDS = 5
#: Smallest feature scale of the standardisation (a constant feature stays 0).
MIN_SCALE = 1e-3


def fit_categorical(X: np.ndarray, labels: np.ndarray, track: np.ndarray,
                    names: Sequence[str], n_categories: int,
                    config: TransitionModelConfig | None
                    ) -> tuple[BayesianTransitionModel, np.ndarray, np.ndarray]:
    """The behaviour categorical on windows' features standardised with their own mean and
    std (``phi = (X - m) / s``): one source ``0`` over ``n_categories``.

    Parameters
    ----------
    X : (N, p) features; labels : (N,) ints; track : (N,) int track index of each window;
    names : p feature names; config : the Pyro model's inference settings

    Returns
    -------
    the fitted BayesianTransitionModel, ``m (p,)`` and ``s (p,)``
    """
    mean, scale = X.mean(0), np.maximum(X.std(0), MIN_SCALE)
    data = TransitionData(source=np.zeros(len(labels), dtype=np.int64), target=labels,
                          phi=(X - mean) / scale, feature_names=tuple(names), track=track)
    model = BayesianTransitionModel(config).fit(data, support={0: tuple(range(n_categories))})
    return model, mean, scale


@dataclass(frozen=True)
class ContextChoice:
    """The chosen context groups and every option's held-out figures.

    Attributes
    ----------
    chosen : tuple of str
    scores : dict ``"+".join(option) or "motion"`` -> ``{"log_score", "se", "n_windows",
        "n_tracks"}`` (``se``: the per-track paired standard error against the best option);
        empty when nothing was cross-fitted
    """

    chosen: tuple[str, ...]
    scores: dict = field(default_factory=dict)


def held_out_proba(X: np.ndarray, labels: np.ndarray, tracks: np.ndarray,
                   names: Sequence[str], n_categories: int,
                   config: TransitionModelConfig | None, folds: int, seed: int,
                   X_other: np.ndarray | None = None, tracks_other: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Cross-fitted ``p(. | c_n)`` of every labelled window, and of other windows.

    The folds are K folds (``folds``, ``seed``) of the labelled windows' tracks; each fold's
    categorical is fitted on the labelled windows of the other folds' tracks and predicts the
    windows of its own tracks. An other window (unlabelled, ``X_other``) is predicted by the
    fold of its track, or by the first fold's categorical when its track has no labelled
    window (no fold saw it).

    Parameters
    ----------
    X : (N, p) unstandardised features; labels : (N,) ints in ``[0, n_categories)``;
    tracks : (N,) track of each window; names : p feature names;
    config : the categorical's inference settings; folds, seed : the split by track
    X_other : (M, p) features of other windows, optional; tracks_other : (M,) their tracks

    Returns
    -------
    proba : (N, C) array; proba_other : (M, C) array (``(0, C)`` without ``X_other``)
    """
    ids = list(np.unique(tracks))
    out = np.full((len(labels), n_categories), np.nan)
    X_other = np.zeros((0, X.shape[1])) if X_other is None else np.asarray(X_other)
    tracks_other = (np.zeros(0, dtype=tracks.dtype) if tracks_other is None
                    else np.asarray(tracks_other))
    other = np.full((len(X_other), n_categories), np.nan)
    for f, (train_ids, test_ids) in enumerate(kfold_split(ids, min(int(folds), len(ids)),
                                                          seed)):
        tr, te = np.isin(tracks, train_ids), np.isin(tracks, test_ids)
        cat, mean, scale = fit_categorical(X[tr], labels[tr],
                                           np.unique(tracks[tr], return_inverse=True)[1],
                                           names, n_categories, config)
        out[te] = cat.predict_proba(0, (X[te] - mean) / scale)  # (n_te, C)
        mine = np.isin(tracks_other, test_ids) | (
            (f == 0) & ~np.isin(tracks_other, ids))
        if mine.any():
            other[mine] = cat.predict_proba(0, (X_other[mine] - mean) / scale)
    return out, other


def held_out_log_scores(X: np.ndarray, labels: np.ndarray, tracks: np.ndarray,
                        names: Sequence[str], n_categories: int,
                        config: TransitionModelConfig | None, folds: int, seed: int
                        ) -> np.ndarray:
    """Cross-fitted ``log p(y_n | c_n)`` of every window: ``(N,)`` (the parameters of
    :func:`held_out_proba`)."""
    p = held_out_proba(X, labels, tracks, names, n_categories, config, folds, seed)[0]
    return log_scores(p, labels)


def log_scores(proba: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``log p(y_n | c_n)`` ``(N,)`` of probabilities ``(N, C)`` (floored at 1e-300)."""
    return np.log(np.maximum(proba[np.arange(len(labels)), labels], 1e-300))


def choose_context(options: Sequence[tuple[str, ...]], scores: Sequence[np.ndarray],
                   tracks: np.ndarray) -> ContextChoice:
    """The one-standard-error rule of the module docstring.

    Parameters
    ----------
    options : context-group tuples, the simplest first
    scores : for each option, :func:`held_out_log_scores` ``(N,)`` of the same windows
    tracks : (N,) the track of each window
    """
    ids = np.unique(tracks)
    if len(ids) < 2:
        return ContextChoice(tuple(options[0]))
    per_track = np.array([[s[tracks == t].mean() for t in ids] for s in scores])  # (O, T)
    best = int(np.argmax(per_track.mean(1)))
    diff = per_track[best] - per_track  # (O, T)
    se = diff.std(1, ddof=1) / np.sqrt(len(ids))
    chosen = int(np.flatnonzero(diff.mean(1) <= se + 1e-12)[0])
    table = {("+".join(o) or "motion"): {"log_score": float(np.mean(s)), "se": float(se[i]),
                                         "n_windows": int(len(s)), "n_tracks": int(len(ids))}
             for i, (o, s) in enumerate(zip(options, scores))}
    return ContextChoice(tuple(options[chosen]), table)
