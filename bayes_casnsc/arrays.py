"""Array-generic helpers: code that runs on numpy arrays and on torch tensors alike.

The rollout's step rule (:mod:`bayes_casnsc.casnsc.rollout`), the GP bank's posterior mean
(:meth:`~bayes_casnsc.patterns.GPEntries.mean`) and the built-in feature programs
(:mod:`bayes_casnsc.features.programs`) are written once against the operations numpy and
torch share (operators, ``reshape``, ``sum(axis, keepdims)``, ``argmin``, fancy indexing,
``where``, ``exp``, ``linalg.vector_norm``), and take their namespace from their input.
On a CPU a rollout of few rows runs on numpy, whose per-operation cost (about 1 us) is a
third of torch's eager dispatch; the same code runs on torch for large batches and GPUs.
The few operations whose names differ are here.
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["namespace", "take_rows", "rows_at", "norm_last", "add_product",
           "exp_clamped_", "as_numpy"]


def namespace(x):
    """``numpy`` for a numpy array, ``torch`` for a tensor."""
    return np if isinstance(x, np.ndarray) else torch


def take_rows(x, index):
    """``x[index]`` along the first axis (torch's ``index_select``, cheaper than its fancy
    indexing)."""
    if isinstance(x, np.ndarray):
        return x[index]
    return x.index_select(0, index)


def rows_at(x, index):
    """``x[i, index[i]]`` for every ``i``: ``x (M, C, ...)``, ``index (M,)`` -> ``(M, ...)``
    (numpy's ``take_along_axis`` and ``linalg`` wrappers cost ten times a fancy index)."""
    if isinstance(x, np.ndarray):
        return x[np.arange(x.shape[0]), index]
    return x.gather(1, index.reshape((-1, 1) + (1,) * (x.dim() - 2)).expand(
        (-1, 1) + x.shape[2:]))[:, 0]


def norm_last(x):
    """Euclidean norm over the last axis, kept: ``(..., n)`` -> ``(..., 1)``."""
    if isinstance(x, np.ndarray):
        return np.sqrt((x * x).sum(-1, keepdims=True))
    return torch.linalg.vector_norm(x, dim=-1, keepdim=True)


def add_product(q, a, x):
    """``q + a * x`` (torch's fused ``addcmul``)."""
    if isinstance(q, np.ndarray):
        return q + a * x
    return torch.addcmul(q, a, x)


def exp_clamped_(z, lo: float):
    """``exp(max(z, lo))`` computed in place in ``z`` (which is returned)."""
    if isinstance(z, np.ndarray):
        np.maximum(z, lo, out=z)
        return np.exp(z, out=z)
    return z.clamp_min_(lo).exp_()


def as_numpy(t: torch.Tensor) -> np.ndarray:
    """A CPU tensor's storage as a numpy array (no copy; inference tensors included)."""
    return t.detach().numpy()
