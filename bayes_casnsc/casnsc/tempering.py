"""B-CASNSC's tempering: how much of the GP likelihood to trust, fitted on training data.

The weights are ``w_j ∝ p(j | k_hat, c) P(t' | GP_{k_hat j})^beta``. The GP likelihood of a
2.5 s observation sums ~25 per-sample terms, so it is far sharper than its evidence about the
*next* atom warrants; ``beta`` measures how much of it to trust. With ``beta`` fixed, a factor
``s`` on the positional std is chosen: the rolled-out GP variance describes heading noise
along one pattern, not the spread of real futures.

Both are chosen on held-out *training* tracks only (:func:`inner_split`, :func:`fit_tempering`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from ..data.tracks import TrackSet
from ..evaluation import metrics as M
from ..evaluation.protocols import decision_cases, sliding_cases
from ..scene.scene import Scene
from .rollout import observed_speed_spread, with_speed_spread

__all__ = ["Tempering", "HeldOutCase", "tempered_weights", "fit_tempering", "held_out_cases",
           "tempering_from_cases", "with_observed_spread", "inner_split", "TEMPERATURES",
           "STD_SCALES", "VALIDATION_FOLDS", "validation_cases"]

#: The grid of ``beta`` (by mean Brier score; ties go to the larger ``beta``).
TEMPERATURES = (0.0, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)
#: The grid of the std factor ``s`` (by mean mixture NLL).
STD_SCALES = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)
#: One track in this many is held out for the choice (20 %).
VALIDATION_FOLDS = 5


@dataclass(frozen=True)
class Tempering:
    """The fitted tempering: ``beta`` and the std factor, with the score of every grid value
    (empty when there was too little data to choose: ``beta = s = 1``)."""

    temperature: float = 1.0
    temperature_scores: dict = field(default_factory=dict)
    std_scale: float = 1.0
    std_scale_scores: dict = field(default_factory=dict)


def inner_split(tracks: TrackSet, seed: int, folds: int = 1) -> list[tuple[TrackSet, TrackSet]]:
    """The training tracks split by track (seeded) into ``(inner, validation)`` pairs.

    ``folds=1``: one pair, a fifth of the tracks (at least one) held out. ``folds=K >= 2``:
    K pairs whose validation parts partition the tracks (cross-fitting: every training track
    is predicted once by a model that did not see it).
    """
    ids = list(tracks.ids)
    perm = np.random.default_rng(int(seed) + 7).permutation(len(ids))
    if int(folds) <= 1:
        n_val = max(1, len(ids) // VALIDATION_FOLDS)
        parts = [perm[:n_val]]
    else:
        parts = [p for p in np.array_split(perm, int(folds)) if len(p)]
    out = []
    for part in parts:
        held = set(part.tolist())
        out.append((tracks.subset([ids[i] for i in range(len(ids)) if i not in held]),
                    tracks.subset([ids[i] for i in sorted(held)])))
    return out


def validation_cases(val: TrackSet, scene: Scene | None, model=None) -> list:
    """The held-out cases of ``val``: its ``decision`` cases, plus its ``sliding`` cases when
    there are fewer than 5 (or no scene to find decision points in); windows of ``model``'s
    ``obs_s``, ``horizon_s`` and ``dt`` (the defaults without a model)."""
    kw = {} if model is None else dict(obs_s=model.obs_s, future_s=model.horizon_s,
                                       dt=model.dt)
    try:
        cases = decision_cases(val, scene, **kw)
    except ValueError:
        cases = []
    if len(cases) < 5:
        cases += sliding_cases(val, **kw)
    return cases


def tempered_weights(ll: np.ndarray, lp: np.ndarray, beta: float) -> np.ndarray:
    """``softmax(beta ll + lp)`` over one case's candidates, ``(J,)`` (``-inf`` likelihoods
    count as 0, as in the prediction)."""
    eta = beta * np.nan_to_num(ll, neginf=0.0) + lp
    w = np.exp(eta - eta.max())
    return w / w.sum()


@dataclass(frozen=True)
class HeldOutCase:
    """One held-out case as an untempered inner model predicted it (:func:`held_out_cases`).

    Attributes
    ----------
    key : ``(track id, t_now)``
    paths : (J, H, 2) array; std : (J, H) array, metres (the model's own, untempered)
    ll : (J,) array, the GP log likelihoods; lp : (J,) array, the log transition prior
    last : (2,) array, the last observed position; future : (H, 2) array, the true future
    correct : int, the correct candidate
        (:func:`~bayes_casnsc.evaluation.metrics.correct_candidate`)
    pace_change : float, m/s (``BatchPrediction.pace_change``); t : (H,) array, seconds
    """

    key: tuple
    paths: np.ndarray
    std: np.ndarray
    ll: np.ndarray
    lp: np.ndarray
    last: np.ndarray
    future: np.ndarray
    correct: int
    pace_change: float
    t: np.ndarray


def held_out_cases(held_out: Sequence[tuple[object, TrackSet]],
                   scene: Scene | None) -> list[HeldOutCase]:
    """The held-out cases of every ``(model, val)`` pair (:func:`inner_split`), each predicted
    once by its untempered model (one batch per pair): the decision cases of ``val``, plus
    its sliding cases when there are fewer than 5 (:func:`validation_cases`)."""
    out = []
    for model, val in held_out:
        cases = validation_cases(val, scene, model)
        if not cases:
            continue
        b = model.predict_batch([c.window.observed for c in cases], scene,
                                [c.window.t_now for c in cases])
        t = b.t.numpy()
        for i, c in enumerate(cases):
            m = b.mask[i].numpy()
            paths = b.paths[i].numpy()[m]
            last, fut = c.window.observed.xy[-1], c.window.future.xy
            out.append(HeldOutCase(
                key=(c.track_id, round(float(c.window.t_now), 6)), paths=paths,
                std=b.std[i].numpy()[m], ll=b.log_likelihoods[i].numpy()[m],
                lp=b.log_prior[i].numpy()[m], last=last, future=fut,
                correct=int(M.correct_candidate(paths, np.ones(m.sum()), last, fut)),
                pace_change=float(b.pace_change[i]), t=t))
    return out


def with_observed_spread(cases: Sequence[HeldOutCase]) -> list[HeldOutCase]:
    """``cases`` as the same models predict them with ``speed_spread="observed"``: each std
    gains the observation's own speed error in quadrature
    (:func:`~.rollout.with_speed_spread` of :func:`~.rollout.observed_speed_spread`, the
    functions the prediction applies). The cases must come from models without a spread."""
    out = []
    for c in cases:
        spread = observed_speed_spread(torch.tensor(c.pace_change, dtype=torch.float64),
                                       torch.as_tensor(c.t, dtype=torch.float64))  # (H,)
        std = with_speed_spread(torch.as_tensor(c.std, dtype=torch.float64), spread)  # (J, H)
        out.append(replace(c, std=std.numpy()))
    return out


def tempering_from_cases(cases: Sequence[HeldOutCase]) -> Tempering:
    """Choose ``beta`` and the std factor on the held-out ``cases``
    (:func:`held_out_cases`): each ``beta`` of :data:`TEMPERATURES` re-weights the same
    candidates, and the one with the lowest mean Brier score of the weights against the
    correct candidate is kept (ties: the larger ``beta``); then each factor of
    :data:`STD_SCALES` scales the std, scored by the mean mixture NLL of the true futures."""
    if not cases:
        return Tempering()
    scores = {beta: float(np.mean([M.brier_score(tempered_weights(c.ll, c.lp, beta),
                                                 c.correct) for c in cases]))
              for beta in TEMPERATURES}
    best = min(scores.values())
    beta = max(bt for bt, v in scores.items() if v <= best + 1e-12)
    w = [tempered_weights(c.ll, c.lp, beta) for c in cases]
    nll = {sc: float(np.mean([M.mixture_nll(c.paths, sc * c.std, wc, c.future)
                              for c, wc in zip(cases, w)])) for sc in STD_SCALES}
    return Tempering(float(beta), scores, float(min(nll, key=nll.get)), nll)


def fit_tempering(held_out: Sequence[tuple[object, TrackSet]], scene: Scene | None) -> Tempering:
    """Choose ``beta`` and the std factor on held-out training tracks.

    ``held_out`` holds ``(model, val)`` pairs (:func:`inner_split`): each model is the
    estimator fitted (untempered, without behaviours) on the training tracks outside its
    ``val``, and predicts the ``decision`` cases of ``val`` (plus ``sliding`` cases when
    there are fewer than 5). The cases of all pairs are pooled
    (:func:`held_out_cases`) and the choice is :func:`tempering_from_cases`.
    """
    return tempering_from_cases(held_out_cases(held_out, scene))
