"""B-CASNSC's tempering: how much of the GP likelihood to trust, fitted on training data.

The weights are ``w_j ∝ p(j | k_hat, c) P(t' | GP_{k_hat j})^beta``. The GP likelihood of a
2.5 s observation sums ~25 per-sample terms, so it is far sharper than its evidence about the
*next* atom warrants; ``beta`` measures how much of it to trust. With ``beta`` fixed, a factor
``s`` on the positional std is chosen: the rolled-out GP variance describes heading noise
along one pattern, not the spread of real futures.

Both are chosen on an inner split of the *training* tracks only (:func:`fit_tempering`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from ..data.tracks import TrackSet
from ..evaluation import metrics as M
from ..evaluation.protocols import decision_cases, sliding_cases
from ..prediction import BatchPrediction
from ..scene.scene import Scene

__all__ = ["Tempering", "fit_tempering", "inner_split", "TEMPERATURES", "STD_SCALES",
           "VALIDATION_FOLDS"]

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


def inner_split(tracks: TrackSet, seed: int) -> tuple[TrackSet, TrackSet]:
    """The training tracks split by track (seeded): ``(inner 80 %, validation 20 %)``."""
    ids = list(tracks.ids)
    perm = np.random.default_rng(int(seed) + 7).permutation(len(ids))
    n_val = max(1, len(ids) // VALIDATION_FOLDS)
    return (tracks.subset([ids[i] for i in perm[n_val:]]),
            tracks.subset([ids[i] for i in perm[:n_val]]))


def _tempered_weights(b: BatchPrediction, beta: float) -> np.ndarray:
    return torch.softmax(beta * b.log_likelihoods.nan_to_num(neginf=0.0) + b.log_prior,
                         dim=1).numpy()


def fit_tempering(model, val: TrackSet, scene: Scene | None) -> Tempering:
    """Choose ``beta`` and the std factor on the validation tracks of the inner split.

    ``model`` is the estimator fitted (untempered, without behaviours) on the other 80 % of
    the training tracks (:func:`inner_split`); it predicts the ``decision`` cases of the
    validation tracks (plus ``sliding`` cases when there are fewer than 5). Each ``beta`` of
    :data:`TEMPERATURES` re-weights the same candidates; the one with the lowest mean Brier
    score of the weights against the correct candidate
    (:func:`~bayes_casnsc.evaluation.metrics.correct_candidate`) is kept. Then each factor of
    :data:`STD_SCALES` scales the std, scored by the mean mixture NLL of the true futures.

    Parameters
    ----------
    model : fitted estimator with ``predict_batch``
    val : the validation tracks; scene : their scene
    """
    try:
        cases = decision_cases(val, scene)
    except ValueError:
        cases = []
    if len(cases) < 5:
        cases += sliding_cases(val)
    if not cases:
        return Tempering()
    b = model.predict_batch([c.window.observed for c in cases], scene,
                                       [c.window.t_now for c in cases])
    masks = [b.mask[i].numpy() for i in range(len(cases))]
    correct = [int(M.correct_candidate(b.paths[i].numpy()[m], np.ones(m.sum()),
                                       c.window.observed.xy[-1], c.window.future.xy))
               for i, (c, m) in enumerate(zip(cases, masks))]
    scores = {}
    for beta in TEMPERATURES:
        w = _tempered_weights(b, beta)
        scores[beta] = float(np.mean([M.brier_score(w[i][m], correct[i])
                                      for i, m in enumerate(masks)]))
    best = min(scores.values())
    beta = max(bt for bt, v in scores.items() if v <= best + 1e-12)
    w = _tempered_weights(b, beta)
    nll = {}
    for sc in STD_SCALES:
        nll[sc] = float(np.mean([
            M.mixture_nll(b.paths[i].numpy()[m], sc * b.std[i].numpy()[m], w[i][m],
                          c.window.future.xy) for i, (c, m) in enumerate(zip(cases, masks))]))
    return Tempering(float(beta), scores, float(min(nll, key=nll.get)), nll)
