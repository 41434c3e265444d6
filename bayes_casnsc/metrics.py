"""Evaluation metrics for a predicted *set* of weighted candidate trajectories.

A prediction for one case (one pedestrian at one prediction time) is a set of ``J``
candidate paths ``paths : (J, H, 2)`` (metres, scene frame) with non-negative weights
``weights : (J,)``. Every function here is pure and batch-aware: any number of leading
*case* dimensions ``...`` may precede the per-case dimensions, and the result has shape
``(...)``. Inputs may be numpy arrays, nested sequences or torch tensors (detached and moved
to the CPU); everything is computed in float64 numpy.

Conventions
-----------
* Weights are normalised per case, ``w_j = weights_j / sum_k weights_k``. A weight of 0 marks
  a padded or absent candidate: it is ignored everywhere (it can never be the minimum, the
  arg-max, or part of a union). Its coordinates must still be finite.
* Invalid input raises :class:`ValueError` (wrong shape, NaN/inf, negative weights, a case
  whose weights sum to 0, bad parameter values) or :class:`TypeError` (non-numeric input),
  naming the offending argument and its shape or case index.

Metrics
-------
:func:`classification_accuracy`
    Weighted percentage of candidates heading within ``threshold_deg`` of the true heading.
:func:`modified_hausdorff`, :func:`weighted_mhd`
    Modified Hausdorff distance (Dubuisson & Jain 1994) and its weighted mean over the set.
:func:`prediction_auc`
    Area covered by the (uncertainty-buffered) predicted set, in m^2.
:func:`ade_fde`, :func:`most_likely_ade_fde`, :func:`min_ade_fde`
    Average / final displacement errors of one path, of the most likely candidate, and the
    best-of-N (minimum) over the set.
:func:`bootstrap_ci`, :func:`summarize`
    Percentile bootstrap confidence interval of a mean, and a JSON-ready summary.

References
----------
.. [1] M.-P. Dubuisson and A. K. Jain, "A modified Hausdorff distance for object matching",
   Proc. 12th International Conference on Pattern Recognition (ICPR), vol. 1,
   pp. 566-568, 1994.
.. [2] B. Efron and R. J. Tibshirani, "An Introduction to the Bootstrap", Chapman & Hall,
   1993 (percentile interval, ch. 13).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely

__all__ = [
    "classification_accuracy",
    "modified_hausdorff",
    "weighted_mhd",
    "prediction_auc",
    "ade_fde",
    "most_likely_ade_fde",
    "min_ade_fde",
    "bootstrap_ci",
    "summarize",
]

#: Displacements shorter than this (metres) have no defined heading.
_ZERO_NORM = 1e-9


# --------------------------------------------------------------------------------------
# input validation helpers
# --------------------------------------------------------------------------------------


def _to_numpy(value: Any, name: str) -> np.ndarray:
    """Convert an array-like or torch tensor to a finite float64 array."""
    if hasattr(value, "detach") and hasattr(value, "cpu"):  # torch.Tensor (no torch import)
        tensor = value.detach().cpu()
        try:
            value = np.asarray(tensor)
        except TypeError:  # e.g. bfloat16, which numpy cannot represent
            value = np.asarray(tensor.double())
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array, got {type(value).__name__}") from exc
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"{name} contains NaN or inf (first at index {tuple(int(i) for i in bad)}, "
            f"shape {arr.shape})"
        )
    return arr


def _check_points(arr: np.ndarray, name: str, dims: str) -> None:
    """Check ``arr : (..., <core dims>, 2)`` with at least one point; ``dims`` spells the shape."""
    n_core = dims.count(",")  # "..., J, H, 2" -> 3 core dimensions
    if arr.ndim < n_core or arr.shape[-1] != 2:
        raise ValueError(f"{name} must have shape ({dims}), got {arr.shape}")
    if 0 in arr.shape[arr.ndim - n_core :]:
        raise ValueError(f"{name} must have non-empty ({dims[5:]}) dimensions, got {arr.shape}")


def _check_batch(arr: np.ndarray, name: str, expected: tuple, ref: str) -> None:
    if arr.shape != expected:
        raise ValueError(f"{name} has shape {arr.shape}, expected {expected} to match {ref}")


def _normalised_weights(weights: np.ndarray, name: str = "weights") -> np.ndarray:
    """Validate ``weights : (..., J)`` (>= 0, positive sum per case) and normalise per case."""
    if weights.ndim < 1:
        raise ValueError(f"{name} must have shape (..., J), got {weights.shape}")
    if np.any(weights < 0):
        bad = np.argwhere(weights < 0)[0]
        raise ValueError(
            f"{name} must be non-negative; {name}[{tuple(int(i) for i in bad)}] = "
            f"{weights[tuple(bad)]!r}"
        )
    total = weights.sum(axis=-1, keepdims=True)
    if np.any(total <= 0):
        bad = np.argwhere(total[..., 0] <= 0)[0]
        raise ValueError(
            f"{name} sum to 0 for case {tuple(int(i) for i in bad)} (shape {weights.shape}); "
            "every case needs at least one candidate with positive weight"
        )
    return weights / total


def _set_inputs(paths: Any, weights: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``paths : (..., J, H, 2)`` and ``weights : (..., J)``; return (paths, w_norm)."""
    paths = _to_numpy(paths, "paths")
    weights = _to_numpy(weights, "weights")
    _check_points(paths, "paths", "..., J, H, 2")
    _check_batch(weights, "weights", paths.shape[:-2], f"paths {paths.shape} as (..., J)")
    return paths, _normalised_weights(weights)


def _scalar(out: np.ndarray) -> Any:
    """0-d arrays become numpy scalars; others are returned unchanged."""
    return out[()]


def _mhd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unchecked MHD of ``a : (..., Ha, 2)`` and ``b : (..., Hb, 2)`` (leading dims broadcast)."""
    dist = np.linalg.norm(a[..., :, None, :] - b[..., None, :, :], axis=-1)  # (..., Ha, Hb)
    d_ab = dist.min(axis=-1).mean(axis=-1)
    d_ba = dist.min(axis=-2).mean(axis=-1)
    return np.maximum(d_ab, d_ba)


# --------------------------------------------------------------------------------------
# metrics
# --------------------------------------------------------------------------------------


def classification_accuracy(
    paths: Any, weights: Any, p0: Any, future: Any, threshold_deg: float = 40.0
) -> Any:
    r"""Weighted percentage of candidates whose end point heads the right way.

    For each candidate the heading error :math:`\theta_j` is the angle between the
    candidate's final displacement and the true final displacement, both measured from the
    last observed position :math:`p_0`:

    .. math::

        u_j = \mathrm{paths}_{j,H} - p_0, \qquad v = \mathrm{future}_{H'} - p_0,

        \theta_j = \operatorname{atan2}(|u_j \times v|,\ u_j \cdot v) \in [0^\circ, 180^\circ],

        \mathrm{acc} = 100 \sum_j w_j\, [\theta_j < \theta_{\max}],
        \qquad w_j = \mathrm{weights}_j / \textstyle\sum_k \mathrm{weights}_k .

    A displacement with norm below ``1e-9`` m has no heading: :math:`\theta_j` is then
    180 degrees (counted as incorrect) unless *both* :math:`u_j` and :math:`v` are (near)
    zero, in which case it is 0 degrees (standing still was predicted correctly).

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
        Candidate paths (metres). Only the last point of each is used.
    weights : (..., J) array-like
        Non-negative candidate weights; normalised per case, 0 marks padding.
    p0 : (..., 2) array-like
        Last observed position of each case.
    future : (..., H', 2) array-like
        True future positions; only the last one is used (``H'`` may differ from ``H``).
    threshold_deg : float, default 40.0
        Strict threshold :math:`\theta_{\max}` in degrees, ``0 < threshold_deg <= 180``.

    Returns
    -------
    accuracy : (...) float
        Percentage in ``[0, 100]``.

    Raises
    ------
    ValueError
        On mismatched shapes, NaN/inf, negative weights, a zero weight sum, or a bad
        threshold.
    """
    paths, w = _set_inputs(paths, weights)
    batch = paths.shape[:-3]
    p0 = _to_numpy(p0, "p0")
    future = _to_numpy(future, "future")
    _check_batch(p0, "p0", batch + (2,), f"paths {paths.shape} as (..., 2)")
    _check_points(future, "future", "..., H', 2")
    _check_batch(
        future, "future", batch + future.shape[-2:], f"paths {paths.shape} as (..., H', 2)"
    )
    threshold_deg = float(threshold_deg)
    if not (np.isfinite(threshold_deg) and 0.0 < threshold_deg <= 180.0):
        raise ValueError(f"threshold_deg must be in (0, 180], got {threshold_deg!r}")

    u = paths[..., :, -1, :] - p0[..., None, :]  # (..., J, 2)
    v = (future[..., -1, :] - p0)[..., None, :]  # (..., 1, 2)
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = np.sum(u * v, axis=-1)
    theta = np.degrees(np.arctan2(np.abs(cross), dot))  # (..., J)
    u_zero = np.linalg.norm(u, axis=-1) < _ZERO_NORM
    v_zero = np.linalg.norm(v, axis=-1) < _ZERO_NORM
    theta = np.where(u_zero | v_zero, np.where(u_zero & v_zero, 0.0, 180.0), theta)
    correct = theta < threshold_deg
    return _scalar(100.0 * np.sum(w * correct, axis=-1))


def modified_hausdorff(a: Any, b: Any) -> Any:
    r"""Modified Hausdorff distance between two point sets (Dubuisson & Jain 1994).

    .. math::

        d(A, B) = \frac{1}{|A|} \sum_{a \in A} \min_{b \in B} \lVert a - b \rVert,
        \qquad \mathrm{MHD}(A, B) = \max\bigl(d(A, B),\ d(B, A)\bigr).

    The points are treated as sets: their order does not matter and ``A`` and ``B`` may have
    different sizes. ``MHD`` is symmetric and 0 iff the two sets coincide.

    Parameters
    ----------
    a : (..., Ha, 2) array-like
    b : (..., Hb, 2) array-like
        Same leading case dimensions ``...`` as ``a``; ``Ha, Hb >= 1``.

    Returns
    -------
    mhd : (...) float
        Distance in the units of the inputs (metres).

    References
    ----------
    M.-P. Dubuisson and A. K. Jain, "A modified Hausdorff distance for object matching",
    Proc. 12th ICPR, pp. 566-568, 1994 (distance ``d_6`` with the ``max`` combination).
    """
    a = _to_numpy(a, "a")
    b = _to_numpy(b, "b")
    _check_points(a, "a", "..., Ha, 2")
    _check_points(b, "b", "..., Hb, 2")
    _check_batch(b, "b", a.shape[:-2] + b.shape[-2:], f"a {a.shape} as (..., Hb, 2)")
    return _scalar(_mhd(a, b))


def weighted_mhd(paths: Any, weights: Any, future: Any) -> Any:
    r"""Weighted mean modified Hausdorff distance of the candidate set to the true future.

    .. math::

        \mathrm{wMHD} = \sum_j w_j\, \mathrm{MHD}(\mathrm{paths}_j, \mathrm{future}),
        \qquad w_j = \mathrm{weights}_j / \textstyle\sum_k \mathrm{weights}_k,

    with :math:`\mathrm{MHD}` as in :func:`modified_hausdorff`. Zero-weight (padded)
    candidates contribute nothing.

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
    weights : (..., J) array-like
    future : (..., H', 2) array-like
        True future; ``H'`` may differ from ``H``.

    Returns
    -------
    wmhd : (...) float
        Metres.
    """
    paths, w = _set_inputs(paths, weights)
    future = _to_numpy(future, "future")
    _check_points(future, "future", "..., H', 2")
    _check_batch(
        future,
        "future",
        paths.shape[:-3] + future.shape[-2:],
        f"paths {paths.shape} as (..., H', 2)",
    )
    mhd = _mhd(paths, future[..., None, :, :])  # (..., J)
    return _scalar(np.sum(w * mhd, axis=-1))


def prediction_auc(
    paths: Any,
    std: Any,
    weights: Any,
    min_weight_frac: float = 0.01,
    n_sigma: float = 2.0,
    resolution: int = 16,
) -> Any:
    r"""Area covered by the predicted set ("AUC", the span of the prediction), in m^2.

    This is the library's fixed, reproducible definition of the paper's AUC, the span of
    the predicted set of trajectories: lower means a more concentrated (confident)
    prediction, and it should be read together with an accuracy metric (a tiny area is
    only good if it contains the true future).

    Candidate ``j`` is kept iff ``weights_j > 0`` and
    ``weights_j >= min_weight_frac * sum_k weights_k``. Each kept candidate is turned into a
    region by buffering its points with the positional radius
    :math:`r_{j,h} = n_\sigma\, \sigma_{j,h}` and taking, for each pair of consecutive points,
    the convex hull of the two discs:

    .. math::

        R_j = \bigcup_{h=1}^{H-1} \operatorname{hull}\bigl(D(p_{j,h}, r_{j,h})
              \cup D(p_{j,h+1}, r_{j,h+1})\bigr),
        \qquad \mathrm{AUC} = \Bigl|\bigcup_{j\ \mathrm{kept}} R_j\Bigr|,

    where :math:`D(p, r)` is ``shapely.Point(p).buffer(r, quad_segs=resolution)`` (a regular
    polygon with ``4 * resolution`` vertices inscribed in the circle, so a disc's area is
    slightly underestimated: by about 0.64 % for ``resolution=16``) and :math:`D(p, 0)` is
    the point itself. With ``H == 1`` the region is the single disc. A hull of two points is
    a segment with area 0, so paths with zero radius have zero area. Overlapping candidates
    are counted once (the union), so duplicate candidates do not change the area.

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
        Candidate paths (metres).
    std : (..., J, H) array-like
        Isotropic positional standard deviation of each point (metres, >= 0).
    weights : (..., J) array-like
        Non-negative candidate weights (0 marks padding).
    min_weight_frac : float, default 0.01
        Candidates lighter than this fraction of the case's total weight are dropped;
        ``0 <= min_weight_frac <= 1``. If no candidate reaches it the area is 0.
    n_sigma : float, default 2.0
        Radius multiplier, ``>= 0``.
    resolution : int, default 16
        Segments per quarter circle of each disc (shapely's ``quad_segs``), ``>= 1``.

    Returns
    -------
    auc : (...) float
        Area in m^2.

    Notes
    -----
    shapely is not vectorised over cases, so this loops over the leading case dimensions in
    Python (``shapely.union_all`` per case); it is far slower than the other metrics.
    """
    # the cut uses the raw weights (w_j >= frac * sum) so that no rounding moves a candidate
    # sitting exactly at the threshold; _set_inputs only validates them here
    raw_w = _to_numpy(weights, "weights")
    paths, _ = _set_inputs(paths, raw_w)
    std = _to_numpy(std, "std")
    _check_batch(std, "std", paths.shape[:-1], f"paths {paths.shape} as (..., J, H)")
    if np.any(std < 0):
        bad = tuple(int(i) for i in np.argwhere(std < 0)[0])
        raise ValueError(f"std must be non-negative; std[{bad}] = {std[bad]!r}")
    min_weight_frac = float(min_weight_frac)
    if not (np.isfinite(min_weight_frac) and 0.0 <= min_weight_frac <= 1.0):
        raise ValueError(f"min_weight_frac must be in [0, 1], got {min_weight_frac!r}")
    n_sigma = float(n_sigma)
    if not (np.isfinite(n_sigma) and n_sigma >= 0.0):
        raise ValueError(f"n_sigma must be finite and >= 0, got {n_sigma!r}")
    if isinstance(resolution, bool) or int(resolution) != resolution or resolution < 1:
        raise ValueError(f"resolution must be a positive integer, got {resolution!r}")
    resolution = int(resolution)

    batch = paths.shape[:-3]
    J, H = paths.shape[-3:-1]
    keep = (raw_w > 0) & (raw_w >= min_weight_frac * raw_w.sum(axis=-1, keepdims=True))
    flat_paths = paths.reshape((-1, J, H, 2))
    flat_radii = (n_sigma * std).reshape((-1, J, H))
    flat_keep = keep.reshape((-1, J))

    out = np.zeros(flat_paths.shape[0])
    for i in range(flat_paths.shape[0]):
        pts = flat_paths[i][flat_keep[i]]  # (J', H, 2)
        radii = flat_radii[i][flat_keep[i]]  # (J', H)
        if pts.shape[0] == 0:
            continue
        points = shapely.points(pts)  # (J', H) object array
        discs = np.where(radii > 0, shapely.buffer(points, radii, quad_segs=resolution), points)
        if H == 1:
            pieces = discs.ravel()
        else:
            pairs = np.stack([discs[:, :-1], discs[:, 1:]], axis=-1).ravel()  # (J'*(H-1)*2,)
            pieces = shapely.convex_hull(
                shapely.geometrycollections(pairs, indices=np.repeat(np.arange(pairs.size // 2), 2))
            )
        out[i] = shapely.union_all(pieces).area
    return _scalar(out.reshape(batch))


def ade_fde(path: Any, future: Any) -> tuple[Any, Any]:
    r"""Average and final displacement error of one path per case.

    .. math::

        e_h = \lVert \mathrm{path}_h - \mathrm{future}_h \rVert, \qquad
        \mathrm{ADE} = \frac{1}{H} \sum_{h=1}^{H} e_h, \qquad \mathrm{FDE} = e_H .

    Parameters
    ----------
    path : (..., H, 2) array-like
    future : (..., H, 2) array-like
        Same shape as ``path`` (the same horizon ``H``, sampled at the same times).

    Returns
    -------
    ade, fde : (...) float
        Metres.
    """
    path = _to_numpy(path, "path")
    future = _to_numpy(future, "future")
    _check_points(path, "path", "..., H, 2")
    _check_batch(future, "future", path.shape, f"path {path.shape} (same horizon H)")
    err = np.linalg.norm(path - future, axis=-1)
    return _scalar(err.mean(axis=-1)), _scalar(err[..., -1])


def _set_errors(paths: Any, weights: Any, future: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate and return (w_norm (..., J), ade (..., J), fde (..., J)) of every candidate."""
    paths, w = _set_inputs(paths, weights)
    future = _to_numpy(future, "future")
    _check_batch(
        future,
        "future",
        paths.shape[:-3] + paths.shape[-2:],
        f"paths {paths.shape} as (..., H, 2) (same horizon H)",
    )
    err = np.linalg.norm(paths - future[..., None, :, :], axis=-1)  # (..., J, H)
    return w, err.mean(axis=-1), err[..., -1]


def most_likely_ade_fde(paths: Any, weights: Any, future: Any) -> tuple[Any, Any]:
    r"""ADE and FDE of the most likely candidate.

    .. math::

        j^* = \operatorname*{arg\,max}_j w_j \ \text{(the first one on ties)}, \qquad
        (\mathrm{ADE}, \mathrm{FDE}) = \mathrm{ade\_fde}(\mathrm{paths}_{j^*}, \mathrm{future}).

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
    weights : (..., J) array-like
        Non-negative, positive sum per case (so a zero-weight padded candidate is never
        chosen).
    future : (..., H, 2) array-like
        Same horizon ``H`` as ``paths``.

    Returns
    -------
    ade, fde : (...) float
        Metres.
    """
    w, ade, fde = _set_errors(paths, weights, future)
    idx = np.argmax(w, axis=-1)[..., None]
    return (
        _scalar(np.take_along_axis(ade, idx, axis=-1)[..., 0]),
        _scalar(np.take_along_axis(fde, idx, axis=-1)[..., 0]),
    )


def min_ade_fde(paths: Any, weights: Any, future: Any) -> tuple[Any, Any]:
    r"""Best-of-N ADE and FDE, both of the *same* candidate (the one with minimum ADE).

    .. math::

        j^* = \operatorname*{arg\,min}_{j:\ w_j > 0} \mathrm{ADE}_j
        \ \text{(the first one on ties)}, \qquad
        (\mathrm{minADE}, \mathrm{minFDE}) = (\mathrm{ADE}_{j^*}, \mathrm{FDE}_{j^*}).

    Zero-weight (padded) candidates are excluded from the minimum.

    Notes
    -----
    A common pitfall (seen in several public trajectory-prediction code bases) is to report
    ``min_j ADE_j`` and ``min_j FDE_j`` independently, i.e. ADE and FDE of *different*
    samples. That mixes two oracle choices, is optimistic, and makes the pair inconsistent
    (no single prediction achieves it). Here both errors come from one candidate, so
    ``minFDE`` may be larger than ``min_j FDE_j``.

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
    weights : (..., J) array-like
        Only used to mask candidates (weight 0 = absent); the values otherwise do not matter.
    future : (..., H, 2) array-like
        Same horizon ``H`` as ``paths``.

    Returns
    -------
    min_ade, min_fde : (...) float
        Metres.
    """
    w, ade, fde = _set_errors(paths, weights, future)
    idx = np.argmin(np.where(w > 0, ade, np.inf), axis=-1)[..., None]
    return (
        _scalar(np.take_along_axis(ade, idx, axis=-1)[..., 0]),
        _scalar(np.take_along_axis(fde, idx, axis=-1)[..., 0]),
    )


def bootstrap_ci(
    values: Any, level: float = 0.95, n_boot: int = 2000, seed: int | None = 0
) -> tuple[float, float]:
    r"""Percentile bootstrap confidence interval of the mean.

    Draws ``n_boot`` resamples of size ``N`` with replacement, computes the mean
    :math:`\bar x^{*}_b` of each, and returns the empirical quantiles

    .. math::

        \bigl(q_{(1-\mathrm{level})/2}(\bar x^{*}),\ q_{(1+\mathrm{level})/2}(\bar x^{*})\bigr).

    Deterministic for a given ``seed`` (``numpy.random.default_rng(seed)``).

    Parameters
    ----------
    values : (N,) array-like
        Per-case metric values, finite, ``N >= 1``. A single value gives ``(v, v)``.
    level : float, default 0.95
        Confidence level, ``0 < level < 1``.
    n_boot : int, default 2000
        Number of bootstrap resamples, ``>= 1``.
    seed : int or None, default 0
        Seed of the resampling generator (``None``: fresh entropy, not reproducible).

    Returns
    -------
    lo, hi : float

    Raises
    ------
    ValueError
        On empty, non-1-D or non-finite ``values`` or bad parameters.
    """
    x = _to_numpy(values, "values")
    if x.ndim != 1:
        raise ValueError(f"values must be 1-D (N,), got shape {x.shape}")
    if x.size == 0:
        raise ValueError("values is empty; a confidence interval needs at least one value")
    level = float(level)
    if not (0.0 < level < 1.0):
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if isinstance(n_boot, bool) or int(n_boot) != n_boot or n_boot < 1:
        raise ValueError(f"n_boot must be a positive integer, got {n_boot!r}")
    n_boot = int(n_boot)
    n = x.size
    if n == 1:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    means = np.empty(n_boot)
    chunk = max(1, 2_000_000 // n)  # bound memory at ~16 MB of indices per chunk
    for start in range(0, n_boot, chunk):
        stop = min(n_boot, start + chunk)
        means[start:stop] = x[rng.integers(0, n, size=(stop - start, n))].mean(axis=1)
    lo, hi = np.quantile(means, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return float(lo), float(hi)


def summarize(values: Any, level: float = 0.95, n_boot: int = 2000, seed: int | None = 0) -> dict:
    """Mean, bootstrap confidence interval and count of a 1-D array of per-case values.

    Parameters
    ----------
    values : (N,) array-like
        Finite, ``N >= 1``.
    level, n_boot, seed
        Passed to :func:`bootstrap_ci`.

    Returns
    -------
    summary : dict
        ``{"mean": float, "ci95": [lo, hi], "n": int}``, JSON-serialisable. The key is
        ``"ci95"`` whatever ``level`` is (it holds the ``level`` interval).
    """
    x = _to_numpy(values, "values")
    lo, hi = bootstrap_ci(x, level=level, n_boot=n_boot, seed=seed)
    return {"mean": float(np.mean(x)), "ci95": [lo, hi], "n": int(x.size)}
