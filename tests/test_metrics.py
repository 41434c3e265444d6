"""Tests of bayes_casnsc.evaluation.metrics against values computed by hand on small cases."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from bayes_casnsc.evaluation import metrics
from bayes_casnsc.evaluation.metrics import (
    CalibrationBins,
    ade_fde,
    bootstrap_ci,
    brier_min_fde,
    brier_score,
    calibration_bins,
    candidate_hits,
    classification_accuracy,
    correct_candidate,
    expected_calibration_error,
    min_ade_fde,
    mixture_nll,
    modified_hausdorff,
    most_likely_ade_fde,
    prediction_auc,
    summarize,
    weighted_mhd,
)


def _unit(deg: float) -> list[float]:
    return [math.cos(math.radians(deg)), math.sin(math.radians(deg))]


def _polygon_disc_area(r: float, quad_segs: int = 16) -> float:
    # shapely's buffer of a point is the regular n-gon (n = 4 * quad_segs) inscribed in the
    # circle: n triangles of area r^2 sin(2 pi / n) / 2.
    n = 4 * quad_segs
    return n / 2 * r**2 * math.sin(2 * math.pi / n)


def _straight(length: float, n: int = 5, y: float = 0.0, x0: float = 0.0) -> np.ndarray:
    return np.stack([np.linspace(x0, x0 + length, n), np.full(n, y)], axis=-1)


def test_all_exported():
    assert set(metrics.__all__) == {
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
    }


# ----------------------------------------------------------------------------------------
# classification accuracy
# ----------------------------------------------------------------------------------------

P0 = np.zeros(2)
FUTURE_EAST = np.array([[5.0, 0.0], [10.0, 0.0]])  # true heading 0 deg


def test_accuracy_weighted_two_candidates():
    # candidate 0 ends at (1, 0): 0 deg -> correct; candidate 1 ends at (0, 1): 90 deg -> wrong
    paths = np.array([[[0.5, 0.0], [1.0, 0.0]], [[0.0, 0.5], [0.0, 1.0]]])
    # 100 * (0.25 * 1 + 0.75 * 0) = 25
    assert classification_accuracy(paths, [0.25, 0.75], P0, FUTURE_EAST) == pytest.approx(25.0)
    # 100 * (0.75 * 1 + 0.25 * 0) = 75
    assert classification_accuracy(paths, [0.75, 0.25], P0, FUTURE_EAST) == pytest.approx(75.0)
    # unnormalised (1, 3) -> (0.25, 0.75) -> 25
    assert classification_accuracy(paths, [1.0, 3.0], P0, FUTURE_EAST) == pytest.approx(25.0)


def test_accuracy_39_and_41_degrees():
    # candidate ends at 39 deg and 41 deg from the true heading, equal weights
    paths = np.array([[_unit(39.0)], [_unit(41.0)]]) * 3.0  # (J=2, H=1, 2)
    w = [1.0, 1.0]
    # threshold 40: only 39 < 40 -> 100 * 0.5 = 50
    assert classification_accuracy(paths, w, P0, FUTURE_EAST) == pytest.approx(50.0)
    assert classification_accuracy(paths, w, P0, FUTURE_EAST, threshold_deg=42) == pytest.approx(
        100
    )
    assert classification_accuracy(paths, w, P0, FUTURE_EAST, threshold_deg=38) == pytest.approx(0)
    # the angle is unsigned: -39 and -41 deg behave the same
    mirrored = paths * np.array([1.0, -1.0])
    assert classification_accuracy(mirrored, w, P0, FUTURE_EAST) == pytest.approx(50.0)


def test_accuracy_threshold_is_strict():
    # candidate at exactly 90 deg (atan2(1, 0) = pi/2 exactly): 90 < 90 is false
    paths = np.array([[[0.0, 2.0]]])
    assert classification_accuracy(paths, [1.0], P0, FUTURE_EAST, threshold_deg=90.0) == 0.0
    assert classification_accuracy(paths, [1.0], P0, FUTURE_EAST, threshold_deg=91.0) == 100.0


def test_accuracy_measured_from_p0():
    # p0 = (5, 5), truth ends at (5, 10): heading +y. Candidate ends at (6, 6): displacement
    # (1, 1) -> 45 deg from +y. Measured from the origin instead it would be ~0 deg.
    p0 = np.array([5.0, 5.0])
    future = np.array([[5.0, 10.0]])
    paths = np.array([[[6.0, 6.0]]])
    assert classification_accuracy(paths, [1.0], p0, future, threshold_deg=40) == 0.0
    assert classification_accuracy(paths, [1.0], p0, future, threshold_deg=50) == 100.0


def test_accuracy_zero_displacements():
    stay = np.array([[0.0, 0.0]])
    moving = np.array([[[1.0, 0.0]]])
    standing = np.array([[[0.0, 0.0]]])
    # candidate stands still, truth moves -> 180 deg -> wrong even with threshold 180
    assert classification_accuracy(standing, [1.0], P0, FUTURE_EAST, threshold_deg=180) == 0.0
    # truth stands still, candidate moves -> 180 deg -> wrong
    assert classification_accuracy(moving, [1.0], P0, stay, threshold_deg=180) == 0.0
    # both stand still -> 0 deg -> correct
    assert classification_accuracy(standing, [1.0], P0, stay) == 100.0


def test_accuracy_ignores_padded_candidates_and_future_length():
    # candidate 1 (weight 0) points the right way but is padding: 100 * (1 * 0 + 0 * 1) = 0
    paths = np.array([[[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]], [[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]])
    future = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0], [5.0, 0.0]])  # H' = 5
    assert classification_accuracy(paths, [1.0, 0.0], P0, future) == 0.0


# ----------------------------------------------------------------------------------------
# modified Hausdorff distance
# ----------------------------------------------------------------------------------------


def test_mhd_parallel_segments():
    # every point of either segment is exactly 1 m from its nearest point on the other
    a = _straight(2.0, 3, y=0.0)
    b = _straight(2.0, 3, y=1.0)
    assert modified_hausdorff(a, b) == pytest.approx(1.0)


def test_mhd_asymmetric_directed_distances():
    # A = {(0,0), (1,0)}, B = {(0,0), (0,4)}
    # |a1-b1| = 0, |a1-b2| = 4, |a2-b1| = 1, |a2-b2| = sqrt(17)
    # d(A,B) = (min(0,4) + min(1,sqrt17)) / 2 = (0 + 1) / 2 = 0.5
    # d(B,A) = (min(0,1) + min(4,sqrt17)) / 2 = (0 + 4) / 2 = 2.0
    # MHD = max(0.5, 2.0) = 2.0 (the classical Hausdorff distance would be 4)
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 0.0], [0.0, 4.0]])
    assert modified_hausdorff(a, b) == pytest.approx(2.0)
    assert modified_hausdorff(b, a) == pytest.approx(2.0)
    # sets of different sizes: A = {(0,0)}, B = {(0,0), (3,0)}
    # d(A,B) = 0, d(B,A) = (0 + 3) / 2 = 1.5 -> 1.5
    assert modified_hausdorff([[0.0, 0.0]], [[0.0, 0.0], [3.0, 0.0]]) == pytest.approx(1.5)


def test_mhd_agrees_with_scipy_cdist():
    from scipy.spatial.distance import cdist

    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 50, 2)).cumsum(1) + 512345.0  # far from the origin, too
    b = rng.normal(size=(30, 2)).cumsum(0) + 512345.0
    out = modified_hausdorff(a, np.broadcast_to(b, (4, 30, 2)))
    for j in range(4):
        d = cdist(a[j], b)  # (50, 30) Euclidean distances
        assert out[j] == pytest.approx(max(d.min(1).mean(), d.min(0).mean()), rel=0, abs=1e-12)


def test_mhd_of_a_large_batch_is_each_case_on_its_own():
    # a batch of many cases runs in blocks (metrics._MHD_BLOCK_PAIRS): the same numbers, bit
    # for bit, as each case alone, with the future broadcast over the candidates
    rng = np.random.default_rng(5)
    a = rng.normal(size=(300, 2, 50, 2)).cumsum(2)
    b = rng.normal(size=(300, 1, 40, 2)).cumsum(2)
    out = metrics._mhd(a, b)
    assert out.shape == (300, 2) and 300 * 2 * 50 * 40 > metrics._MHD_BLOCK_PAIRS
    for n in range(0, 300, 7):
        for j in range(2):
            assert out[n, j] == modified_hausdorff(a[n, j], b[n, 0])


def test_mhd_batch_and_order_invariance():
    a = np.array([[[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]])
    b = np.array([[[0.0, 4.0], [0.0, 0.0]], [[0.0, 1.0], [2.0, 1.0]]])
    out = modified_hausdorff(a, b)
    assert out.shape == (2,)
    np.testing.assert_allclose(out, [2.0, 1.0])


def test_weighted_mhd():
    future = _straight(3.0, 4)
    near = future.copy()  # MHD 0
    far = future + np.array([0.0, 2.0])  # parallel, offset 2 -> MHD 2
    padding = future + 100.0  # weight 0: must not count
    paths = np.stack([near, far, padding])
    # weights (3, 1, 0) -> (0.75, 0.25, 0): 0.75 * 0 + 0.25 * 2 = 0.5
    assert weighted_mhd(paths, [3.0, 1.0, 0.0], future) == pytest.approx(0.5)
    # the future may have a different number of points: dense = x in {0, 0.5, ..., 3}, y = 0
    # near: d(near, dense) = 0; d(dense, near) = 3 midpoints * 0.5 / 7 = 3/14 -> MHD 3/14
    # far:  d(far, dense) = 2; d(dense, far) = (4 * 2 + 3 * sqrt(0.5^2 + 2^2)) / 7
    #       = (8 + 3 sqrt(4.25)) / 7 = 2.02638 -> MHD 2.02638
    # weighted: 0.75 * 3/14 + 0.25 * 2.02638 = 0.16071 + 0.50660 = 0.66731
    dense = _straight(3.0, 7)
    expected = 0.75 * 3 / 14 + 0.25 * (8 + 3 * math.sqrt(4.25)) / 7
    assert weighted_mhd(paths, [3.0, 1.0, 0.0], dense) == pytest.approx(expected)


# ----------------------------------------------------------------------------------------
# prediction AUC
# ----------------------------------------------------------------------------------------


def test_auc_straight_path_is_a_stadium():
    # L = 4, std 0.5, n_sigma 2 -> r = 1: stadium = rectangle L x 2r + one disc
    # exact for the 64-gon discs (they have vertices at +-90 deg, so the rectangle is exact):
    # 4 * 2 + 32 * sin(pi / 32) = 8 + 3.13655 = 11.13655; the true disc would give 8 + pi
    L, r = 4.0, 1.0
    paths = _straight(L, 5)[None]
    std = np.full((1, 5), 0.5)
    area = prediction_auc(paths, std, [1.0])
    assert area == pytest.approx(L * 2 * r + _polygon_disc_area(r), rel=1e-9)
    assert area == pytest.approx(L * 2 * r + math.pi * r**2, rel=1e-2)


def test_auc_single_point_and_zero_radius():
    # H = 1: a single disc of radius 2 * 0.75 = 1.5
    assert prediction_auc([[[1.0, 2.0]]], [[0.75]], [1.0]) == pytest.approx(
        _polygon_disc_area(1.5), rel=1e-9
    )
    # radius 0 everywhere: hulls of two points are segments -> area 0
    assert prediction_auc(_straight(4.0)[None], np.zeros((1, 5)), [1.0]) == 0.0
    assert prediction_auc(_straight(4.0)[None], np.ones((1, 5)), [1.0], n_sigma=0.0) == 0.0


def test_auc_point_to_disc_cone():
    # (0,0) with r = 0 and (2,0) with r = 1: the hull of a point and a disc (an ice-cream cone)
    # tangent length t = sqrt(d^2 - r^2) = sqrt(3); kite = 2 * (r t / 2) = sqrt(3)
    # the kite covers the angle 2 acos(r/d) = 2 pi/3 at the centre; the rest of the disc is a
    # sector of angle 4 pi/3 with area r^2 (4 pi/3) / 2 = 2 pi/3 -> total sqrt(3) + 2 pi/3
    # (if the radius-0 end were an empty disc the area would only be pi)
    paths = np.array([[[0.0, 0.0], [2.0, 0.0]]])
    std = np.array([[0.0, 0.5]])
    assert prediction_auc(paths, std, [1.0]) == pytest.approx(
        math.sqrt(3) + 2 * math.pi / 3, rel=1e-2
    )


def test_auc_low_weight_candidate_dropped():
    one = _straight(4.0)
    other = _straight(4.0, y=10.0)  # far away, disjoint from `one`
    paths = np.stack([one, other])
    std = np.full((2, 5), 0.5)
    single = 8 + _polygon_disc_area(1.0)  # as in the stadium test
    # weight 0.005 / 1.0 < 1 % -> dropped
    assert prediction_auc(paths, std, [0.995, 0.005]) == pytest.approx(single, rel=1e-9)
    # weight 0.02 >= 1 % -> kept; disjoint -> twice the area
    assert prediction_auc(paths, std, [0.98, 0.02]) == pytest.approx(2 * single, rel=1e-9)
    # with min_weight_frac = 0.5, (0.6, 0.4) keeps only the first
    assert prediction_auc(paths, std, [0.6, 0.4], min_weight_frac=0.5) == pytest.approx(single)
    # min_weight_frac = 0 still ignores weight-0 padding
    assert prediction_auc(paths, std, [1.0, 0.0], min_weight_frac=0.0) == pytest.approx(single)


def test_auc_identical_candidates_counted_once():
    one = _straight(4.0)
    std = np.full((1, 5), 0.5)
    single = prediction_auc(one[None], std, [1.0])
    double = prediction_auc(np.stack([one, one]), np.concatenate([std, std]), [0.5, 0.5])
    assert double == pytest.approx(single, rel=1e-9)


def test_auc_resolution_converges_to_circle():
    paths = np.array([[[0.0, 0.0]]])
    coarse = prediction_auc(paths, [[0.5]], [1.0], resolution=2)  # octagon: 2 sqrt(2)
    fine = prediction_auc(paths, [[0.5]], [1.0], resolution=64)
    assert coarse == pytest.approx(2 * math.sqrt(2), rel=1e-9)
    assert fine == pytest.approx(math.pi, rel=1e-3)


# ----------------------------------------------------------------------------------------
# ADE / FDE
# ----------------------------------------------------------------------------------------


def test_ade_fde_shifted_path():
    future = _straight(3.0, 4)
    # shifted by (3, 4): every error is 5
    ade, fde = ade_fde(future + np.array([3.0, 4.0]), future)
    assert ade == pytest.approx(5.0)
    assert fde == pytest.approx(5.0)
    # diverging: errors (0, 1, 2, 3) -> ADE 1.5, FDE 3
    path = future + np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0], [0.0, 3.0]])
    ade, fde = ade_fde(path, future)
    assert ade == pytest.approx(1.5)
    assert fde == pytest.approx(3.0)


def test_ade_fde_horizon_mismatch():
    with pytest.raises(ValueError, match="future"):
        ade_fde(_straight(3.0, 4), _straight(3.0, 5))


FUT = _straight(3.0, 4)  # (0,0) (1,0) (2,0) (3,0)
# A: exact except the last point, displaced by 3: errors (0,0,0,3) -> ADE 0.75, FDE 3
CAND_A = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 3.0]])
# B: constant offset 1: errors (1,1,1,1) -> ADE 1, FDE 1
CAND_B = FUT + np.array([0.0, 1.0])
# C: constant offset 2: ADE 2, FDE 2
CAND_C = FUT + np.array([0.0, 2.0])


def test_most_likely_picks_highest_weight():
    paths = np.stack([CAND_A, CAND_B, CAND_C])
    assert most_likely_ade_fde(paths, [0.2, 0.5, 0.3], FUT) == pytest.approx((1.0, 1.0))
    assert most_likely_ade_fde(paths, [0.2, 0.3, 0.5], FUT) == pytest.approx((2.0, 2.0))
    # tie between A and C -> the first one (A)
    assert most_likely_ade_fde(paths, [0.4, 0.2, 0.4], FUT) == pytest.approx((0.75, 3.0))


def test_min_ade_fde_same_candidate_and_padding():
    # min ADE is A (0.75) -> FDE of A (3), NOT min FDE over candidates (1, from B)
    paths = np.stack([CAND_A, CAND_B, CAND_C])
    assert min_ade_fde(paths, [0.1, 0.1, 0.8], FUT) == pytest.approx((0.75, 3.0))
    # a perfect padded candidate (weight 0) must be ignored
    padded = np.stack([CAND_B, FUT, CAND_C])
    assert min_ade_fde(padded, [0.5, 0.0, 0.5], FUT) == pytest.approx((1.0, 1.0))
    assert most_likely_ade_fde(padded, [0.0, 0.0, 1.0], FUT) == pytest.approx((2.0, 2.0))


# ----------------------------------------------------------------------------------------
# batching and torch inputs
# ----------------------------------------------------------------------------------------


def _random_case(rng, batch, J=3, H=4, Hf=5):
    paths = rng.normal(size=batch + (J, H, 2))
    weights = rng.uniform(0.0, 1.0, size=batch + (J,))
    weights[..., 0] = 0.0  # padding in every case
    weights[..., 1] += 0.1  # positive sum
    p0 = rng.normal(size=batch + (2,))
    future_h = rng.normal(size=batch + (H, 2))
    future_hf = rng.normal(size=batch + (Hf, 2))
    std = rng.uniform(0.0, 0.3, size=batch + (J, H))
    return paths, weights, p0, future_h, future_hf, std


@pytest.mark.parametrize("batch", [(3,), (2, 2)])
def test_batched_equals_per_case(batch):
    rng = np.random.default_rng(1)
    paths, w, p0, fut_h, fut_hf, std = _random_case(rng, batch)
    results = {
        "acc": classification_accuracy(paths, w, p0, fut_hf, threshold_deg=90.0),
        "wmhd": weighted_mhd(paths, w, fut_hf),
        "mhd": modified_hausdorff(paths[..., 0, :, :], fut_hf),
        "auc": prediction_auc(paths, std, w),
        "ml": most_likely_ade_fde(paths, w, fut_h),
        "min": min_ade_fde(paths, w, fut_h),
        "adefde": ade_fde(paths[..., 1, :, :], fut_h),
    }
    for name in ("acc", "wmhd", "mhd", "auc"):
        assert np.shape(results[name]) == batch, name
    for name in ("ml", "min", "adefde"):
        assert np.shape(results[name][0]) == batch and np.shape(results[name][1]) == batch
    for idx in np.ndindex(*batch):
        args = (paths[idx], w[idx])
        assert results["acc"][idx] == pytest.approx(
            classification_accuracy(*args, p0[idx], fut_hf[idx], threshold_deg=90.0)
        )
        assert results["wmhd"][idx] == pytest.approx(weighted_mhd(*args, fut_hf[idx]))
        assert results["mhd"][idx] == pytest.approx(modified_hausdorff(paths[idx][0], fut_hf[idx]))
        assert results["auc"][idx] == pytest.approx(prediction_auc(paths[idx], std[idx], w[idx]))
        for name, fn in (("ml", most_likely_ade_fde), ("min", min_ade_fde)):
            ade, fde = fn(*args, fut_h[idx])
            assert results[name][0][idx] == pytest.approx(ade)
            assert results[name][1][idx] == pytest.approx(fde)
        ade, fde = ade_fde(paths[idx][1], fut_h[idx])
        assert results["adefde"][0][idx] == pytest.approx(ade)
        assert results["adefde"][1][idx] == pytest.approx(fde)


def test_unbatched_returns_scalars():
    paths = np.stack([CAND_A, CAND_B])
    assert np.ndim(weighted_mhd(paths, [1.0, 1.0], FUT)) == 0
    assert np.ndim(min_ade_fde(paths, [1.0, 1.0], FUT)[0]) == 0


def test_torch_inputs():
    paths = torch.tensor(np.stack([CAND_A, CAND_B, CAND_C]), requires_grad=True)
    w = torch.tensor([0.1, 0.1, 0.8], dtype=torch.float32)
    fut = torch.tensor(FUT)
    assert min_ade_fde(paths, w, fut) == pytest.approx((0.75, 3.0))
    assert weighted_mhd(paths, w, fut) == pytest.approx(
        weighted_mhd(paths.detach().numpy(), w.numpy(), FUT)
    )
    assert classification_accuracy(paths, w, torch.zeros(2), fut) == pytest.approx(
        classification_accuracy(paths.detach().numpy(), w.numpy(), P0, FUT)
    )


# ----------------------------------------------------------------------------------------
# errors
# ----------------------------------------------------------------------------------------


def test_errors_mismatched_shapes():
    paths = np.zeros((2, 3, 4, 2))  # (B=2, J=3, H=4, 2)
    w = np.ones((2, 3))
    with pytest.raises(ValueError, match="weights"):
        weighted_mhd(paths, np.ones((2, 4)), np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="future"):
        weighted_mhd(paths, w, np.zeros((3, 4, 2)))
    with pytest.raises(ValueError, match="p0"):
        classification_accuracy(paths, w, np.zeros((3, 2)), np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="std"):
        prediction_auc(paths, np.ones((2, 3, 5)), w)
    with pytest.raises(ValueError, match="future"):
        min_ade_fde(paths, w, np.zeros((2, 5, 2)))
    with pytest.raises(ValueError, match="paths"):
        weighted_mhd(np.zeros((2, 3, 4, 3)), w, np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="^b has shape"):
        modified_hausdorff(np.zeros((2, 4, 2)), np.zeros((3, 4, 2)))
    with pytest.raises(ValueError, match="paths"):
        weighted_mhd(np.zeros((2, 3, 0, 2)), w, np.zeros((2, 4, 2)))


def test_errors_non_finite():
    paths = np.zeros((3, 4, 2))
    paths[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="paths.*NaN"):
        min_ade_fde(paths, np.ones(3), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="future"):
        weighted_mhd(np.zeros((3, 4, 2)), np.ones(3), np.full((4, 2), np.inf))
    with pytest.raises(ValueError, match="weights"):
        weighted_mhd(np.zeros((3, 4, 2)), [1.0, np.nan, 1.0], np.zeros((4, 2)))


def test_errors_weights():
    paths = np.zeros((2, 3, 4, 2))
    fut = np.zeros((2, 4, 2))
    w = np.ones((2, 3))
    w[1] = 0.0
    with pytest.raises(ValueError, match=r"sum to 0 for case \(1,\)"):
        most_likely_ade_fde(paths, w, fut)
    w = np.ones((2, 3))
    w[0, 2] = -0.5
    with pytest.raises(ValueError, match="non-negative"):
        classification_accuracy(paths, w, np.zeros((2, 2)), fut)
    with pytest.raises(TypeError, match="weights"):
        weighted_mhd(paths, [["a", "b", "c"]] * 2, fut)


def test_errors_parameters():
    paths = np.zeros((1, 2, 2))
    with pytest.raises(ValueError, match="threshold_deg"):
        classification_accuracy(paths, [1.0], P0, FUTURE_EAST, threshold_deg=0.0)
    with pytest.raises(ValueError, match="std"):
        prediction_auc(paths, [[-1.0, 1.0]], [1.0])
    with pytest.raises(ValueError, match="min_weight_frac"):
        prediction_auc(paths, [[1.0, 1.0]], [1.0], min_weight_frac=1.5)
    with pytest.raises(ValueError, match="resolution"):
        prediction_auc(paths, [[1.0, 1.0]], [1.0], resolution=0)


# ----------------------------------------------------------------------------------------
# mixture NLL
# ----------------------------------------------------------------------------------------

LOG_2PI = math.log(2 * math.pi)


def test_nll_single_gaussian_by_hand():
    # J = 1, H = 2, std 1: step 1 on the mean, step 2 off by (3, 4) (|e|^2 = 25)
    # log N = -log(2 pi) - |e|^2 / 2 per step; NLL = (2 log(2 pi) + 12.5) / 2
    paths = np.array([[[0.0, 0.0], [1.0, 1.0]]])
    fut = np.array([[0.0, 0.0], [4.0, 5.0]])
    assert mixture_nll(paths, np.ones((1, 2)), [1.0], fut) == pytest.approx(LOG_2PI + 6.25)
    # std 2: log(2 pi 4) per step, |e|^2 / 8 = 3.125 at step 2
    want = (2 * math.log(8 * math.pi) + 3.125) / 2
    assert mixture_nll(paths, np.full((1, 2), 2.0), [1.0], fut) == pytest.approx(want)


def test_nll_two_equal_candidates_and_zero_weight():
    # two candidates, one on the future (log p = -log 2 pi per step), one far away (exp -> 0):
    # NLL = -(log 0.5 + H * (-log 2 pi)) / H with H = 1
    paths = np.array([[[0.0, 0.0]], [[100.0, 0.0]]])
    fut = np.array([[0.0, 0.0]])
    assert mixture_nll(paths, np.ones((2, 1)), [0.5, 0.5], fut) == pytest.approx(
        LOG_2PI + math.log(2)
    )
    # the far candidate with weight 0 drops out entirely (and a padded one never matters)
    assert mixture_nll(paths, np.ones((2, 1)), [1.0, 0.0], fut) == pytest.approx(LOG_2PI)
    # with all the weight on the far candidate: 100^2 / 2 + log 2 pi (no underflow to inf)
    assert mixture_nll(paths, np.ones((2, 1)), [0.0, 1.0], fut) == pytest.approx(
        LOG_2PI + 5000.0
    )
    # a mixture of two candidates equidistant from the future equals one of them
    sym = np.array([[[1.0, 0.0]], [[-1.0, 0.0]]])
    assert mixture_nll(sym, np.ones((2, 1)), [0.3, 0.7], fut) == pytest.approx(LOG_2PI + 0.5)


def test_nll_std_floor_and_unnormalised_weights():
    paths = np.array([[[0.0, 0.0], [1.0, 0.0]]])
    fut = np.array([[0.0, 0.0], [1.0, 0.1]])
    std = np.array([[0.0, 0.05]])  # both floored to 0.1
    # per step: log(2 pi 0.01); step 2: 0.01 / (2 * 0.01) = 0.5
    want = math.log(2 * math.pi * 0.01) + 0.25
    assert mixture_nll(paths, std, [1.0], fut) == pytest.approx(want)
    assert mixture_nll(paths, std, [3.0], fut) == pytest.approx(want)  # normalised
    # a smaller floor makes the on-mean step more likely (lower NLL)
    assert mixture_nll(paths, std + 0.01, [1.0], fut, min_std=0.01) < want


def test_nll_extreme_distances_stay_finite():
    paths = np.array([[[0.0, 0.0]], [[1.0, 0.0]]])
    fut = np.array([[1e4, 0.0]])
    nll = mixture_nll(paths, np.full((2, 1), 0.1), [0.5, 0.5], fut)
    # dominated by the nearer candidate: log(2 pi 0.01) + (1e4 - 1)^2 / 0.02 - log 0.5
    want = math.log(2 * math.pi * 0.01) + (1e4 - 1) ** 2 / 0.02 - math.log(0.5)
    assert np.isfinite(nll) and nll == pytest.approx(want, rel=1e-12)


def test_nll_batched():
    rng = np.random.default_rng(0)
    paths = rng.normal(size=(3, 4, 5, 2))
    std = rng.uniform(0.0, 1.0, size=(3, 4, 5))
    w = rng.uniform(0.0, 1.0, size=(3, 4))
    fut = rng.normal(size=(3, 5, 2))
    out = mixture_nll(paths, std, w, fut)
    assert out.shape == (3,)
    for i in range(3):
        assert out[i] == pytest.approx(mixture_nll(paths[i], std[i], w[i], fut[i]))
        # direct (unstable but fine here) formula
        s2 = np.maximum(std[i], 0.1) ** 2
        dens = np.prod(
            np.exp(-np.sum((paths[i] - fut[i]) ** 2, -1) / (2 * s2)) / (2 * np.pi * s2), axis=-1
        )
        assert out[i] == pytest.approx(-np.log(np.sum(w[i] / w[i].sum() * dens)) / 5)


def test_nll_errors():
    paths = np.zeros((2, 3, 2))
    fut = np.zeros((3, 2))
    with pytest.raises(ValueError, match="std has shape"):
        mixture_nll(paths, np.ones((2, 2)), [1.0, 1.0], fut)
    with pytest.raises(ValueError, match="std must be non-negative"):
        mixture_nll(paths, -np.ones((2, 3)), [1.0, 1.0], fut)
    with pytest.raises(ValueError, match="std contains NaN"):
        mixture_nll(paths, np.full((2, 3), np.nan), [1.0, 1.0], fut)
    with pytest.raises(ValueError, match="future"):
        mixture_nll(paths, np.ones((2, 3)), [1.0, 1.0], np.zeros((4, 2)))
    with pytest.raises(ValueError, match="min_std"):
        mixture_nll(paths, np.ones((2, 3)), [1.0, 1.0], fut, min_std=0.0)
    with pytest.raises(ValueError, match="sum to 0"):
        mixture_nll(paths, np.ones((2, 3)), [0.0, 0.0], fut)
    with pytest.raises(ValueError, match="weights has shape"):
        mixture_nll(paths, np.ones((2, 3)), [1.0], fut)


# ----------------------------------------------------------------------------------------
# correct candidate, Brier score, calibration
# ----------------------------------------------------------------------------------------

# true future east, 5 points along x to (4, 0)
FUT5 = _straight(4.0)
EAST_NEAR = _straight(4.0, y=0.5)  # MHD 0.5, heading atan(0.5 / 4) = 7.1 deg
EAST_FAR = _straight(4.0, y=1.5)  # MHD 1.5, heading 20.6 deg
NORTH = np.stack([np.zeros(5), np.linspace(0.0, 1.0, 5)], -1)  # heading 90 deg


def test_correct_candidate_lowest_mhd_with_angle_gate():
    paths = np.stack([EAST_FAR, EAST_NEAR, NORTH])
    assert correct_candidate(paths, [1.0, 1.0, 1.0], P0, FUT5) == 1
    assert isinstance(correct_candidate(paths, [1.0, 1.0, 1.0], P0, FUT5), int)
    # a zero-weight candidate is never correct
    assert correct_candidate(paths, [1.0, 0.0, 1.0], P0, FUT5) == 0
    # a short true future (slow walker): a candidate heading north is closer to it (MHD
    # about 0.16 m) than one heading east (1.8 m), but it fails the 40 deg gate
    short = np.array([[0.1, 0.0], [0.2, 0.0]])
    near_north = np.array([[[0.0, 0.05], [0.0, 0.1]], [[1.0, 0.0], [3.0, 0.0]]])
    assert modified_hausdorff(near_north[0], short) < modified_hausdorff(near_north[1], short)
    assert correct_candidate(near_north, [1.0, 1.0], P0, short) == 1
    # no candidate heads the right way -> -1
    assert correct_candidate(NORTH[None], [1.0], P0, FUT5) == -1
    # the gate is the strict angle test of classification_accuracy (39 vs 41 deg)
    paths = np.array([[_unit(41.0)], [_unit(39.0)]]) * 4.0
    fut = np.array([[4.0, 0.0]])
    assert correct_candidate(paths, [1.0, 1.0], P0, fut) == 1
    assert correct_candidate(paths[:1], [1.0], P0, fut) == -1
    assert correct_candidate(paths[:1], [1.0], P0, fut, max_angle_deg=42.0) == 0


def test_correct_candidate_ties_batch_and_errors():
    paths = np.stack([EAST_NEAR, EAST_NEAR, NORTH])
    assert correct_candidate(paths, [1.0, 1.0, 1.0], P0, FUT5) == 0  # first on ties
    batch = np.stack([paths, paths[::-1]])  # (2, 3, 5, 2)
    out = correct_candidate(batch, np.ones((2, 3)), np.zeros((2, 2)), np.stack([FUT5, FUT5]))
    assert out.dtype == np.int64 and out.tolist() == [0, 1]
    with pytest.raises(ValueError, match="max_angle_deg"):
        correct_candidate(paths, [1.0, 1.0, 1.0], P0, FUT5, max_angle_deg=0.0)
    with pytest.raises(ValueError, match="p0"):
        correct_candidate(paths, [1.0, 1.0, 1.0], [0.0], FUT5)
    with pytest.raises(ValueError, match="paths.*NaN"):
        correct_candidate(np.full((1, 2, 2), np.nan), [1.0], P0, FUT5)


def test_correct_candidate_is_the_definition_on_random_batches():
    # the MHD is computed only where two or more candidates pass the gate; the index must be
    # the definition's: the lowest-MHD candidate among those passing, the first on ties
    rng = np.random.default_rng(3)
    for trial in range(60):
        N, J, H = int(rng.integers(1, 20)), int(rng.integers(1, 7)), int(rng.integers(2, 30))
        paths = np.cumsum(rng.normal(size=(N, J, H, 2)), axis=-2)
        if trial % 3 == 0:
            paths[:, -1] = paths[:, 0]  # exact ties
        fut = np.cumsum(rng.normal(size=(N, H, 2)), axis=-2) + rng.normal(size=(N, 1, 2))
        p0 = 0.1 * rng.normal(size=(N, 2))
        w = (rng.random((N, J)) > 0.3).astype(float)
        w[:, 0] = 1.0
        out = correct_candidate(paths, w, p0, fut)
        for n in range(N):
            passing = [j for j in range(J) if w[n, j] > 0 and classification_accuracy(
                paths[n, j:j + 1], [1.0], p0[n], fut[n]) == 100.0]
            want = (min(passing, key=lambda j: (modified_hausdorff(paths[n, j], fut[n]), j))
                    if passing else -1)
            assert out[n] == want == correct_candidate(paths[n], w[n], p0[n], fut[n])


def test_brier_score_by_hand():
    # correct candidate 0 with weights (0.25, 0.75): 0.75^2 + 0.75^2 = 1.125
    assert brier_score([0.25, 0.75], 0) == pytest.approx(1.125)
    # correct candidate 1: 0.25^2 + 0.25^2 = 0.125
    assert brier_score([0.25, 0.75], 1) == pytest.approx(0.125)
    # none correct: 0.25^2 + 0.75^2 = 0.625
    assert brier_score([0.25, 0.75], -1) == pytest.approx(0.625)
    # unnormalised weights are normalised per case, as everywhere in this module
    assert brier_score([1.0, 3.0], 1) == pytest.approx(0.125)
    # a zero weight on the correct candidate: 1^2 + 0.5^2 + 0.5^2 = 1.5
    assert brier_score([0.0, 0.5, 0.5], 0) == pytest.approx(1.5)
    # extremes: 0 (all weight on the correct one), 2 (all on a wrong one)
    assert brier_score([0.0, 1.0], 1) == 0.0
    assert brier_score([0.0, 1.0], 0) == 2.0


def test_brier_single_candidate_is_one_minus_hit():
    assert brier_score([1.0], 0) == 0.0
    assert brier_score([1.0], -1) == 1.0
    # via correct_candidate: CV heading east (hit) / north (miss)
    assert brier_score([1.0], correct_candidate(EAST_NEAR[None], [1.0], P0, FUT5)) == 0.0
    assert brier_score([1.0], correct_candidate(NORTH[None], [1.0], P0, FUT5)) == 1.0


def test_brier_and_hits_batched_and_errors():
    w = np.array([[0.25, 0.75], [0.5, 0.5]])
    assert brier_score(w, [0, -1]) == pytest.approx([1.125, 0.5])
    assert candidate_hits(w, [1, -1]).tolist() == [[False, True], [False, False]]
    assert candidate_hits([0.2, 0.3, 0.5], 2).tolist() == [False, False, True]
    assert candidate_hits([0.2, 0.3, 0.5], np.int64(0)).dtype == bool
    with pytest.raises(ValueError, match=r"correct must be in \[-1, 2\)"):
        brier_score([0.5, 0.5], 2)
    with pytest.raises(ValueError, match="correct must be in"):
        candidate_hits([0.5, 0.5], -2)
    with pytest.raises(ValueError, match="correct has shape"):
        brier_score(w, 0)
    with pytest.raises(ValueError, match="integer"):
        brier_score([0.5, 0.5], 0.5)
    with pytest.raises(ValueError, match="integer"):
        brier_score([0.5, 0.5], "a")
    with pytest.raises(ValueError, match="weights contains NaN"):
        brier_score([0.5, np.nan], 0)
    with pytest.raises(ValueError, match="sum to 0"):
        brier_score([0.0, 0.0], 0)
    with pytest.raises(ValueError, match="non-negative"):
        candidate_hits([-0.5, 1.5], 0)


def test_calibration_bins_by_hand():
    conf = [0.05, 0.15, 0.12, 0.95, 1.0, 0.5]
    hits = [False, True, False, True, True, False]
    b = calibration_bins(conf, hits, n_bins=10)
    assert isinstance(b, CalibrationBins)
    assert b.count.tolist() == [1, 2, 0, 0, 0, 1, 0, 0, 0, 2]  # 1.0 in the last bin
    assert b.confidence[0] == pytest.approx(0.05)
    assert b.confidence[1] == pytest.approx(0.135)
    assert b.accuracy[1] == pytest.approx(0.5)
    assert b.confidence[9] == pytest.approx(0.975) and b.accuracy[9] == 1.0
    assert b.accuracy[5] == 0.0
    assert np.isnan(b.confidence[2]) and np.isnan(b.accuracy[2])
    # bin edges: 0.1 goes up into bin 1, 0.0 into bin 0
    assert calibration_bins([0.0, 0.1], [0, 0], 10).count.tolist()[:2] == [1, 1]
    mean_conf, acc, count = calibration_bins([0.3], [1], n_bins=2)  # unpacks
    assert count.tolist() == [1, 0] and acc[0] == 1.0 and mean_conf[0] == pytest.approx(0.3)


def test_ece_by_hand():
    conf = [0.05, 0.15, 0.12, 0.95, 1.0, 0.5]
    hits = [0, 1, 0, 1, 1, 0]
    # bin 0: 1/6 * |0 - 0.05|; bin 1: 2/6 * |0.5 - 0.135|; bin 5: 1/6 * 0.5;
    # bin 9: 2/6 * |1 - 0.975|
    want = (0.05 + 2 * 0.365 + 0.5 + 2 * 0.025) / 6
    assert expected_calibration_error(conf, hits) == pytest.approx(want)
    # perfectly calibrated: 10 pairs at 0.3 with 3 hits
    assert expected_calibration_error([0.3] * 10, [1] * 3 + [0] * 7) == pytest.approx(0.0)
    # a single-candidate method: all at confidence 1, ECE = 1 - hit rate
    assert expected_calibration_error([1.0] * 4, [1, 1, 1, 0]) == pytest.approx(0.25)
    # one bin: |mean hit - mean confidence|
    assert expected_calibration_error([0.2, 0.8], [1, 1], n_bins=1) == pytest.approx(0.5)


def test_calibration_pooled_from_cases():
    # two cases pooled through candidate_hits
    w = np.array([[0.8, 0.2], [0.4, 0.6]])
    hits = candidate_hits(w, [0, 0])
    b = calibration_bins(w.ravel(), hits.ravel(), n_bins=5)
    # pairs (0.8,1), (0.2,0), (0.4,1), (0.6,0): bins 4, 1, 2, 3
    assert b.count.tolist() == [0, 1, 1, 1, 1]
    assert expected_calibration_error(w, hits, n_bins=5) == pytest.approx(
        (0.2 + 0.2 + 0.6 + 0.6) / 4
    )


def test_calibration_errors():
    with pytest.raises(ValueError, match="empty"):
        calibration_bins([], [])
    with pytest.raises(ValueError, match="hits has 1 values"):
        calibration_bins([0.5, 0.5], [1])
    with pytest.raises(ValueError, match=r"\[0, 1\]; flat index 1 is 1.5"):
        calibration_bins([0.5, 1.5], [1, 0])
    with pytest.raises(ValueError, match="hits must be 0/1"):
        expected_calibration_error([0.5, 0.5], [1, 2])
    with pytest.raises(ValueError, match="NaN"):
        expected_calibration_error([0.5, np.nan], [1, 0])
    with pytest.raises(ValueError, match="n_bins"):
        calibration_bins([0.5], [1], n_bins=0)


def test_brier_min_fde_by_hand():
    # FDE: candidate 0 ends at (4, 0.5) -> 0.5; candidate 1 at (4, 1.5) -> 1.5
    paths = np.stack([EAST_NEAR, EAST_FAR])
    # p = 0.25: 0.5 + 0.75^2 = 1.0625
    assert brier_min_fde(paths, [0.25, 0.75], FUT5) == pytest.approx(1.0625)
    assert brier_min_fde(paths, [1.0, 3.0], FUT5) == pytest.approx(1.0625)  # normalised
    # the best candidate padded away: 1.5 + 0^2
    assert brier_min_fde(paths, [0.0, 1.0], FUT5) == pytest.approx(1.5)
    # J = 1: exactly its FDE
    assert brier_min_fde(EAST_FAR[None], [1.0], FUT5) == pytest.approx(1.5)
    # chosen by FDE, not ADE: cand 0 has ADE 0 but FDE 2; cand 1 ADE 1, FDE 0
    a = FUT5.copy()
    a[-1] = [4.0, 2.0]
    b = np.stack([FUT5[:, 0], np.r_[1.0, 1.0, 1.0, 1.0, 0.0]], -1)
    assert brier_min_fde(np.stack([a, b]), [0.5, 0.5], FUT5) == pytest.approx(0.25)
    batch = brier_min_fde(np.stack([paths, paths]), [[0.25, 0.75], [0.0, 1.0]], [FUT5, FUT5])
    assert batch == pytest.approx([1.0625, 1.5])
    with pytest.raises(ValueError, match="future"):
        brier_min_fde(paths, [0.5, 0.5], FUT5[:3])


# ----------------------------------------------------------------------------------------
# bootstrap / summary
# ----------------------------------------------------------------------------------------


def test_bootstrap_ci_contains_mean_and_is_deterministic():
    x = np.arange(20.0)  # mean 9.5, population std sqrt((20^2 - 1) / 12) = 5.766
    lo, hi = bootstrap_ci(x)
    assert lo < 9.5 < hi
    # normal approximation: half width 1.96 * 5.766 / sqrt(20) = 2.53
    assert (hi - lo) / 2 == pytest.approx(2.53, rel=0.15)
    assert bootstrap_ci(x, seed=0) == (lo, hi)
    assert bootstrap_ci(x, seed=1) != (lo, hi)
    lo90, hi90 = bootstrap_ci(x, level=0.9)
    assert lo <= lo90 and hi90 <= hi


def test_bootstrap_ci_edge_cases():
    assert bootstrap_ci([3.5]) == (3.5, 3.5)
    assert bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)
    with pytest.raises(ValueError, match="empty"):
        bootstrap_ci([])
    with pytest.raises(ValueError, match="NaN"):
        bootstrap_ci([1.0, np.nan])
    with pytest.raises(ValueError, match="1-D"):
        bootstrap_ci(np.ones((2, 2)))
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci([1.0, 2.0], level=1.0)


def test_summarize():
    s = summarize([1.0, 2.0, 3.0, 4.0], n_boot=500)
    assert set(s) == {"mean", "ci95", "n"}
    assert s["mean"] == 2.5 and s["n"] == 4
    assert list(s["ci95"]) == list(bootstrap_ci([1.0, 2.0, 3.0, 4.0], n_boot=500))
    assert s["ci95"][0] <= 2.5 <= s["ci95"][1]
    json.dumps(s)  # plain Python types


# ----------------------------------------------------------------------------------------
# properties
# ----------------------------------------------------------------------------------------

_coord = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)


def _pointsets(max_n=6):
    return st.integers(1, max_n).flatmap(lambda n: arrays(np.float64, (n, 2), elements=_coord))


@settings(max_examples=60, deadline=None)
@given(_pointsets(), _pointsets())
def test_mhd_properties(a, b):
    d_ab = modified_hausdorff(a, b)
    assert d_ab == pytest.approx(modified_hausdorff(b, a), abs=1e-12)
    assert d_ab >= 0
    assert modified_hausdorff(a, a) == 0.0
    assert modified_hausdorff(a[::-1], b) == pytest.approx(d_ab, abs=1e-9)  # set, not sequence
    # MHD never exceeds the classical Hausdorff distance
    dist = np.linalg.norm(a[:, None] - b[None], axis=-1)
    hausdorff = max(dist.min(axis=1).max(), dist.min(axis=0).max())
    assert d_ab <= hausdorff + 1e-9


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 4).flatmap(
        lambda j: st.tuples(
            arrays(np.float64, (j, 3, 2), elements=_coord),
            arrays(np.float64, (j,), elements=st.floats(0.0, 10.0)),
        )
    ),
    arrays(np.float64, (2,), elements=_coord),
    arrays(np.float64, (3, 2), elements=_coord),
    st.floats(1.0, 180.0),
)
def test_accuracy_and_min_properties(cands, p0, future, threshold):
    paths, w = cands
    w = w.copy()
    w[0] += 0.5  # positive sum
    acc = classification_accuracy(paths, w, p0, future, threshold_deg=threshold)
    assert 0.0 <= acc <= 100.0 + 1e-9
    min_ade, _ = min_ade_fde(paths, w, future)
    ml_ade, _ = most_likely_ade_fde(paths, w, future)
    assert min_ade <= ml_ade + 1e-12


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 4).flatmap(
        lambda j: st.tuples(
            arrays(np.float64, (j, 3, 2), elements=_coord),
            # weights of 0 or at least 1e-100: a subnormal weight underflows to 0 when
            # normalised, and then counts as a zero weight
            arrays(np.float64, (j,), elements=st.floats(0.0, 10.0).filter(
                lambda x: x == 0.0 or x >= 1e-100)),
            arrays(np.float64, (j, 3), elements=st.floats(0.0, 5.0)),
        )
    ),
    arrays(np.float64, (2,), elements=_coord),
    arrays(np.float64, (3, 2), elements=_coord),
)
def test_probabilistic_metric_properties(cands, p0, future):
    paths, w, std = cands
    w = w.copy()
    w[0] += 0.5  # positive sum
    j = correct_candidate(paths, w, p0, future)
    assert -1 <= j < len(w) and (j == -1 or w[j] > 0)
    assert 0.0 <= brier_score(w, j) <= 2.0
    hits = candidate_hits(w, j)
    assert hits.sum() == (j >= 0)
    assert 0.0 <= expected_calibration_error(w / w.sum(), hits) <= 1.0
    assert np.isfinite(mixture_nll(paths, std, w, future))
    # the mixture is at least as likely as its least likely component
    per = [mixture_nll(paths[k : k + 1], std[k : k + 1], [1.0], future) for k in np.flatnonzero(w)]
    assert mixture_nll(paths, std, w, future) <= max(per) + 1e-9
    min_fde = np.linalg.norm(paths[w > 0, -1] - future[-1], axis=-1).min()
    assert min_fde - 1e-12 <= brier_min_fde(paths, w, future) <= min_fde + 1.0
