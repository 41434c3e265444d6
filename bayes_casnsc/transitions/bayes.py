r"""Bayesian transition model: context-dependent next-atom probabilities in Pyro.

DESIGN section 8. ASNSC/CASNSC weight the candidates ``j`` of a source atom ``k`` by the
transition counts ``T[k, j]`` (``ends[k]`` for "stay on ``k``"). Here the next atom is a
categorical whose logits depend on context features ``phi(c)`` at the transition (the signal
states of the nearest corner's crosswalks, the distances to its curbs).

Data
----
:func:`transition_dataset` turns a segmentation into rows ``(k_n, j_n, phi_n)``,
``n = 1..N``: one row per transition between consecutive runs of a track (``phi`` at the
last sample of the source run, or ``lead_s`` seconds earlier) and one "stay" row
``j_n = k_n`` per track, on its last atom (``phi`` at its last sample). A pair ``(k, j)``
repeated within one track is counted once (its first occurrence), as the segmentation's ``T``
counts trajectories, so the row counts equal ``T[k, j]`` (``k != j``) and ``ends[k]`` exactly.

Model
-----
For a source atom ``k`` with support ``S_k = (j_1, ..., j_{J_k})`` (the predictor's
candidates, including ``k`` itself for "stay"), ``n_kj`` the number of rows ``k -> j`` and
``H_k`` a ``(J_k, J_k - 1)`` orthonormal basis of the vectors summing to zero:

.. math::

    \zeta_k &\sim N(0, I_{J_k - 1}), &\qquad
        b_{k\cdot} &= \log(n_{k\cdot} + a) + \sigma_b H_k \zeta_k \\
    \tau_f &\sim \mathrm{HalfNormal}(\tau),\ f = 1..p
        &\qquad &(\text{pooling off: } \tau_f = \tau) \\
    z_{k\cdot f} &\sim N(0, I_{J_k - 1}), &\qquad w_{k\cdot f} &= \tau_f H_k z_{k\cdot f} \\
    \eta_{kj}(c) &= b_{kj} + w_{kj} \cdot \phi(c), &\qquad j &\in S_k \\
    j_n \mid k_n, c_n &\sim \mathrm{Categorical}\big(\mathrm{softmax}_{j \in S_{k_n}}
        \eta_{k_n j}(c_n)\big)

This is the model ``b_kj ~ N(log(n_kj + a), sigma_b)``, ``w_kj ~ N(0, tau_f)`` independently,
with the one direction per source (and per feature) that the softmax ignores, adding the same
constant to all of a source's logits, integrated out: the priors are isotropic, so that
direction is a priori independent of the others and the likelihood does not see it. It leaves
the predictive unchanged, removes the unidentified ridge (NUTS got faster, the mean-field
ELBO better: 721 -> 710 on the data below), and makes ``w_k.f`` sum to zero over ``j``: a
weight reads "log-odds against the average candidate of this source".

``a`` is the smoothing pseudo-count (``pseudo_count``) and ``sigma_b`` the scale of the bias
around the log smoothed counts, so that ``w = 0`` and ``sigma_b -> 0`` give back the smoothed
count model ``p(j | k) = (n_kj + a) / sum_j' (n_kj' + a)`` (:meth:`log_count_proba`). The
prior location uses the data (an empirical-Bayes centring, DESIGN sec. 8); at ``w = 0`` it is
the likelihood's own maximum, so it tightens ``b`` rather than moving it.

Pooling (``pooling=True``, the default): one scale ``tau_f`` per feature, shared by all
pairs ``(k, j)``. Few transitions inform each weight (default synthetic data: median 30 rows
per source, 4 per pair, 45 % of the pairs seen at most 3 times), too few to learn a scale per
pair or per source. A per-feature scale lets the well-observed sources decide how large the
effect of each feature is and shrinks the rest accordingly (ARD-like partial pooling): with
the signal features it learns ``tau ~ 0.9`` for the first crosswalk and ``0.55`` for the
second (NUTS), which mostly duplicates the first as the phases are complementary. Everything
is non-centred (``w = tau H z``, ``b = mu + sigma_b H zeta``) against the funnel of the
hierarchical scale. Sources with a single candidate contribute nothing and have no parameters.

Vectorised: the ``M = sum_{k: J_k >= 2} J_k`` support pairs are flattened, gathered into a
padded ``(K_s, J_max)`` logit table (``-inf`` off the support) and one plate runs over the
``N`` rows; ``D = M - K_s`` latent contrasts per feature.

Inference
---------
``inference="svi"`` (the default): ``Trace_ELBO`` with ``ClippedAdam`` and
:class:`~pyro.infer.autoguide.AutoNormal` (``guide="normal"``, mean field),
``"lowrank"`` (:class:`~pyro.infer.autoguide.AutoLowRankMultivariateNormal`) or ``"mvn"``
(:class:`~pyro.infer.autoguide.AutoMultivariateNormal`); then ``num_samples`` draws from
the guide. ``inference="nuts"``: :class:`~pyro.infer.NUTS`, one chain of ``nuts_warmup`` +
``nuts_samples`` (``diagnostics_`` holds ESS, split R-hat and divergences).

Measurement (``python experiments/transition_posterior.py --measure``, written to
``experiments/figures/transition_inference.md``): default synthetic data
(``make_dataset(seed=0)``, 218 tracks, ``CASNSC(feature_set="casnsc3")`` dictionary,
``K = 24``), features ``("signals",)``: ``N = 697`` rows, 23 sources with 2-7 candidates,
``M = 98`` pairs, 227 latent dimensions; one CPU thread shared with other jobs:

===========================  ========  ==================================================
inference                    fit (s)   convergence / mixing
===========================  ========  ==================================================
SVI AutoNormal, 1000 steps,  4.2-5.4   ELBO loss 709.6 (last 100 steps) vs 709.9 around
lr 0.03 (default)                      step 500: converged by ~500 steps
SVI AutoNormal, 2000 steps   8.3       712.1 (no gain)
SVI low rank, 2000, lr 0.01  9.6       711.4; ``mvn`` 12.8 s, 768.5 (slow to optimise)
NUTS 300 + 400, per chain    33-34     0 divergences, step size 0.25; two chains: bulk ESS
                                       min / median 363 / 804 (w), 257 (tau_f); split R-hat
                                       max 1.014
===========================  ========  ==================================================

Agreement of the default SVI with NUTS (two chains pooled): posterior predictive means
differ by 0.019 on average and 0.12 at most (over all sources and the signal combinations in
the data); posterior means of ``w`` by at most 0.43. Mean field under-disperses, as usual for
hierarchical models: the posterior sd of ``w`` is 1.5x smaller than under NUTS (median ratio)
and ``tau_f`` is shrunk (medians 0.73, 0.31 vs 0.92, 0.56); the richer guides do not fix it
(sd ratio 1.42-1.47). SVI is the default: 7x faster than one NUTS chain, well under the 60 s
budget, with the same predictive to ~0.02, which is what the predictor uses as mixture weights.
Use NUTS (~35 s here) for reference posteriors and intervals; the weights' calibration is
measured, not assumed (DESIGN sec. 9).

On held-out tracks (5-fold CV by track, ``transition_posterior.md``) the signal context
improves the mean log predictive of the next atom from -1.109 (smoothed counts) to -0.994
(Brier 0.553 -> 0.481), the same (-0.995) when the signals are read 2.5 s before the
transition, as at prediction time.

Determinism: each fit seeds Pyro (``pyro.set_rng_seed(seed)``) inside a forked RNG state, so
the caller's torch, numpy and ``random`` streams are restored afterwards, and runs in its own
Pyro parameter-store scope (the global store is untouched and fits never share parameters).
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyro
import pyro.distributions as dist
import torch
from pyro.infer import MCMC, NUTS, SVI, Predictive, Trace_ELBO
from pyro.infer.autoguide import AutoLowRankMultivariateNormal, AutoMultivariateNormal, AutoNormal
from pyro.infer.autoguide.initialization import init_to_median
from pyro.optim import ClippedAdam

from ..features import corner_signal_levels, curb_distance_features
from ..exceptions import NotFittedError
from ..scene.scene import Scene
from ..dictionary.segmentation import runs

__all__ = [
    "CONTEXT_FEATURES", "TransitionData", "transition_context", "transition_dataset",
    "support_from_counts", "support_from_data", "TransitionModelConfig",
    "BayesianTransitionModel", "plot_context_effect",
]

_DTYPE = torch.float64

#: Named context feature groups and the names of their columns.
CONTEXT_FEATURES: dict[str, tuple[str, ...]] = {
    "signals": ("sig_l", "sig_r"),
    "curbs": ("curb_l", "curb_r"),
}


# ---------------------------------------------------------------------------- context
def _features_tuple(features: Any) -> tuple[str, ...]:
    if isinstance(features, str):
        features = (features,)
    try:
        feats = tuple(features)
    except TypeError:
        raise TypeError(f"features must be a name or a sequence of names, got {features!r}") from None
    if not feats:
        raise ValueError("features must name at least one context feature group")
    for f in feats:
        if f not in CONTEXT_FEATURES:
            raise ValueError(f"unknown context feature {f!r}; available: {sorted(CONTEXT_FEATURES)}")
    if len(set(feats)) != len(feats):
        raise ValueError(f"context features repeated: {feats}")
    return feats


def context_feature_names(features: Any = ("signals",)) -> tuple[str, ...]:
    """Column names of :func:`transition_context` for ``features``."""
    return tuple(n for f in _features_tuple(features) for n in CONTEXT_FEATURES[f])


def transition_context(xy: np.ndarray, t: np.ndarray, scene: Scene,
                       features: Any = ("signals",), curb_scale: float = 5.0,
                       curb_clip: float = 2.0) -> tuple[np.ndarray, tuple[str, ...]]:
    """Context features ``phi(c)`` of transitions at positions ``xy`` and times ``t``.

    Parameters
    ----------
    xy : (n, 2) array, positions in the scene frame (metres)
    t : (n,) array, signal-query times (seconds); a scalar is broadcast
    scene : Scene, with corners (and signals for ``"signals"``)
    features : sequence of str, groups in order:

        ``"signals"``
            ``(sig_l, sig_r)``: the green levels ``g`` of the nearest corner's two crosswalks
            (corner-relative order, :func:`~bayes_casnsc.features.corner_signal_levels`) as
            ``2 g - 1``: ``-1`` red, ``0`` yellow or unknown, ``+1`` green;
        ``"curbs"``
            ``(curb_l, curb_r)``: the signed distances ``(c_l, c_r)`` to the nearest corner's
            curb lines divided by ``curb_scale`` and clipped to ``[-curb_clip, curb_clip]``.
    curb_scale : float, metres per unit of the curb features
    curb_clip : float

    Returns
    -------
    phi : (n, p) float array
    names : tuple of p str
    """
    feats = _features_tuple(features)
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a Scene, got {type(scene).__name__}")
    if not scene.map.corners:
        raise ValueError(f"transition context needs a scene map with corners; scene "
                         f"{scene.scene_id!r} has none")
    if not (curb_scale > 0 and curb_clip > 0):
        raise ValueError(f"curb_scale and curb_clip must be > 0, got {curb_scale}, {curb_clip}")
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    t = np.broadcast_to(np.asarray(t, dtype=np.float64), (xy.shape[0],))
    if not (np.all(np.isfinite(xy)) and np.all(np.isfinite(t))):
        raise ValueError("xy and t must be finite")
    ci = scene.map.nearest_corner(xy) if xy.shape[0] else np.zeros(0, dtype=np.int64)
    cols = []
    for f in feats:
        if f == "signals":
            cols.append(2.0 * corner_signal_levels(scene, ci, t) - 1.0)
        else:  # "curbs"
            c = curb_distance_features(xy, scene) if xy.shape[0] else np.zeros((0, 2))
            cols.append(np.clip(c / curb_scale, -curb_clip, curb_clip))
    return np.concatenate(cols, axis=1), context_feature_names(feats)


# ---------------------------------------------------------------------------- data
@dataclass(frozen=True, eq=False)
class TransitionData:
    """Observed transitions with their context.

    Attributes
    ----------
    source : (N,) int array, source atom ``k_n``
    target : (N,) int array, next atom ``j_n`` (``== k_n`` for "stay": the track ended)
    phi : (N, p) float array, context features at the transition
    feature_names : tuple of p str
    track : (N,) int array, index of the track the row comes from (``-1`` when unknown)
    """

    source: np.ndarray
    target: np.ndarray
    phi: np.ndarray
    feature_names: tuple[str, ...]
    track: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        src = np.asarray(self.source)
        tgt = np.asarray(self.target)
        phi = np.asarray(self.phi, dtype=np.float64)
        for name, a in (("source", src), ("target", tgt)):
            if a.ndim != 1:
                raise ValueError(f"{name} must have shape (N,), got {a.shape}")
            if a.size and not np.issubdtype(a.dtype, np.integer):
                raise ValueError(f"{name} must hold integer atom indices, got dtype {a.dtype}")
            if a.size and a.min() < 0:
                raise ValueError(f"{name} holds a negative atom index: {int(a.min())}")
        n = src.shape[0]
        if tgt.shape != (n,):
            raise ValueError(f"target must have shape ({n},), got {tgt.shape}")
        names = tuple(str(x) for x in self.feature_names)
        if phi.ndim != 2 or phi.shape != (n, len(names)):
            raise ValueError(f"phi must have shape ({n}, {len(names)}), got {phi.shape}")
        if not np.all(np.isfinite(phi)):
            bad = np.argwhere(~np.isfinite(phi))[0]
            raise ValueError(f"phi has a non-finite value {phi[tuple(bad)]} at row {bad[0]}")
        trk = np.full(n, -1, dtype=np.int64) if self.track is None else np.asarray(self.track)
        if trk.shape != (n,):
            raise ValueError(f"track must have shape ({n},), got {trk.shape}")
        object.__setattr__(self, "source", src.astype(np.int64))
        object.__setattr__(self, "target", tgt.astype(np.int64))
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "feature_names", names)
        object.__setattr__(self, "track", trk.astype(np.int64))

    def __len__(self) -> int:
        return int(self.source.shape[0])

    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    def counts(self, n_atoms: int) -> tuple[np.ndarray, np.ndarray]:
        """Row counts as the segmentation's ``(transitions (K, K) off-diagonal, ends (K,))``.

        The diagonal of the returned matrix is zero (the segmentation's diagonal counts the
        tracks that use an atom, which this data does not record).
        """
        T = np.zeros((n_atoms, n_atoms), dtype=np.int64)
        stay = self.source == self.target
        np.add.at(T, (self.source[~stay], self.target[~stay]), 1)
        ends = np.bincount(self.source[stay], minlength=n_atoms).astype(np.int64)
        return T, ends


def transition_dataset(tracks: Sequence[Any], labels: Sequence[np.ndarray], scene: Scene,
                       features: Any = ("signals",), lead_s: float = 0.0,
                       **context_kw: Any) -> TransitionData:
    """Rows ``(source, target, phi)`` of the transitions of a segmentation.

    Parameters
    ----------
    tracks : sequence of n Track (the resampled tracks that were segmented)
    labels : sequence of n (T_i,) int arrays, per-sample atom labels (``model.labels_`` or
        ``segmentation.labels``)
    scene : Scene
    features : context feature groups, see :func:`transition_context`
    lead_s : float, >= 0; read the context ``lead_s`` seconds before the end of the source
        run (at the run's last sample with ``t <= t_end - lead_s``, or its first sample when
        the run is shorter), e.g. the lead time between a prediction and the transition;
        ``0`` (default) reads it at the run's last sample
    **context_kw : passed to :func:`transition_context` (``curb_scale``, ``curb_clip``)

    Returns
    -------
    TransitionData
        One row per distinct pair of consecutive runs ``(k, j)`` of each track (its first
        occurrence; ``phi`` at the last sample of the ``k`` run) and one stay row ``(k, k)``
        for the last run of each track (``phi`` at the track's last sample). Its
        :meth:`TransitionData.counts` equal the segmentation's off-diagonal ``transitions``
        and ``ends``.
    """
    names = context_feature_names(features)
    if isinstance(lead_s, bool) or not isinstance(lead_s, (int, float)) or not (
            math.isfinite(lead_s) and lead_s >= 0):
        raise ValueError(f"lead_s must be a finite number >= 0, got {lead_s!r}")
    if len(tracks) != len(labels):
        raise ValueError(f"{len(tracks)} tracks but {len(labels)} label arrays")
    src, tgt, trk, at = [], [], [], []
    xy_all, t_all = [], []
    offset = 0
    for i, (tr, lab) in enumerate(zip(tracks, labels)):
        lab = np.asarray(lab)
        if lab.shape != (len(tr),):
            raise ValueError(f"track {i} has {len(tr)} samples but labels of shape {lab.shape}")
        rs = runs(lab)

        def sample(start, stop, tr=tr, offset=offset):
            t_end = tr.t[stop - 1] - lead_s + 1e-9  # tolerate rounding of uniform times
            s = start + int(np.searchsorted(tr.t[start:stop], t_end, side="right")) - 1
            return offset + max(s, start)

        seen = set()
        for (a, start, stop), (b, _, _) in zip(rs[:-1], rs[1:]):
            if (a, b) in seen:
                continue
            seen.add((a, b))
            src.append(a)
            tgt.append(b)
            trk.append(i)
            at.append(sample(start, stop))
        if rs:
            last, start, stop = rs[-1]
            src.append(last)
            tgt.append(last)
            trk.append(i)
            at.append(sample(start, stop))
        xy_all.append(np.asarray(tr.xy))
        t_all.append(np.asarray(tr.t))
        offset += len(tr)
    if src:
        at = np.array(at)
        phi, names = transition_context(np.concatenate(xy_all)[at], np.concatenate(t_all)[at],
                                        scene, features, **context_kw)
    else:
        phi = np.zeros((0, len(names)))
    return TransitionData(source=np.array(src, dtype=np.int64), target=np.array(tgt, dtype=np.int64),
                          phi=phi, feature_names=names, track=np.array(trk, dtype=np.int64))


def support_from_counts(transitions: np.ndarray, ends: np.ndarray) -> dict[int, list[int]]:
    """The predictor's candidate rule from counts: ``{k: [j != k with T[k, j] > 0] (+ [k])}``.

    ``k`` (stay) is included when ``ends[k] > 0`` or there is no other candidate. (The
    predictor also drops pairs without a GP pattern; pass ``{k: model.candidates(k)}`` to use
    its exact candidate sets.)
    """
    T = np.asarray(transitions)
    ends = np.asarray(ends)
    if T.ndim != 2 or T.shape[0] != T.shape[1] or ends.shape != (T.shape[0],):
        raise ValueError(f"transitions must be (K, K) and ends (K,), got {T.shape}, {ends.shape}")
    out = {}
    for k in range(T.shape[0]):
        js = [int(j) for j in np.flatnonzero(T[k] > 0) if j != k]
        if ends[k] > 0 or not js:
            js.append(k)
        out[k] = js
    return out


def support_from_data(data: TransitionData) -> dict[int, list[int]]:
    """``{k: sorted observed targets of k}`` for every source in ``data``."""
    return {int(k): sorted(int(j) for j in np.unique(data.target[data.source == k]))
            for k in np.unique(data.source)}


# ---------------------------------------------------------------------------- config
@dataclass(frozen=True)
class TransitionModelConfig:
    """Configuration of :class:`BayesianTransitionModel`.

    Attributes
    ----------
    inference : ``"svi"`` or ``"nuts"``
    sigma_b : float, prior scale of ``b_kj`` around ``log(n_kj + a)``
    tau : float, prior scale of ``w`` (the HalfNormal scale of ``tau_f`` with pooling)
    pooling : bool, share a hierarchical scale ``tau_f`` per feature across all pairs
    pseudo_count : float, ``a`` (> 0)
    guide : SVI guide: ``"normal"`` (AutoNormal, mean field, the default), ``"lowrank"``
        (AutoLowRankMultivariateNormal) or ``"mvn"`` (AutoMultivariateNormal)
    svi_steps, svi_lr : int, float, ClippedAdam steps and learning rate
    num_samples : int, posterior draws kept after SVI
    nuts_warmup, nuts_samples : int
    seed : int
    """

    inference: str = "svi"
    sigma_b: float = 1.0
    tau: float = 1.0
    pooling: bool = True
    pseudo_count: float = 0.5
    guide: str = "normal"
    svi_steps: int = 1000
    svi_lr: float = 0.03
    num_samples: int = 500
    nuts_warmup: int = 300
    nuts_samples: int = 400
    seed: int = 0

    def __post_init__(self) -> None:
        if self.inference not in ("svi", "nuts"):
            raise ValueError(f"inference must be 'svi' or 'nuts', got {self.inference!r}")
        if self.guide not in ("normal", "lowrank", "mvn"):
            raise ValueError(f"guide must be 'normal', 'lowrank' or 'mvn', got {self.guide!r}")
        for name in ("sigma_b", "tau", "pseudo_count", "svi_lr"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        for name in ("svi_steps", "num_samples", "nuts_samples", "seed"):
            v = getattr(self, name)
            lo = 0 if name == "seed" else 1
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
        v = self.nuts_warmup
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"nuts_warmup must be an integer >= 0, got {v!r}")
        if not isinstance(self.pooling, bool):
            raise ValueError(f"pooling must be a bool, got {self.pooling!r}")


# ---------------------------------------------------------------------------- model
def _model(rows: torch.Tensor, y: torch.Tensor, phi: torch.Tensor, table: torch.Tensor,
           mask: torch.Tensor, b0: torch.Tensor, H: torch.Tensor, sigma_b: float, tau: float,
           pooling: bool) -> None:
    """Pyro model.

    rows : (N,) long, row of each datum's source in ``table``
    y : (N,) long, position of the target in its source's support
    phi : (N, p)
    table : (K_s, J_max) long, support pair index (``M`` off the support)
    mask : (K_s, J_max) bool, the support
    b0 : (M,), ``log(n_kj + a)``
    H : (M, D), block-diagonal orthonormal contrast bases, ``D = M - K_s``
    """
    D = H.shape[1]
    p = phi.shape[1]
    zeta = pyro.sample("zeta", dist.Normal(torch.zeros(D, dtype=_DTYPE), 1.0).to_event(1))
    if pooling:
        tau_f = pyro.sample("tau_f", dist.HalfNormal(torch.full((p,), tau, dtype=_DTYPE)).to_event(1))
    else:
        tau_f = torch.full((p,), tau, dtype=_DTYPE)
    z = pyro.sample("z", dist.Normal(torch.zeros(D, p, dtype=_DTYPE), 1.0).to_event(2))
    b = b0 + sigma_b * (H @ zeta)  # (M,)
    w = (H @ z) * tau_f  # (M, p)
    with pyro.plate("data", rows.shape[0]):
        logits = _logits(b, w, phi, table[rows], mask[rows])
        pyro.sample("y", dist.Categorical(logits=logits), obs=y)


def _contrast_basis(J: int) -> np.ndarray:
    """Orthonormal basis ``(J, J - 1)`` of the vectors that sum to zero."""
    Q, _ = np.linalg.qr(np.c_[np.ones(J), np.eye(J)[:, :J - 1]])
    return Q[:, 1:] * np.sign(Q[0, 0])


def _logits(b: torch.Tensor, w: torch.Tensor, phi: torch.Tensor, idx: torch.Tensor,
            mask: torch.Tensor) -> torch.Tensor:
    """Masked logits ``(..., n, J)`` for pair indices ``idx (n, J)`` (``M`` = padding).

    b : (..., M), w : (..., M, p), phi : (n, p), mask : (n, J)
    """
    pad_b = torch.cat([b, torch.zeros_like(b[..., :1])], -1)  # (..., M+1)
    pad_w = torch.cat([w, torch.zeros_like(w[..., :1, :])], -2)  # (..., M+1, p)
    eta = pad_b[..., idx] + (pad_w[..., idx, :] * phi[:, None, :]).sum(-1)  # (..., n, J)
    return eta.masked_fill(~mask, -math.inf)


def _rng_states():
    return random.getstate(), np.random.get_state()


class BayesianTransitionModel:
    """Posterior over context-dependent next-atom probabilities (scikit-learn style).

    Parameters
    ----------
    config : TransitionModelConfig, optional

    Attributes (after :meth:`fit`)
    ------------------------------
    support_ : dict k -> tuple of candidate atoms ``S_k`` (output column order)
    feature_names_ : tuple of p str
    counts_ : dict k -> (J_k,) int array, ``n_kj`` over ``S_k``
    b_samples_ : (S, M) tensor, posterior draws of the biases of the flattened pairs
    w_samples_ : (S, M, p) tensor, posterior draws of the context weights (summing to zero
        over each source's candidates)
    tau_samples_ : (S, p) tensor (pooling) or None
    pairs_ : list of M ``(k, j)``, the flattened support pairs of sources with ``J_k >= 2``
    n_rows_ : int, rows used; ``n_dropped_`` rows dropped as outside the support
    losses_ : list of float, the ELBO loss per SVI step (SVI)
    diagnostics_ : dict site -> {"ess_min", "ess_median", "r_hat_max"} (NUTS), plus
        ``"divergences"``
    fit_time_s_ : float
    """

    def __init__(self, config: TransitionModelConfig | None = None):
        self.config = config

    def __repr__(self) -> str:
        return f"BayesianTransitionModel({self._config!r})"

    @property
    def _config(self) -> TransitionModelConfig:
        return TransitionModelConfig() if self.config is None else self.config

    def _check_fitted(self) -> None:
        if not hasattr(self, "b_samples_"):
            raise NotFittedError(f"{type(self).__name__} is not fitted yet; call fit(data, support) first")

    # ------------------------------------------------------------------ fit
    def _prepare(self, data: TransitionData, support: Mapping[int, Sequence[int]] | None,
                 unsupported: str):
        if not isinstance(data, TransitionData):
            raise TypeError(f"data must be a TransitionData, got {type(data).__name__}")
        if data.n_features == 0:
            raise ValueError("data has no context features (p = 0)")
        if unsupported not in ("error", "drop"):
            raise ValueError(f"unsupported must be 'error' or 'drop', got {unsupported!r}")
        if support is None:
            support = support_from_data(data)
        if not isinstance(support, Mapping) or not support:
            raise ValueError("support must be a non-empty dict k -> list of next atoms")
        sup: dict[int, tuple[int, ...]] = {}
        for k, js in support.items():
            if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
                raise ValueError(f"support key must be an atom index >= 0, got {k!r}")
            js = tuple(int(j) for j in js)
            if not js:
                raise ValueError(f"support[{k}] is empty")
            if len(set(js)) != len(js) or min(js) < 0:
                raise ValueError(f"support[{k}] must hold distinct atom indices >= 0, got {js}")
            sup[int(k)] = js
        keep = np.ones(len(data), dtype=bool)
        pos = np.zeros(len(data), dtype=np.int64)
        for n, (k, j) in enumerate(zip(data.source.tolist(), data.target.tolist())):
            if k in sup and j in sup[k]:
                pos[n] = sup[k].index(j)
            elif unsupported == "drop":
                keep[n] = False
            elif k not in sup:
                raise ValueError(f"row {n}: source atom {k} is not in the support "
                                 f"(known sources: {sorted(sup)})")
            else:
                raise ValueError(f"row {n}: transition {k} -> {j} is outside support[{k}] = "
                                 f"{list(sup[k])}; pass unsupported='drop' to ignore such rows")
        counts = {k: np.array([int(np.sum((data.source == k) & (data.target == j) & keep))
                               for j in js], dtype=np.int64) for k, js in sup.items()}
        return sup, keep, pos, counts

    def fit(self, data: TransitionData, support: Mapping[int, Sequence[int]] | None = None,
            unsupported: str = "error") -> BayesianTransitionModel:
        """Infer the posterior of ``b`` and ``w``.

        Parameters
        ----------
        data : TransitionData, ``N`` rows with ``p >= 1`` features
        support : dict k -> sequence of allowed next atoms ``S_k`` (including ``k`` for stay);
            defaults to the observed targets of each source (:func:`support_from_data`)
        unsupported : ``"error"`` (default) or ``"drop"``: what to do with rows whose source
            or target lies outside the support

        Returns
        -------
        self
        """
        cfg = self._config
        if not isinstance(cfg, TransitionModelConfig):
            raise TypeError(f"config must be a TransitionModelConfig, got {type(cfg).__name__}")
        t0 = time.perf_counter()
        sup, keep, pos, counts = self._prepare(data, support, unsupported)
        multi = [k for k in sorted(sup) if len(sup[k]) >= 2]
        pairs = [(k, j) for k in multi for j in sup[k]]
        M = len(pairs)
        p = data.n_features
        J_max = max([len(sup[k]) for k in multi], default=1)
        table = torch.full((max(len(multi), 1), J_max), M, dtype=torch.long)
        mask = torch.zeros(table.shape, dtype=torch.bool)
        flat = {}
        m = 0
        for r, k in enumerate(multi):
            flat[k] = (r, m)
            for c in range(len(sup[k])):
                table[r, c] = m + c
                mask[r, c] = True
            m += len(sup[k])
        b0 = torch.tensor(np.concatenate([np.log(counts[k] + cfg.pseudo_count) for k in multi])
                          if multi else np.zeros(0), dtype=_DTYPE)
        use = keep & np.isin(data.source, multi)
        rows = torch.tensor([flat[k][0] for k in data.source[use].tolist()], dtype=torch.long)
        y = torch.from_numpy(pos[use])
        phi = torch.from_numpy(data.phi[use]).to(_DTYPE)
        H = torch.zeros(M, M - len(multi), dtype=_DTYPE)
        c = 0
        for k in multi:
            J = len(sup[k])
            m0 = flat[k][1]
            H[m0:m0 + J, c:c + J - 1] = torch.from_numpy(_contrast_basis(J))
            c += J - 1
        args = (rows, y, phi, table, mask, b0, H, float(cfg.sigma_b), float(cfg.tau), cfg.pooling)

        self.losses_ = []
        self.diagnostics_ = {}
        py_state, np_state = _rng_states()
        try:
            with torch.random.fork_rng(devices=[]), pyro.get_param_store().scope():
                pyro.set_rng_seed(int(cfg.seed))
                if M == 0:
                    samples = {"zeta": torch.zeros(1, 0, dtype=_DTYPE),
                               "z": torch.zeros(1, 0, p, dtype=_DTYPE)}
                elif cfg.inference == "svi":
                    samples = self._fit_svi(args, cfg)
                else:
                    samples = self._fit_nuts(args, cfg)
        finally:
            random.setstate(py_state)
            np.random.set_state(np_state)
        tau_f = samples.get("tau_f")
        if tau_f is None:
            tau_s = torch.full((samples["z"].shape[0], p), float(cfg.tau), dtype=_DTYPE)
        else:
            tau_s = tau_f.reshape(-1, p).to(_DTYPE)
        S = samples["z"].shape[0]
        D = H.shape[1]
        self.b_samples_ = (b0 + cfg.sigma_b * samples["zeta"].reshape(S, D) @ H.T).detach()
        self.w_samples_ = (torch.einsum("md,sdp->smp", H, samples["z"].reshape(S, D, p))
                           * tau_s[:, None, :]).detach()
        self.tau_samples_ = tau_s.detach() if tau_f is not None else None
        self.support_ = sup
        self.pairs_ = pairs
        self._flat = {k: flat[k][1] for k in multi}
        self.counts_ = counts
        self.feature_names_ = tuple(data.feature_names)
        self.n_rows_ = int(keep.sum())
        self.n_dropped_ = int((~keep).sum())
        self.source_rows_ = {k: int(np.sum((data.source == k) & keep)) for k in sup}
        self.phi_mean_ = {k: (data.phi[(data.source == k) & keep].mean(0)
                              if self.source_rows_[k] else np.zeros(p)) for k in sup}
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    def _fit_svi(self, args, cfg: TransitionModelConfig) -> dict:
        if cfg.guide == "normal":
            guide = AutoNormal(_model, init_loc_fn=init_to_median, init_scale=0.1)
        elif cfg.guide == "lowrank":
            guide = AutoLowRankMultivariateNormal(_model, init_loc_fn=init_to_median,
                                                  init_scale=0.1)
        else:
            guide = AutoMultivariateNormal(_model, init_loc_fn=init_to_median, init_scale=0.1)
        svi = SVI(_model, guide, ClippedAdam({"lr": float(cfg.svi_lr), "clip_norm": 10.0}),
                  Trace_ELBO())
        n_rows = max(int(args[0].shape[0]), 1)
        losses = []
        for _ in range(int(cfg.svi_steps)):
            losses.append(float(svi.step(*args)))
        self.losses_ = losses
        self.loss_per_row_ = float(np.mean(losses[-max(1, len(losses) // 10):])) / n_rows
        with torch.no_grad():
            pred = Predictive(guide, num_samples=int(cfg.num_samples),
                              return_sites=("zeta", "z", "tau_f"))
            out = pred(*args)
        return {k: v.detach() for k, v in out.items()}

    def _fit_nuts(self, args, cfg: TransitionModelConfig) -> dict:
        kernel = NUTS(_model, init_strategy=init_to_median, target_accept_prob=0.8)
        mcmc = MCMC(kernel, num_samples=int(cfg.nuts_samples), warmup_steps=int(cfg.nuts_warmup),
                    num_chains=1, disable_progbar=True)
        mcmc.run(*args)
        samples = {k: v.detach() for k, v in mcmc.get_samples().items()}
        diag = mcmc.diagnostics()
        out = {}
        for site, d in diag.items():
            if not isinstance(d, dict) or "n_eff" not in d:
                continue
            ess = d["n_eff"].reshape(-1)
            rh = d["r_hat"].reshape(-1)
            out[site] = {"ess_min": float(torch.nanquantile(ess, 0.0)),
                         "ess_median": float(torch.nanmedian(ess)),
                         "r_hat_max": float(torch.max(torch.nan_to_num(rh, nan=1.0)))}
        div = diag.get("divergences", {})
        out["divergences"] = int(sum(len(v) for v in div.values())) if isinstance(div, dict) else 0
        out["step_size"] = float(kernel.step_size)
        self.diagnostics_ = out
        self.mcmc_samples_ = {k: v.clone() for k, v in samples.items()}
        return samples

    # ------------------------------------------------------------------ persistence
    _STATE = ("b_samples_", "w_samples_", "tau_samples_", "feature_names_", "n_rows_",
              "n_dropped_", "fit_time_s_")

    def to_state(self) -> dict:
        """The fitted posterior as plain values and tensors (``torch.save`` with
        ``weights_only=True`` can read it back); SVI losses and NUTS diagnostics are left out."""
        self._check_fitted()
        state = {k: getattr(self, k) for k in self._STATE}
        state["config"] = dict(vars(self._config))
        state["support"] = [[k, list(js)] for k, js in self.support_.items()]
        state["counts"] = [[k, self.counts_[k].tolist()] for k in self.support_]
        state["source_rows"] = [[k, self.source_rows_[k]] for k in self.support_]
        state["phi_mean"] = [[k, self.phi_mean_[k].tolist()] for k in self.support_]
        state["feature_names_"] = list(self.feature_names_)
        return state

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> BayesianTransitionModel:
        """Rebuild a fitted model written by :meth:`to_state`."""
        model = cls(TransitionModelConfig(**state["config"]))
        for k in cls._STATE:
            setattr(model, k, state[k])
        model.feature_names_ = tuple(state["feature_names_"])
        model.support_ = {int(k): tuple(int(j) for j in js) for k, js in state["support"]}
        model.counts_ = {int(k): np.asarray(c, dtype=np.int64) for k, c in state["counts"]}
        model.source_rows_ = {int(k): int(n) for k, n in state["source_rows"]}
        model.phi_mean_ = {int(k): np.asarray(v, dtype=np.float64) for k, v in state["phi_mean"]}
        model.pairs_ = [(k, j) for k in sorted(model.support_) if len(model.support_[k]) >= 2
                        for j in model.support_[k]]
        model._flat, m = {}, 0
        for k in sorted(model.support_):
            if len(model.support_[k]) >= 2:
                model._flat[k] = m
                m += len(model.support_[k])
        if m != model.b_samples_.shape[1]:
            raise ValueError(f"state has {model.b_samples_.shape[1]} pairs, its support {m}")
        model.losses_, model.diagnostics_ = [], {}
        return model

    # ------------------------------------------------------------------ predict
    def _check_source(self, k: Any) -> int:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise ValueError(f"source atom must be an integer, got {k!r}")
        if int(k) not in self.support_:
            raise ValueError(f"unknown source atom {k!r}; the model knows {sorted(self.support_)}")
        return int(k)

    def _check_phi(self, phi: Any) -> np.ndarray:
        p = len(self.feature_names_)
        phi = np.asarray(phi, dtype=np.float64)
        if phi.ndim == 1:
            phi = phi[None, :]
        if phi.ndim != 2 or phi.shape[1] != p:
            raise ValueError(f"phi must have shape (m, {p}) for features {self.feature_names_}, "
                             f"got {phi.shape}")
        if not np.all(np.isfinite(phi)):
            bad = np.argwhere(~np.isfinite(phi))[0]
            raise ValueError(f"phi has a non-finite value {phi[tuple(bad)]} at {tuple(int(i) for i in bad)}")
        return phi

    def predict_proba_samples(self, k: int, phi: np.ndarray) -> np.ndarray:
        """Posterior draws of ``p(j | k, c)`` for ``j`` in ``support_[k]``.

        Parameters
        ----------
        k : int, source atom
        phi : (m, p) array (or (p,) for one context)

        Returns
        -------
        (S, m, J_k) array, rows sum to 1
        """
        self._check_fitted()
        k = self._check_source(k)
        phi = self._check_phi(phi)
        J = len(self.support_[k])
        S = self.b_samples_.shape[0]
        if J == 1:
            return np.ones((S, phi.shape[0], 1))
        m0 = self._flat[k]
        b = self.b_samples_[:, m0:m0 + J]  # (S, J)
        w = self.w_samples_[:, m0:m0 + J, :]  # (S, J, p)
        eta = b[:, None, :] + torch.einsum("sjp,mp->smj", w, torch.from_numpy(phi))
        return torch.softmax(eta, -1).numpy()

    def predict_proba(self, k: int, phi: np.ndarray) -> np.ndarray:
        """Posterior predictive mean ``p(j | k, c)``: ``(m, J_k)`` over ``support_[k]``."""
        return self.predict_proba_samples(k, phi).mean(0)

    def log_count_proba(self, k: int) -> np.ndarray:
        """Smoothed count model ``log((n_kj + a) / sum_j' (n_kj' + a))``: ``(J_k,)``."""
        self._check_fitted()
        k = self._check_source(k)
        c = self.counts_[k] + self._config.pseudo_count
        return np.log(c / c.sum())

    # ------------------------------------------------------------------ summaries
    def w_summary(self) -> list[dict]:
        """Posterior of every ``w_kjf`` (log-odds per unit of feature ``f`` of ``j`` against the
        average candidate of ``k``; sources with one candidate have none): list of dicts with
        keys ``source``, ``target``,
        ``feature``, ``mean``, ``q05``, ``q95``, ``p_pos`` (posterior probability of ``w > 0``),
        ``n_source`` (rows of the source) and ``n_pair`` (rows ``k -> j``)."""
        self._check_fitted()
        w = self.w_samples_.numpy()
        mean = w.mean(0)
        q05, q95 = np.quantile(w, [0.05, 0.95], axis=0)
        ppos = (w > 0).mean(0)
        rows = []
        for m, (k, j) in enumerate(self.pairs_):
            c = int(self.counts_[k][self.support_[k].index(j)])
            for f, name in enumerate(self.feature_names_):
                rows.append({"source": k, "target": j, "feature": name,
                             "mean": float(mean[m, f]), "q05": float(q05[m, f]),
                             "q95": float(q95[m, f]), "p_pos": float(ppos[m, f]),
                             "n_source": self.source_rows_[k], "n_pair": c})
        return rows

    def summary_markdown(self, min_source_rows: int = 0, only_credible: bool = False,
                         max_rows: int | None = None) -> str:
        """The :meth:`w_summary` table in Markdown.

        Parameters
        ----------
        min_source_rows : int, keep sources with at least this many rows
        only_credible : bool, keep entries whose 90% interval excludes 0
        max_rows : int, optional, keep the entries with the largest ``|mean|``

        Returns
        -------
        str
        """
        rows = [r for r in self.w_summary() if r["n_source"] >= min_source_rows
                and (not only_credible or r["q05"] > 0 or r["q95"] < 0)]
        if max_rows is not None:
            rows = sorted(rows, key=lambda r: -abs(r["mean"]))[:max_rows]
            rows.sort(key=lambda r: (r["source"], r["target"], r["feature"]))
        lines = ["| source | target | n(k) | n(k->j) | feature | mean | 90% interval | P(w>0) |",
                 "|---:|---:|---:|---:|:---|---:|:---:|---:|"]
        for r in rows:
            lines.append(f"| {r['source']} | {r['target']}{' (stay)' if r['source'] == r['target'] else ''}"
                         f" | {r['n_source']} | {r['n_pair']} | {r['feature']} | {r['mean']:+.2f} | "
                         f"[{r['q05']:+.2f}, {r['q95']:+.2f}] | {r['p_pos']:.2f} |")
        if self.tau_samples_ is not None:
            tau = self.tau_samples_.numpy()
            parts = [f"{n} {tau[:, f].mean():.2f} [{np.quantile(tau[:, f], 0.05):.2f}, "
                     f"{np.quantile(tau[:, f], 0.95):.2f}]" for f, n in enumerate(self.feature_names_)]
            lines.append("")
            lines.append("Pooled scales tau_f (mean [90% interval]): " + "; ".join(parts))
        return "\n".join(lines) + "\n"


def plot_context_effect(model: BayesianTransitionModel, k: int, feature: str,
                        values: Sequence[float] = (-1.0, 0.0, 1.0),
                        base_phi: np.ndarray | None = None,
                        link: Mapping[str, float] | None = None, ax: Any = None,
                        show_counts: bool = True, atom_names: Mapping[int, str] | None = None):
    """Plot ``p(j | k, phi)`` against one feature, with 90% posterior bands.

    Parameters
    ----------
    model : fitted BayesianTransitionModel
    k : int, source atom
    feature : str, one of ``model.feature_names_``
    values : sequence of float, values of ``feature`` on the x axis (signals: -1 red, 0
        yellow/unknown, +1 green)
    base_phi : (p,) array, the other features (default: their mean over the source's rows)
    link : dict feature -> factor, optional; these features are set to ``factor * value``
        (e.g. ``{"sig_r": -1.0}`` moves along complementary signal phases, where
        ``sig_r = -sig_l``)
    ax : matplotlib Axes, optional
    show_counts : bool, draw the smoothed count model as dotted lines
    atom_names : dict atom -> str, optional, readable atom names for the legend and title

    Returns
    -------
    matplotlib Axes
    """
    model._check_fitted()
    k = model._check_source(k)
    if feature not in model.feature_names_:
        raise ValueError(f"unknown feature {feature!r}; the model has {model.feature_names_}")
    f = model.feature_names_.index(feature)
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    base = model.phi_mean_[k] if base_phi is None else model._check_phi(base_phi)[0]
    phi = np.repeat(base[None, :], values.size, axis=0)
    phi[:, f] = values
    for name, factor in (link or {}).items():
        if name not in model.feature_names_ or name == feature:
            raise ValueError(f"link names an unknown or the plotted feature: {name!r}")
        phi[:, model.feature_names_.index(name)] = float(factor) * values
    P = model.predict_proba_samples(k, phi)  # (S, m, J)
    mean = P.mean(0)
    lo, hi = np.quantile(P, [0.05, 0.95], axis=0)
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(4.5, 3.2))
    cnt = np.exp(model.log_count_proba(k))
    for c, j in enumerate(model.support_[k]):
        label = f"-> {j}" + (" (stay)" if j == k else "")
        if atom_names and j in atom_names and j != k:
            label += f" {atom_names[j]}"
        line, = ax.plot(values, mean[:, c], marker="o", label=label)
        ax.fill_between(values, lo[:, c], hi[:, c], color=line.get_color(), alpha=0.2)
        if show_counts:
            ax.axhline(cnt[c], color=line.get_color(), ls=":", lw=1)
    ax.set_xlabel(feature + "".join(f", {n} = {float(c):+g} {feature}"
                                    for n, c in (link or {}).items()))
    ax.set_ylabel(f"p(next atom | atom {k}, {feature})")
    ax.set_ylim(0, 1)
    name = f" {atom_names[k]}" if atom_names and k in atom_names else ""
    ax.set_title(f"atom {k}{name} ({model.source_rows_[k]} transitions)", fontsize="medium")
    ax.legend(fontsize="small")
    return ax
