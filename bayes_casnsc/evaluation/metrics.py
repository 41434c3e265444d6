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
* Invalid input raises :class:`~bayes_casnsc.exceptions.DataError` (wrong shape, NaN/inf,
  negative weights, a case whose weights sum to 0),
  :class:`~bayes_casnsc.exceptions.ParameterError` (bad parameter values; both are
  ``ValueError``) or :class:`TypeError` (non-numeric input), naming the offending argument
  and its shape or case index.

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
:func:`mixture_nll`
    Negative log-likelihood of the true future under the predicted Gaussian mixture, per
    step.
:func:`correct_candidate`, :func:`candidate_hits`, :func:`brier_score`
    The "correct" candidate of a case, the per-candidate hit indicators and the Brier score
    of the weights against it.
:func:`calibration_bins`, :func:`expected_calibration_error`
    Reliability-diagram bins and the expected calibration error (Guo et al. 2017) of pooled
    (weight, hit) pairs.
:func:`brier_min_fde`
    Argoverse 2's brier-minFDE.
:func:`bootstrap_ci`, :func:`summarize`
    Percentile bootstrap confidence interval of a mean, and a JSON-ready summary.
:func:`paired_difference`
    Mean paired difference between two methods with a cluster (track) bootstrap interval.

References
----------
.. [1] M.-P. Dubuisson and A. K. Jain, "A modified Hausdorff distance for object matching",
   Proc. 12th International Conference on Pattern Recognition (ICPR), vol. 1,
   pp. 566-568, 1994.
.. [2] B. Efron and R. J. Tibshirani, "An Introduction to the Bootstrap", Chapman & Hall,
   1993 (percentile interval, ch. 13).
.. [3] G. W. Brier, "Verification of forecasts expressed in terms of probability", Monthly
   Weather Review 78(1), pp. 1-3, 1950.
.. [4] C. Guo, G. Pleiss, Y. Sun and K. Q. Weinberger, "On calibration of modern neural
   networks", Proc. 34th ICML, pp. 1321-1330, 2017.
.. [5] B. Wilson et al., "Argoverse 2: Next generation datasets for self-driving perception
   and forecasting", NeurIPS Datasets and Benchmarks, 2021 (brier-minFDE).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import shapely

from ..exceptions import DataError, ParameterError

__all__ = [
    "classification_accuracy",
    "modified_hausdorff",
    "weighted_mhd",
    "prediction_auc",
    "ade_fde",
    "most_likely_ade_fde",
    "min_ade_fde",
    "mixture_nll",
    "correct_candidate",
    "candidate_hits",
    "brier_score",
    "CalibrationBins",
    "calibration_bins",
    "expected_calibration_error",
    "brier_min_fde",
    "bootstrap_ci",
    "paired_difference",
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
        raise DataError(
            f"{name} contains NaN or inf (first at index {tuple(int(i) for i in bad)}, "
            f"shape {arr.shape})"
        )
    return arr


def _check_points(arr: np.ndarray, name: str, dims: str) -> None:
    """Check ``arr : (..., <core dims>, 2)`` with at least one point; ``dims`` spells the shape."""
    n_core = dims.count(",")  # "..., J, H, 2" -> 3 core dimensions
    if arr.ndim < n_core or arr.shape[-1] != 2:
        raise DataError(f"{name} must have shape ({dims}), got {arr.shape}")
    if 0 in arr.shape[arr.ndim - n_core :]:
        raise DataError(f"{name} must have non-empty ({dims[5:]}) dimensions, got {arr.shape}")


def _check_batch(arr: np.ndarray, name: str, expected: tuple, ref: str) -> None:
    if arr.shape != expected:
        raise DataError(f"{name} has shape {arr.shape}, expected {expected} to match {ref}")


def _normalised_weights(weights: np.ndarray, name: str = "weights") -> np.ndarray:
    """Validate ``weights : (..., J)`` (>= 0, positive sum per case) and normalise per case."""
    if weights.ndim < 1:
        raise DataError(f"{name} must have shape (..., J), got {weights.shape}")
    if np.any(weights < 0):
        bad = np.argwhere(weights < 0)[0]
        raise DataError(
            f"{name} must be non-negative; {name}[{tuple(int(i) for i in bad)}] = "
            f"{weights[tuple(bad)]!r}"
        )
    total = weights.sum(axis=-1, keepdims=True)
    if np.any(total <= 0):
        bad = np.argwhere(total[..., 0] <= 0)[0]
        raise DataError(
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


def _check_std(std: Any, paths: np.ndarray) -> np.ndarray:
    """Positional std ``(..., J, H)`` matching ``paths (..., J, H, 2)``, non-negative."""
    std = _to_numpy(std, "std")
    _check_batch(std, "std", paths.shape[:-1], f"paths {paths.shape} as (..., J, H)")
    if np.any(std < 0):
        bad = tuple(int(i) for i in np.argwhere(std < 0)[0])
        raise DataError(f"std must be non-negative; std[{bad}] = {std[bad]!r}")
    return std


def _scalar(out: np.ndarray) -> Any:
    """0-d arrays become numpy scalars; others are returned unchanged."""
    return out[()]


#: Point pairs per block of :func:`_mhd` (about 2 MB of float64 per temporary): a batch of
#: thousands of cases in one block is memory-bound and was some 10x slower.
_MHD_BLOCK_PAIRS = 2**18


def _mhd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unchecked MHD of ``a : (..., Ha, 2)`` and ``b : (..., Hb, 2)`` (leading dims broadcast),
    in blocks along the first leading dim (the same numbers: each case on its own)."""
    lead = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    per_row = math.prod(lead[1:]) * a.shape[-2] * b.shape[-2]
    step = max(1, _MHD_BLOCK_PAIRS // max(per_row, 1))
    if not lead or lead[0] <= step:
        return _mhd_block(a, b)
    a = np.broadcast_to(a, lead + a.shape[-2:])
    b = np.broadcast_to(b, lead + b.shape[-2:])
    return np.concatenate([_mhd_block(a[i:i + step], b[i:i + step])
                           for i in range(0, lead[0], step)])


def _mhd_block(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`_mhd` in one block."""
    # squared distances, the root taken of the minima only (the root is monotonic: the same
    # numbers as the minima of the distances, ~7x faster than norm over every pair)
    dx = a[..., :, None, 0] - b[..., None, :, 0]
    dy = a[..., :, None, 1] - b[..., None, :, 1]
    d2 = dx * dx + dy * dy  # (..., Ha, Hb)
    d_ab = np.sqrt(d2.min(axis=-1)).mean(axis=-1)
    d_ba = np.sqrt(d2.min(axis=-2)).mean(axis=-1)
    return np.maximum(d_ab, d_ba)


def _heading_inputs(
    paths: Any, weights: Any, p0: Any, future: Any, angle: float, angle_name: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Validate the inputs of the heading-based metrics; return (paths, w, p0, future, angle)."""
    paths, w = _set_inputs(paths, weights)
    batch = paths.shape[:-3]
    p0 = _to_numpy(p0, "p0")
    future = _to_numpy(future, "future")
    _check_batch(p0, "p0", batch + (2,), f"paths {paths.shape} as (..., 2)")
    _check_points(future, "future", "..., H', 2")
    _check_batch(
        future, "future", batch + future.shape[-2:], f"paths {paths.shape} as (..., H', 2)"
    )
    angle = float(angle)
    if not (np.isfinite(angle) and 0.0 < angle <= 180.0):
        raise ParameterError(f"{angle_name} must be in (0, 180], got {angle!r}")
    return paths, w, p0, future, angle


def _heading_errors(paths: np.ndarray, p0: np.ndarray, future: np.ndarray) -> np.ndarray:
    """Unchecked heading error (degrees, (..., J)) of every candidate's end point from ``p0``.

    See :func:`classification_accuracy`: 180 when exactly one of the two displacements is
    (near) zero, 0 when both are.
    """
    u = paths[..., :, -1, :] - p0[..., None, :]  # (..., J, 2)
    v = (future[..., -1, :] - p0)[..., None, :]  # (..., 1, 2)
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = np.sum(u * v, axis=-1)
    theta = np.degrees(np.arctan2(np.abs(cross), dot))  # (..., J)
    u_zero = np.linalg.norm(u, axis=-1) < _ZERO_NORM
    v_zero = np.linalg.norm(v, axis=-1) < _ZERO_NORM
    return np.where(u_zero | v_zero, np.where(u_zero & v_zero, 0.0, 180.0), theta)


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
    paths, w, p0, future, threshold_deg = _heading_inputs(
        paths, weights, p0, future, threshold_deg, "threshold_deg"
    )
    correct = _heading_errors(paths, p0, future) < threshold_deg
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
    std = _check_std(std, paths)
    min_weight_frac, n_sigma, resolution = _auc_params(min_weight_frac, n_sigma, resolution)

    batch = paths.shape[:-3]
    J, H = paths.shape[-3:-1]
    keep = (raw_w > 0) & (raw_w >= min_weight_frac * raw_w.sum(axis=-1, keepdims=True))
    flat_paths = paths.reshape((-1, J, H, 2))
    flat_radii = (n_sigma * std).reshape((-1, J, H))
    flat_keep = keep.reshape((-1, J))

    out = np.zeros(flat_paths.shape[0])
    for i in range(flat_paths.shape[0]):
        pts = flat_paths[i][flat_keep[i]]  # (J', H, 2)
        if pts.shape[0] > 0:
            out[i] = _set_area(pts, flat_radii[i][flat_keep[i]], resolution)
    return _scalar(out.reshape(batch))


def _auc_params(min_weight_frac: Any, n_sigma: Any, resolution: Any) -> tuple[float, float, int]:
    """The checked parameters of :func:`prediction_auc`."""
    min_weight_frac = float(min_weight_frac)
    if not (np.isfinite(min_weight_frac) and 0.0 <= min_weight_frac <= 1.0):
        raise ParameterError(f"min_weight_frac must be in [0, 1], got {min_weight_frac!r}")
    n_sigma = float(n_sigma)
    if not (np.isfinite(n_sigma) and n_sigma >= 0.0):
        raise ParameterError(f"n_sigma must be finite and >= 0, got {n_sigma!r}")
    if isinstance(resolution, bool) or int(resolution) != resolution or resolution < 1:
        raise ParameterError(f"resolution must be a positive integer, got {resolution!r}")
    return min_weight_frac, n_sigma, int(resolution)


def _set_area(pts: np.ndarray, radii: np.ndarray, resolution: int) -> float:
    """Area of the union of the buffered candidates ``pts : (J', H, 2)``, ``radii : (J', H)``."""
    H = pts.shape[1]
    points = shapely.points(pts)  # (J', H) object array
    discs = np.where(radii > 0, shapely.buffer(points, radii, quad_segs=resolution), points)
    if H == 1:
        pieces = discs.ravel()
    else:
        pairs = np.stack([discs[:, :-1], discs[:, 1:]], axis=-1).ravel()  # (J'*(H-1)*2,)
        pieces = shapely.convex_hull(
            shapely.geometrycollections(pairs, indices=np.repeat(np.arange(pairs.size // 2), 2))
        )
    return float(shapely.union_all(pieces).area)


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


# --------------------------------------------------------------------------------------
# probabilistic metrics: likelihood, Brier score, calibration
# --------------------------------------------------------------------------------------


def mixture_nll(paths: Any, std: Any, weights: Any, future: Any, min_std: float = 0.1) -> Any:
    r"""Negative log-likelihood of the true future under the predicted Gaussian mixture, per step.

    The predicted set is read as a mixture over whole trajectories: candidate ``j`` is
    chosen with probability :math:`w_j`, and then every step is an independent isotropic
    Gaussian around the candidate's point,

    .. math::

        \log p_j = \sum_{h=1}^{H} \log \mathcal N\bigl(f_h;\ m_{j,h},\ s_{j,h}^2 I_2\bigr)
                 = -\sum_{h=1}^{H} \Bigl[\log\bigl(2\pi s_{j,h}^2\bigr)
                   + \frac{\lVert f_h - m_{j,h} \rVert^2}{2 s_{j,h}^2}\Bigr],

        \mathrm{NLL} = -\frac{1}{H} \log \sum_j w_j\, p_j
        = -\frac{1}{H} \operatorname{logsumexp}_{j:\ w_j > 0}
          \bigl(\log w_j + \log p_j\bigr),

    with :math:`m_{j,h} = \mathrm{paths}_{j,h}`, :math:`f_h = \mathrm{future}_h`,
    :math:`w_j` the normalised weights and the floored standard deviation
    :math:`s_{j,h} = \max(\mathrm{std}_{j,h}, \mathrm{min\_std})`. The result is in nats
    per step (per 2-D position); lower is better, and it can be negative (a density). It
    is computed in log space with the log-sum-exp shift, so it stays finite for futures
    hundreds of standard deviations away; zero-weight candidates are left out of the sum.
    A single-candidate method (e.g. constant velocity) is the case ``J = 1``.

    The floor matters: the positional std of a GP prediction is tiny for the first steps
    (it is conditioned on the last observed position), so one centimetre of measurement
    noise would otherwise dominate the sum. ``min_std = 0.1`` m is of the order of the
    position noise plus the wander of a pedestrian around its path; report it with the
    numbers, since NLL values are only comparable at the same floor.

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
        Candidate means (metres).
    std : (..., J, H) array-like
        Isotropic positional standard deviation per candidate and step (metres, >= 0).
    weights : (..., J) array-like
        Non-negative candidate weights; normalised per case, 0 marks padding.
    future : (..., H, 2) array-like
        True future, the same horizon ``H`` as ``paths``.
    min_std : float, default 0.1
        Floor of the standard deviation (metres), finite and > 0.

    Returns
    -------
    nll : (...) float
        Nats per step.

    Raises
    ------
    ValueError
        On mismatched shapes, NaN/inf, negative std or weights, a zero weight sum, or a bad
        ``min_std``.
    """
    paths, w = _set_inputs(paths, weights)
    std = _check_std(std, paths)
    future = _to_numpy(future, "future")
    _check_batch(
        future,
        "future",
        paths.shape[:-3] + paths.shape[-2:],
        f"paths {paths.shape} as (..., H, 2) (same horizon H)",
    )
    min_std = float(min_std)
    if not (np.isfinite(min_std) and min_std > 0.0):
        raise ParameterError(f"min_std must be finite and > 0, got {min_std!r}")

    var = np.maximum(std, min_std) ** 2  # (..., J, H)
    sq = np.sum((paths - future[..., None, :, :]) ** 2, axis=-1)  # (..., J, H)
    log_p = -np.sum(np.log(2.0 * np.pi * var) + sq / (2.0 * var), axis=-1)  # (..., J)
    with np.errstate(divide="ignore"):
        terms = np.where(w > 0, np.log(w) + log_p, -np.inf)  # (..., J)
    top = terms.max(axis=-1, keepdims=True)  # finite: every case has a positive weight
    log_lik = top[..., 0] + np.log(np.sum(np.exp(terms - top), axis=-1))
    return _scalar(-log_lik / paths.shape[-2])


def correct_candidate(
    paths: Any, weights: Any, p0: Any, future: Any, max_angle_deg: float = 40.0
) -> Any:
    r"""Index of the candidate that counts as "correct" for the Brier score and calibration.

    The closest candidate, by modified Hausdorff distance to the true future, among those
    that head the right way:

    .. math::

        A = \{\, j : w_j > 0,\ \theta_j < \theta_{\max} \,\}, \qquad
        j^* = \begin{cases}
            \operatorname*{arg\,min}_{j \in A} \mathrm{MHD}(\mathrm{paths}_j,
            \mathrm{future}) & A \neq \emptyset \\
            -1 & A = \emptyset,
        \end{cases}

    with :math:`\theta_j` the heading error of the candidate's end point seen from
    :math:`p_0` (exactly the angle test of :func:`classification_accuracy`, strict
    ``<``), ``MHD`` as in :func:`modified_hausdorff` and the first index on ties. ``-1``
    means that no candidate is correct: every candidate then counts as wrong.

    This is the method-agnostic definition (the lowest-MHD candidate); the alternative (the
    candidate whose next atom matches the atom sequence of the true future) needs the test
    track's segmentation into atoms, which a method-agnostic metric does not have. The angle
    gate keeps a candidate that merely lies close to a short future (e.g. a pedestrian
    waiting at the curb) from being counted correct while heading elsewhere. With this definition a single-candidate method (weight 1) gets
    ``brier_score = 1 - hit`` (0 when its path is correct, 1 when not), with
    ``hit = [theta < max_angle_deg]``, and its calibration pairs are ``(1.0, hit)``: all
    in the last bin.

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
    weights : (..., J) array-like
        Non-negative, positive sum per case; zero-weight candidates are never correct.
    p0 : (..., 2) array-like
        Last observed position.
    future : (..., H', 2) array-like
        True future (``H'`` may differ from ``H``).
    max_angle_deg : float, default 40.0
        Heading threshold in degrees, ``0 < max_angle_deg <= 180``.

    Returns
    -------
    index : int or (...) int64 array
        In ``[-1, J)``; a Python ``int`` for a single case.
    """
    paths, w, p0, future, max_angle_deg = _heading_inputs(
        paths, weights, p0, future, max_angle_deg, "max_angle_deg"
    )
    ok = (w > 0) & (_heading_errors(paths, p0, future) < max_angle_deg)  # (..., J)
    # the first candidate that passes, or -1; the MHD only decides between two or more
    idx = np.where(ok.any(axis=-1), np.argmax(ok, axis=-1), -1).astype(np.int64)
    several = ok.sum(axis=-1) > 1  # (...)
    if several.any():
        mhd = np.where(ok[several], _mhd(paths[several], future[several][:, None]), np.inf)
        idx[several] = np.argmin(mhd, axis=-1)  # (n_several,)
    return int(idx) if idx.ndim == 0 else idx


def _correct_index(correct: Any, batch: tuple, n_cand: int) -> np.ndarray:
    """Validate ``correct : (...)`` integers in ``[-1, J)``."""
    c = np.asarray(correct)
    if c.dtype.kind not in "iu" and not (
        c.dtype.kind == "f" and np.all(np.isfinite(c)) and np.all(c == np.round(c))
    ):
        raise DataError(f"correct must hold integer indices, got {correct!r}")
    c = c.astype(np.int64)
    if c.shape != batch:
        raise DataError(f"correct has shape {c.shape}, expected {batch} to match weights")
    if np.any((c < -1) | (c >= n_cand)):
        bad = tuple(int(i) for i in np.argwhere((c < -1) | (c >= n_cand))[0])
        raise DataError(
            f"correct must be in [-1, {n_cand}) (J = {n_cand}); correct[{bad}] = {int(c[bad])}"
        )
    return c


def candidate_hits(weights: Any, correct: Any) -> np.ndarray:
    r"""Hit indicator of every candidate: :math:`\mathrm{hit}_j = [j = j^*]`.

    Pool ``(weights, candidate_hits(weights, correct))`` over cases for
    :func:`calibration_bins` and :func:`expected_calibration_error`: every candidate's
    (normalised) weight is a confidence, and it is a hit iff it is the correct candidate.
    With ``correct = -1`` no candidate is a hit.

    Parameters
    ----------
    weights : (..., J) array-like
        Validated as elsewhere (non-negative, positive sum); only ``J`` is used.
    correct : int or (...) int array-like
        From :func:`correct_candidate`, in ``[-1, J)``.

    Returns
    -------
    hits : (..., J) bool array
    """
    w = _normalised_weights(_to_numpy(weights, "weights"))
    c = _correct_index(correct, w.shape[:-1], w.shape[-1])
    return np.arange(w.shape[-1]) == c[..., None]


def brier_score(weights: Any, correct: Any) -> Any:
    r"""Brier score of the candidate weights against the correct candidate (Brier 1950).

    .. math::

        \mathrm{BS} = \sum_{j=1}^{J} \bigl(w_j - [j = j^*]\bigr)^2 \in [0, 2],
        \qquad w_j = \mathrm{weights}_j / \textstyle\sum_k \mathrm{weights}_k ,

    the multi-class Brier score with the candidates as classes; :math:`j^*` from
    :func:`correct_candidate`. With ``correct = -1`` (no correct candidate) it is
    :math:`\sum_j w_j^2`. Lower is better: 0 when all the weight is on the correct
    candidate, 2 when all of it is on one wrong candidate while another one is correct, 1
    when it is all on one candidate and none is correct. For ``J = 1`` it is ``1 - hit``.

    Parameters
    ----------
    weights : (..., J) array-like
        Non-negative, positive sum per case (normalised here).
    correct : int or (...) int array-like
        In ``[-1, J)``.

    Returns
    -------
    brier : (...) float
    """
    w = _normalised_weights(_to_numpy(weights, "weights"))
    hits = np.arange(w.shape[-1]) == _correct_index(correct, w.shape[:-1], w.shape[-1])[..., None]
    return _scalar(np.sum((w - hits) ** 2, axis=-1))


class CalibrationBins(NamedTuple):
    """Equal-width reliability bins on ``[0, 1]`` (see :func:`calibration_bins`).

    Attributes
    ----------
    confidence : (n_bins,) float array
        Mean confidence of the pairs in each bin (NaN for an empty bin).
    accuracy : (n_bins,) float array
        Fraction of hits in each bin (NaN for an empty bin).
    count : (n_bins,) int array
        Number of pairs in each bin.
    """

    confidence: np.ndarray
    accuracy: np.ndarray
    count: np.ndarray


def _calibration_inputs(confidences: Any, hits: Any, n_bins: int) -> tuple[np.ndarray, ...]:
    conf = _to_numpy(confidences, "confidences").ravel()
    h = _to_numpy(hits, "hits").ravel()
    if conf.size == 0:
        raise DataError("confidences is empty; calibration needs at least one pair")
    if h.shape != conf.shape:
        raise DataError(
            f"hits has {h.size} values, expected {conf.size} to match confidences "
            f"(shapes {np.shape(hits)} and {np.shape(confidences)})"
        )
    if np.any((conf < 0) | (conf > 1)):
        bad = int(np.argmax((conf < 0) | (conf > 1)))
        raise DataError(
            f"confidences must lie in [0, 1]; flat index {bad} is {float(conf[bad])!r}"
        )
    if np.any((h != 0) & (h != 1)):
        bad = int(np.argmax((h != 0) & (h != 1)))
        raise DataError(f"hits must be 0/1 or bool; flat index {bad} is {float(h[bad])!r}")
    if isinstance(n_bins, bool) or int(n_bins) != n_bins or n_bins < 1:
        raise ParameterError(f"n_bins must be a positive integer, got {n_bins!r}")
    n_bins = int(n_bins)
    idx = np.minimum((conf * n_bins).astype(np.int64), n_bins - 1)
    return conf, h, idx, n_bins


def calibration_bins(confidences: Any, hits: Any, n_bins: int = 10) -> CalibrationBins:
    r"""Reliability-diagram bins of pooled (confidence, hit) pairs.

    The pairs are pooled over cases and candidates: every candidate's normalised weight is
    a confidence, its hit is 1 iff it is the correct candidate of its case
    (:func:`candidate_hits`). The ``n_bins`` equal-width bins are
    :math:`B_b = [b/n, (b+1)/n)` for :math:`b < n - 1` and :math:`B_{n-1} = [(n-1)/n, 1]`
    (a confidence of exactly 1 goes into the last bin), and

    .. math::

        n_b = |B_b|, \qquad
        \mathrm{conf}_b = \frac{1}{n_b} \sum_{i \in B_b} c_i, \qquad
        \mathrm{acc}_b = \frac{1}{n_b} \sum_{i \in B_b} \mathrm{hit}_i .

    Every pair given is counted: drop padded candidates (weight 0 that are not real
    candidates) before pooling, since they would add ``(0, 0)`` pairs to the first bin.

    Parameters
    ----------
    confidences : (N,) array-like
        In ``[0, 1]`` (any shape; flattened).
    hits : (N,) array-like of bool or 0/1
        Same number of values as ``confidences``.
    n_bins : int, default 10

    Returns
    -------
    CalibrationBins
        ``(confidence, accuracy, count)``, each ``(n_bins,)``; bin edges are
        ``numpy.linspace(0, 1, n_bins + 1)``.
    """
    conf, h, idx, n_bins = _calibration_inputs(confidences, hits, n_bins)
    count = np.bincount(idx, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_conf = np.bincount(idx, weights=conf, minlength=n_bins) / count
        acc = np.bincount(idx, weights=h, minlength=n_bins) / count
    return CalibrationBins(confidence=mean_conf, accuracy=acc, count=count)


def expected_calibration_error(confidences: Any, hits: Any, n_bins: int = 10) -> float:
    r"""Expected calibration error of pooled (confidence, hit) pairs (Guo et al. 2017).

    .. math::

        \mathrm{ECE} = \sum_{b:\ n_b > 0} \frac{n_b}{N}\,
        \bigl|\mathrm{acc}_b - \mathrm{conf}_b\bigr| \in [0, 1],

    with the equal-width bins of :func:`calibration_bins` and :math:`N` pairs in all.
    0 means calibrated: among candidates given weight about ``c``, a fraction ``c`` is
    correct. A single-candidate method has all its pairs at confidence 1, so its ECE is
    ``1 - hit rate``.

    Parameters
    ----------
    confidences : (N,) array-like
        In ``[0, 1]``.
    hits : (N,) array-like of bool or 0/1
    n_bins : int, default 10

    Returns
    -------
    ece : float
    """
    b = calibration_bins(confidences, hits, n_bins)
    full = b.count > 0
    gap = np.abs(b.accuracy[full] - b.confidence[full])
    return float(np.sum(b.count[full] * gap) / b.count.sum())


def brier_min_fde(paths: Any, weights: Any, future: Any) -> Any:
    r"""Argoverse 2's brier-minFDE: minFDE plus the squared miss of its probability.

    .. math::

        j^* = \operatorname*{arg\,min}_{j:\ w_j > 0} \mathrm{FDE}_j
        \ \text{(the first one on ties)}, \qquad
        \mathrm{brier\text{-}minFDE} = \mathrm{FDE}_{j^*} + (1 - w_{j^*})^2,

    with :math:`\mathrm{FDE}_j = \lVert \mathrm{paths}_{j,H} - \mathrm{future}_H \rVert`
    and :math:`w` the normalised weights. Unlike :func:`min_ade_fde` the candidate is
    chosen by its final (not average) error, as in Argoverse 2. The penalty is in
    ``[0, 1)`` and is added to metres; a single-candidate method gets exactly its FDE.

    Parameters
    ----------
    paths : (..., J, H, 2) array-like
    weights : (..., J) array-like
        Non-negative, positive sum per case; zero-weight candidates are excluded.
    future : (..., H, 2) array-like
        Same horizon ``H`` as ``paths``.

    Returns
    -------
    brier_min_fde : (...) float
    """
    w, _, fde = _set_errors(paths, weights, future)
    idx = np.argmin(np.where(w > 0, fde, np.inf), axis=-1)[..., None]
    p = np.take_along_axis(w, idx, axis=-1)[..., 0]
    return _scalar(np.take_along_axis(fde, idx, axis=-1)[..., 0] + (1.0 - p) ** 2)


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
        raise DataError(f"values must be 1-D (N,), got shape {x.shape}")
    if x.size == 0:
        raise DataError("values is empty; a confidence interval needs at least one value")
    level = float(level)
    if not (0.0 < level < 1.0):
        raise ParameterError(f"level must be in (0, 1), got {level!r}")
    if isinstance(n_boot, bool) or int(n_boot) != n_boot or n_boot < 1:
        raise ParameterError(f"n_boot must be a positive integer, got {n_boot!r}")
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


def paired_difference(
    a: Any, b: Any, clusters: Any, level: float = 0.95, n_boot: int = 2000,
    seed: int | None = 0
) -> dict:
    r"""Mean paired difference ``a - b`` with a cluster bootstrap confidence interval.

    ``a_i`` and ``b_i`` are two methods' values on the same case ``i``; cases of the same
    cluster ``g(i)`` (the same track: its windows overlap and are not independent) are
    resampled together. With ``d_i = a_i - b_i``, ``S_g = \sum_{g(i) = g} d_i`` and ``n_g``
    the cases of cluster ``g``, the statistic is the mean over cases

    .. math::

        \bar d = \frac{\sum_g S_g}{\sum_g n_g},

    and the interval is the percentile interval of :math:`\bar d` over ``n_boot`` resamples of
    the clusters with replacement (``scipy.stats.bootstrap`` with the paired samples
    ``(S_g, n_g)``), which keeps the dependence within a track.

    Parameters
    ----------
    a, b : (N,) array-like, finite
    clusters : (N,) array-like of hashable cluster labels (e.g. track ids)
    level : float, confidence level; n_boot : int, resamples; seed : int or None

    Returns
    -------
    dict
        ``{"diff": float, "ci95": [lo, hi], "n": N, "n_clusters": G}`` (JSON-ready; the key
        is ``"ci95"`` whatever ``level`` is). With a single cluster the interval is
        ``[diff, diff]``.
    """
    from scipy import stats

    a = _to_numpy(a, "a")
    b = _to_numpy(b, "b")
    if a.ndim != 1 or a.shape != b.shape:
        raise DataError(f"a and b must be 1-D of the same length, got {a.shape} and {b.shape}")
    if a.size == 0:
        raise DataError("a and b are empty; a paired difference needs at least one case")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise DataError("a and b must be finite")
    labels = np.asarray(clusters)
    if labels.shape != a.shape:
        raise DataError(f"clusters must have shape {a.shape}, got {labels.shape}")
    level = float(level)
    if not (0.0 < level < 1.0):
        raise ParameterError(f"level must be in (0, 1), got {level!r}")
    _, g = np.unique(labels.astype(str), return_inverse=True)
    d = a - b
    sums = np.bincount(g, weights=d)
    counts = np.bincount(g).astype(np.float64)
    diff = float(d.mean())
    out = {"diff": diff, "ci95": [diff, diff], "n": int(d.size), "n_clusters": int(sums.size)}
    if sums.size < 2 or np.allclose(d, d[0]):
        return out
    res = stats.bootstrap((sums, counts), lambda s, n, axis=-1: s.sum(axis) / n.sum(axis),
                          paired=True, vectorized=True, n_resamples=int(n_boot),
                          confidence_level=level, method="percentile",
                          random_state=np.random.default_rng(seed))
    out["ci95"] = [float(res.confidence_interval.low), float(res.confidence_interval.high)]
    return out
