"""The paper's transition rules from counts: the candidate set and the count prior.

Habibi et al., Algorithm 1, line 12: from the source atom ``k_hat`` the candidates are the
atoms ``j`` that training tracks moved to, ``T[k_hat, j] > 0``, and each is weighted by its
count. Staying on ``k_hat`` is a candidate when some training track ended on it (``ends``),
or when there is no other. Each rule exists here only: the estimator, the Bayesian transition
model's support and the references call these functions.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..exceptions import ParameterError

__all__ = ["candidate_set", "count_log_prior", "COUNT_FLOOR"]

#: Smallest count of the count prior: a candidate never seen (staying, offered because there
#: is no other candidate) gets half a count instead of a weight of zero.
COUNT_FLOOR = 0.5


def _check_counts(transitions: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T = np.asarray(transitions)
    ends = np.asarray(ends)
    if T.ndim != 2 or T.shape[0] != T.shape[1] or ends.shape != (T.shape[0],):
        raise ParameterError(f"transitions must be (K, K) and ends (K,), got {T.shape}, "
                             f"{ends.shape}")
    return T, ends


def candidate_set(transitions: np.ndarray, ends: np.ndarray, k: int,
                  has_pattern: Callable[[int, int], bool] | None = None) -> list[int]:
    """Next atoms considered from source atom ``k``.

    ``[j != k with T[k, j] > 0 (and a pattern (k, j) when has_pattern is given)]``, then
    ``k`` itself ("stay") when ``ends[k] > 0`` or the list is empty.

    Parameters
    ----------
    transitions : (K, K) int array, ``T``
    ends : (K,) int array, tracks ending on each atom
    k : source atom
    has_pattern : optional ``(k, j) -> bool``, whether the GP pattern ``(k, j)`` exists

    Returns
    -------
    list of int, the candidates in increasing atom order, "stay" last
    """
    T, ends = _check_counts(transitions, ends)
    out = [int(j) for j in np.flatnonzero(T[k] > 0)
           if j != k and (has_pattern is None or has_pattern(int(k), int(j)))]
    if ends[k] > 0 or not out:
        out.append(int(k))
    return out


def count_log_prior(transitions: np.ndarray, ends: np.ndarray, k: np.ndarray,
                    j: np.ndarray) -> np.ndarray:
    """Log count prior of candidates ``(k, j)``: ``log max(T[k, j], 0.5)``, ``ends[k]`` for
    staying (``j == k``).

    Parameters
    ----------
    transitions : (K, K); ends : (K,)
    k, j : (m,) int arrays, source and next atom of each candidate

    Returns
    -------
    (m,) float64 array
    """
    T, ends = _check_counts(transitions, ends)
    k = np.asarray(k, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    prior = np.where(j == k, ends[k], T[k, j])
    return np.log(np.maximum(prior.astype(np.float64), COUNT_FLOOR))
