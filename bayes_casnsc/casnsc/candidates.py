"""The candidate rows of a batched prediction and their log prior (Algorithm 1, line 12).

Each pedestrian has its source atom ``k_hat`` (:func:`source_sets`); each source ``k``
contributes one row per candidate next atom of the candidate set
(:func:`~bayes_casnsc.transitions.counts.candidate_set`, through
:meth:`~.predictor.Predictor.candidates`). The rows carry their pedestrian, source, next atom, GP
pattern and log prior as one :class:`CandidateRows` table.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..transitions.counts import candidate_set, count_log_prior

__all__ = ["CandidateRows", "source_sets", "candidate_support", "candidate_rows",
           "count_row_log_prior", "bayes_row_log_prior"]

@dataclass(frozen=True, eq=False)
class CandidateRows:
    """``M`` candidate rows of a batch of pedestrians.

    Attributes
    ----------
    ped : (M,) int, pedestrian of each row
    source : (M,) int, source atom ``k``
    atom : (M,) int, next atom ``j`` (``j == k``: stay on ``k``)
    index : (M,) int, position of ``j`` in the candidate list of ``k``
    source_log_weight : (M,) float, log posterior weight of the source (0 for the argmax)
    slot : (M,) int, position of the row among its pedestrian's rows (column of ``(P, J)``)
    gp : (M,) int, index of the pattern ``(k, j)`` in the GP bank
    log_prior : (M,) float, log prior of the row (filled by one of the prior functions)
    """

    ped: np.ndarray
    source: np.ndarray
    atom: np.ndarray
    index: np.ndarray
    source_log_weight: np.ndarray
    slot: np.ndarray
    gp: np.ndarray
    log_prior: np.ndarray

    def __len__(self) -> int:
        return int(self.ped.shape[0])

    def with_log_prior(self, log_prior: np.ndarray) -> CandidateRows:
        return replace(self, log_prior=np.asarray(log_prior, dtype=np.float64))


def source_sets(k_hat: np.ndarray) -> list[list[tuple[int, float]]]:
    """Per pedestrian, the source atoms whose candidates are rolled out, with their log
    weight: ``[(k_hat, 0.0)]``, the paper's argmax (``k_hat (P,)``)."""
    return [[(int(k), 0.0)] for k in k_hat]


def candidate_support(transitions: np.ndarray, ends: np.ndarray,
                      gps: Mapping[tuple[int, int], object]) -> dict[int, list[int]]:
    """``{k: candidates of k}`` of every atom with a unitary pattern
    (:func:`~bayes_casnsc.transitions.counts.candidate_set` over the patterns ``gps``): the
    supports of the Bayesian transition model."""
    K = int(transitions.shape[0])
    return {k: candidate_set(transitions, ends, k, has_pattern=lambda i, j: (i, j) in gps)
            for k in range(K) if (k, k) in gps}


def candidate_rows(sources: Sequence[Sequence[tuple[int, float]]],
                   candidates: Callable[[int], list[int]],
                   gp_index: Mapping[tuple[int, int], int]) -> CandidateRows:
    """The rows of every pedestrian's sources and their candidates (log prior zero)."""
    cand = {k: candidates(int(k)) for k in {k for src in sources for k, _ in src}}
    ped, src, nxt, idx, lsw = [], [], [], [], []
    for i, srcs in enumerate(sources):
        for k, lpk in srcs:
            js = cand[k]
            ped += [i] * len(js)
            src += [k] * len(js)
            nxt += js
            idx += list(range(len(js)))
            lsw += [lpk] * len(js)
    ped_a = np.array(ped)
    src_a, nxt_a = np.array(src), np.array(nxt, dtype=np.int64)
    slot = np.concatenate([np.arange(n) for n in np.bincount(ped_a, minlength=len(sources))])
    gp = np.array([gp_index[(int(k), int(j))] for k, j in zip(src_a, nxt_a)])
    return CandidateRows(ped=ped_a, source=src_a, atom=nxt_a, index=np.array(idx),
                         source_log_weight=np.array(lsw), slot=slot, gp=gp,
                         log_prior=np.zeros(ped_a.shape[0]))


def count_row_log_prior(rows: CandidateRows, transitions: np.ndarray, ends: np.ndarray,
                        use_counts: bool) -> np.ndarray:
    """The paper's prior: :func:`~bayes_casnsc.transitions.counts.count_log_prior` of each
    row (zero without ``use_counts``)."""
    if not use_counts:
        return np.zeros(len(rows))
    return count_log_prior(transitions, ends, rows.source, rows.atom)


def bayes_row_log_prior(rows: CandidateRows, transition_model, phi: np.ndarray) -> np.ndarray:
    """B-CASNSC's prior: ``log p(k | t') + log p(j | k, c)``, the Pyro posterior predictive
    of the next atom given the context ``phi (P, p)`` of each pedestrian."""
    out = rows.source_log_weight.astype(np.float64).copy()
    for k in np.unique(rows.source):
        sel = np.flatnonzero(rows.source == k)
        pr = transition_model.predict_proba(int(k), phi[rows.ped[sel]])  # (m, J_k)
        out[sel] += np.log(np.maximum(pr[np.arange(sel.size), rows.index[sel]], 1e-300))
    return out
