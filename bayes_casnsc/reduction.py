r"""Merging the candidates of a prediction set that cannot be told apart.

A set of weighted Gaussian candidates often holds near duplicates: "keep going" and a motion
pattern that reverts to keeping on, or two next atoms of one route. As a density they form a
scale mixture; as *hypotheses* they split one outcome's probability between them, so that no
single one carries it (the evaluation's correct candidate is the closest of them only). This
module reduces such a set greedily, in the manner of Salmond's joining and Runnalls'
mixture reduction [1]_, [2]_.

Conventions: candidate ``j`` has the path :math:`\mu_{jh}` (metres) and the isotropic
per-axis std :math:`\sigma_{jh}` at steps ``h = 1..H``, and the weight :math:`w_j`.

**Indistinguishable.** Two candidates are indistinguishable at level :math:`\alpha` when, at
every step, the difference of their positions is within the two-sided :math:`\chi^2_2`
region of two independent Gaussians,

.. math::

    \lVert \mu_{ih} - \mu_{lh} \rVert^2 \le q_\alpha\,(\sigma_{ih}^2 + \sigma_{lh}^2)
    \quad \forall h, \qquad q_\alpha = F^{-1}_{\chi^2_2}(\alpha)

(:func:`duplicate_radius` is :math:`\sqrt{q_\alpha}`, 2.45 at ``alpha = 0.95``): no step
tells them apart at that level.

**Greedy groups.** The candidates are visited by decreasing weight (ties: the earlier slot);
each joins the first group, in the order the groups were opened, whose *leader* (the group's
first, heaviest candidate) it is indistinguishable from, or opens a group. Comparing with the
leader, not with the group's running moments, keeps a chain of small steps from drifting
into one group.

**Moments.** A group ``G`` becomes one candidate with the group's weight, mean and per-axis
variance (the mixture's first two moments, per step),

.. math::

    w_G = \sum_{j \in G} w_j, \qquad
    \mu_{Gh} = \sum_{j \in G} a_j \mu_{jh}, \qquad
    \sigma_{Gh}^2 = \sum_{j \in G} a_j \Bigl(\sigma_{jh}^2
        + \tfrac12 \lVert \mu_{jh} - \mu_{Gh} \rVert^2\Bigr), \quad a_j = w_j / w_G,

and the leader's atom. A group of one is its candidate unchanged.

What it costs is measured (``experiments/README.md``, the ablation's ``merged duplicates``
rows): the weights of the reduced set are better calibrated as hypotheses, while a single
Gaussian per group has lighter tails than the scale mixture it replaces, so the mixture NLL
rises.

References
----------
.. [1] D. J. Salmond, "Mixture reduction algorithms for target tracking in clutter", Proc.
   SPIE 1305, Signal and Data Processing of Small Targets, pp. 434-445, 1990.
.. [2] A. R. Runnalls, "Kullback-Leibler approach to Gaussian mixture reduction", IEEE
   Transactions on Aerospace and Electronic Systems 43(3), pp. 989-999, 2007.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy.stats import chi2

from .exceptions import ParameterError
from .prediction import BatchPrediction, PredictionSet

__all__ = ["duplicate_radius", "duplicate_groups", "merge_duplicates", "DEFAULT_LEVEL"]

#: The level of :func:`duplicate_radius` when none is given.
DEFAULT_LEVEL = 0.95


def duplicate_radius(level: float = DEFAULT_LEVEL) -> float:
    r""":math:`\sqrt{q_\alpha}`, the 2-D :math:`\chi^2` radius at ``level`` (module docstring)."""
    if isinstance(level, (bool, np.bool_)) or not isinstance(level, (int, float, np.floating)) \
            or not 0.0 < float(level) < 1.0:
        raise ParameterError(f"the duplicate level must be a number in (0, 1), got {level!r}")
    return math.sqrt(float(chi2.ppf(float(level), df=2)))


def duplicate_groups(paths: torch.Tensor, std: torch.Tensor, weights: torch.Tensor,
                     mask: torch.Tensor, level: float = DEFAULT_LEVEL) -> torch.Tensor:
    """The group of every candidate under the greedy rule of the module docstring.

    Parameters
    ----------
    paths : (P, J, H, 2); std : (P, J, H); weights : (P, J); mask : (P, J) bool
    level : float in (0, 1)

    Returns
    -------
    (P, J) long tensor: the group of each candidate, numbered ``0, 1, ...`` per pedestrian in
    the order the groups were opened (group 0 holds the heaviest candidate); ``-1`` where
    ``mask`` is False.
    """
    r2 = duplicate_radius(level) ** 2
    P, J = weights.shape
    dev = weights.device
    order = torch.argsort(weights.masked_fill(~mask, -math.inf), dim=1, descending=True,
                          stable=True)  # (P, J) slots by decreasing weight
    ps = paths.gather(1, order[..., None, None].expand_as(paths))  # (P, J, H, 2)
    var = std.gather(1, order[..., None].expand_as(std)) ** 2  # (P, J, H)
    ms = mask.gather(1, order)  # (P, J)
    group = torch.full((P, J), -1, dtype=torch.long, device=dev)  # by sorted position
    leader = torch.zeros(P, J, dtype=torch.bool, device=dev)
    n_groups = torch.zeros(P, dtype=torch.long, device=dev)
    rows = torch.arange(P, device=dev)
    for i in range(J):
        if i:
            d2 = ((ps[:, i:i + 1] - ps[:, :i]) ** 2).sum(-1)  # (P, i, H)
            close = (d2 <= r2 * (var[:, i:i + 1] + var[:, :i])).all(-1) & leader[:, :i]
            joins = close.any(1)  # (P,)
            first = close.to(torch.int8).argmax(1)  # (P,) the earliest such leader
            joined = group[rows, first]
        else:
            joins = torch.zeros(P, dtype=torch.bool, device=dev)
            joined = torch.zeros(P, dtype=torch.long, device=dev)
        opens = ms[:, i] & ~joins
        group[:, i] = torch.where(opens, n_groups, torch.where(ms[:, i] & joins, joined, -1))
        leader[:, i] = opens
        n_groups = n_groups + opens.long()
    out = torch.full((P, J), -1, dtype=torch.long, device=dev)
    return out.scatter(1, order, group)  # back to the slots


def _merged_batch(pred: BatchPrediction, level: float) -> BatchPrediction:
    P, J, H, _ = pred.paths.shape
    kw = dict(dtype=pred.paths.dtype, device=pred.paths.device)
    if J == 0:
        return pred
    mask = pred.mask & (pred.weights > 0)
    group = duplicate_groups(pred.paths, pred.std, pred.weights, mask, level)  # (P, J)
    G = int(group.max()) + 1 if bool(mask.any()) else 1
    g = group.clamp(min=0)  # padding is added with weight 0 below
    w = torch.where(mask, pred.weights, torch.zeros_like(pred.weights))  # (P, J)
    wg = torch.zeros(P, G, **kw).scatter_add(1, g, w)  # (P, G)
    a = w / wg.gather(1, g).clamp(min=torch.finfo(pred.weights.dtype).tiny)  # (P, J)
    mu = torch.zeros(P, G, H, 2, **kw).scatter_add(
        1, g[..., None, None].expand(P, J, H, 2), a[..., None, None] * pred.paths)
    dev2 = ((pred.paths - mu.gather(1, g[..., None, None].expand(P, J, H, 2))) ** 2).sum(-1)
    var = torch.zeros(P, G, H, **kw).scatter_add(
        1, g[..., None].expand(P, J, H), a[..., None] * (pred.std ** 2 + 0.5 * dev2))
    gmask = wg > 0  # (P, G)
    # the leader (heaviest member) of each group gives its atom
    order = torch.argsort(w.masked_fill(~mask, -math.inf), dim=1, descending=True, stable=True)
    first = torch.full((P, G), J, dtype=torch.long, device=pred.paths.device)
    pos = torch.empty_like(order).scatter_(1, order, torch.arange(J, device=order.device)
                                           .expand(P, J).contiguous())  # rank of each slot
    first = first.scatter_reduce(1, g, torch.where(mask, pos, J), reduce="amin")
    lead_slot = order.gather(1, first.clamp(max=J - 1))  # (P, G)
    atoms = torch.where(gmask, pred.atoms.gather(1, lead_slot), torch.full_like(lead_slot, -1))
    weights = wg / wg.sum(1, keepdim=True).clamp(min=torch.finfo(wg.dtype).tiny)
    lp = torch.where(gmask, torch.log(weights.clamp(min=torch.finfo(wg.dtype).tiny)),
                     torch.full_like(weights, -math.inf))
    std = torch.where(gmask[..., None], var.clamp(min=0).sqrt(), torch.zeros_like(var))
    return BatchPrediction(
        paths=mu, std=std, weights=weights, mask=gmask, atoms=atoms,
        log_likelihoods=torch.zeros(P, G, **kw), log_prior=lp, source_atom=pred.source_atom,
        source_log_likelihoods=pred.source_log_likelihoods, p0=pred.p0, t_now=pred.t_now,
        t=pred.t, timing=pred.timing, novelty=pred.novelty, support=pred.support,
        novel=pred.novel, pace_change=pred.pace_change)


def merge_duplicates(pred: BatchPrediction | PredictionSet, level: float = DEFAULT_LEVEL
                     ) -> BatchPrediction | PredictionSet:
    """``pred`` with its indistinguishable candidates merged (module docstring).

    Parameters
    ----------
    pred : BatchPrediction ``(P, J)`` or PredictionSet ``(J,)``
    level : float in (0, 1), the level of the indistinguishability test

    Returns
    -------
    The same type with ``G <= J`` candidates per pedestrian (padded to the largest ``G`` in
    a batch), in the order the groups were opened (by decreasing weight of their leaders). A batch's merged candidates
    have ``log_likelihoods = 0`` and ``log_prior = log weight``, so that ``weights =
    softmax(beta ll + log prior)`` still holds for any ``beta``; a set's
    ``log_likelihoods`` are dropped (None).
    """
    duplicate_radius(level)  # checks the level
    if isinstance(pred, BatchPrediction):
        return _merged_batch(pred, level)
    if not isinstance(pred, PredictionSet):
        raise ParameterError("merge_duplicates takes a BatchPrediction or a PredictionSet, "
                             f"got {type(pred).__name__}")
    t = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float64))[None]  # noqa: E731
    J = len(pred.weights)
    batch = BatchPrediction(
        paths=t(pred.paths), std=t(pred.std), weights=t(pred.weights),
        mask=torch.ones(1, J, dtype=torch.bool), atoms=torch.as_tensor(pred.atoms)[None].long(),
        log_likelihoods=torch.zeros(1, J, dtype=torch.float64),
        log_prior=torch.log(t(pred.weights)), source_atom=torch.tensor([pred.source_atom]),
        source_log_likelihoods=torch.zeros(1, 1, dtype=torch.float64), p0=t(pred.p0),
        t_now=torch.tensor([pred.t_now], dtype=torch.float64), t=t(pred.t)[0])
    m = _merged_batch(batch, level)
    keep = m.mask[0].numpy()
    w = m.weights[0].numpy()[keep]
    return PredictionSet(
        paths=m.paths[0].numpy()[keep], std=m.std[0].numpy()[keep], weights=w / w.sum(),
        atoms=m.atoms[0].numpy()[keep], t=pred.t, t_now=pred.t_now, p0=pred.p0,
        method=pred.method, source_atom=pred.source_atom,
        source_posterior=pred.source_posterior, log_likelihoods=None, novelty=pred.novelty,
        support=pred.support, novel=pred.novel, info=dict(pred.info))
