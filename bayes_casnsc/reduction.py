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
every step, the difference of their positions lies within the level-:math:`\alpha` region of
the difference of two independent isotropic Gaussians (its squared norm over the summed
per-axis variances is :math:`\chi^2_2`; :math:`q_\alpha` its upper quantile),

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

and the leader's atom. A group of one is its candidate unchanged; so is a candidate of weight
0 (its group's members, if any, count equally). Padding (``mask`` False) is left out.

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

import dataclasses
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
    paths : (P, J, H, 2) tensor
        Candidate positions (metres).
    std : (P, J, H) tensor
        Isotropic per-axis positional std (metres).
    weights : (P, J) tensor
        The visiting order (decreasing; ties: the earlier slot).
    mask : (P, J) bool tensor
        Real candidates; the others get no group.
    level : float in (0, 1)

    Returns
    -------
    (P, J) long tensor: the group of each candidate, numbered ``0, 1, ...`` per pedestrian in
    the order the groups were opened (group 0 holds the heaviest candidate); ``-1`` where
    ``mask`` is False.
    """
    mask = mask.bool()
    paths = torch.where(mask[..., None, None], paths, torch.zeros_like(paths))
    std = torch.where(mask[..., None], std, torch.zeros_like(std))
    return _grouping(paths, std, weights, mask, level)[0]


def _grouping(paths: torch.Tensor, std: torch.Tensor, weights: torch.Tensor,
              mask: torch.Tensor, level: float) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`duplicate_groups` of inputs that are finite where ``mask`` is False, with each
    group's leader: ``(group, leader)``, ``(P, J)`` long and bool in slot order."""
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
    # back to the slots
    return (torch.full_like(group, -1).scatter(1, order, group),
            torch.zeros_like(leader).scatter(1, order, leader))


def _merged_batch(pred: BatchPrediction, level: float) -> BatchPrediction:
    P, J, H, _ = pred.paths.shape
    dtype, dev = pred.paths.dtype, pred.paths.device
    kw = dict(dtype=dtype, device=dev)
    if J == 0:
        return pred
    mask = pred.mask
    paths = torch.where(mask[..., None, None], pred.paths, torch.zeros_like(pred.paths))
    std = torch.where(mask[..., None], pred.std.to(dtype), torch.zeros(P, J, H, **kw))
    w = torch.where(mask, pred.weights.to(dtype), torch.zeros(P, J, **kw))  # (P, J)
    group, leader = _grouping(paths, std, w, mask, level)  # (P, J), -1 padding
    G = max(int(group.max()) + 1, 1)
    g = torch.where(group >= 0, group, G)  # padding into a column G dropped below
    wg = torch.zeros(P, G + 1, **kw).scatter_add(1, g, w)  # (P, G + 1)
    n = torch.zeros(P, G + 1, **kw).scatter_add(1, g, mask.to(dtype))  # members
    wg_j, n_j = wg.gather(1, g), n.gather(1, g)  # (P, J)
    a = torch.where(wg_j > 0, w / torch.where(wg_j > 0, wg_j, 1.0),
                    mask.to(dtype) / n_j.clamp(min=1.0))  # (P, J) share in its group
    gj = g[..., None, None].expand(P, J, H, 2)
    mu = torch.zeros(P, G + 1, H, 2, **kw).scatter_add(1, gj, a[..., None, None] * paths)
    dev2 = ((paths - mu.gather(1, gj)) ** 2).sum(-1)  # (P, J, H)
    var = torch.zeros(P, G + 1, H, **kw).scatter_add(
        1, g[..., None].expand(P, J, H), a[..., None] * (std ** 2 + 0.5 * dev2))
    mu, var, wg, n = mu[:, :G], var[:, :G], wg[:, :G], n[:, :G]
    gmask = n > 0  # (P, G)
    # the leader (first visited, heaviest member) of each group gives its atom
    slots = torch.arange(J, device=dev).expand(P, J)
    lead_slot = torch.zeros(P, G + 1, dtype=torch.long, device=dev).scatter(
        1, torch.where(leader, g, G), slots)[:, :G]  # (P, G); the others into column G
    atoms = torch.where(gmask, pred.atoms.gather(1, lead_slot), torch.full_like(lead_slot, -1))
    total = wg.sum(1, keepdim=True)
    weights = wg / torch.where(total > 0, total, 1.0)
    lp = torch.where(gmask & (weights > 0), torch.log(weights.clamp(min=torch.finfo(dtype).tiny)),
                     torch.full_like(weights, -math.inf))
    std_g = torch.where(gmask[..., None], var.clamp(min=0).sqrt(), torch.zeros_like(var))
    return BatchPrediction(
        paths=mu, std=std_g, weights=weights, mask=gmask, atoms=atoms,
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
    a batch), in the order the groups were opened (by decreasing weight of their leaders).
    A merged candidate is no single pattern's: as the behaviours' candidates
    (:func:`~bayes_casnsc.casnsc.batch.with_behaviours`) it has ``log_likelihoods = 0``, and
    ``log_prior = log weight``, so that ``weights = softmax(beta ll + log prior)`` still holds
    for any ``beta``.
    """
    duplicate_radius(level)  # checks the level
    if isinstance(pred, BatchPrediction):
        return _merged_batch(pred, level)
    if not isinstance(pred, PredictionSet):
        raise ParameterError("merge_duplicates takes a BatchPrediction or a PredictionSet, "
                             f"got {type(pred).__name__}")
    # copies: a set's arrays may be read-only, which torch cannot wrap
    t = lambda x: torch.tensor(np.asarray(x, dtype=np.float64))[None]  # noqa: E731
    J = len(pred.weights)
    batch = BatchPrediction(
        paths=t(pred.paths), std=t(pred.std), weights=t(pred.weights),
        mask=torch.ones(1, J, dtype=torch.bool), atoms=torch.tensor(np.asarray(pred.atoms))[None].long(),
        log_likelihoods=torch.zeros(1, J, dtype=torch.float64),
        log_prior=torch.log(t(pred.weights)), source_atom=torch.tensor([pred.source_atom]),
        source_log_likelihoods=torch.zeros(1, 1, dtype=torch.float64), p0=t(pred.p0),
        t_now=torch.tensor([pred.t_now], dtype=torch.float64), t=t(pred.t)[0])
    m = _merged_batch(batch, level)
    keep = m.mask[0].numpy()
    w = m.weights[0].numpy()[keep]
    return dataclasses.replace(
        pred, paths=m.paths[0].numpy()[keep], std=m.std[0].numpy()[keep], weights=w / w.sum(),
        atoms=m.atoms[0].numpy()[keep], log_likelihoods=np.zeros(len(w)), info=dict(pred.info))
