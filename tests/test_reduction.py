"""Merging indistinguishable candidates: known answers, the moments, batch = one by one,
order invariance, and the estimator's option."""

import copy

import numpy as np
import pytest
import torch

from bayes_casnsc.exceptions import ParameterError
from bayes_casnsc.prediction import PredictionSet
from bayes_casnsc.reduction import (
    duplicate_groups,
    duplicate_radius,
    merge_duplicates,
)

H = 10
T = 0.5 * np.arange(1, H + 1)


def _set(paths, std, weights, atoms=None):
    paths = np.asarray(paths, dtype=np.float64)
    J = len(paths)
    return PredictionSet(paths=paths, std=np.asarray(std, dtype=np.float64),
                         weights=np.asarray(weights, dtype=np.float64),
                         atoms=np.arange(J) if atoms is None else np.asarray(atoms),
                         t=T, t_now=0.0, p0=np.zeros(2))


def _line(heading_deg, speed=1.0):
    u = np.array([np.cos(np.radians(heading_deg)), np.sin(np.radians(heading_deg))])
    return T[:, None] * speed * u  # (H, 2)


def test_radius_is_the_chi2_quantile_and_bad_levels_are_refused():
    assert duplicate_radius(0.95) == pytest.approx(np.sqrt(-2 * np.log(0.05)), rel=1e-12)
    for bad in (0.0, 1.0, -0.1, 1.5, "0.9", True, float("nan")):
        with pytest.raises(ParameterError, match="level"):
            duplicate_radius(bad)


def test_identical_candidates_become_one_with_their_summed_weight():
    p = _line(0.0)
    s = np.full(H, 0.3)
    m = merge_duplicates(_set([p, p, _line(90.0)], [s, s, s], [0.3, 0.5, 0.2], [4, 7, 9]))
    assert len(m.weights) == 2
    np.testing.assert_allclose(m.weights, [0.8, 0.2])
    np.testing.assert_allclose(m.paths[0], p)
    np.testing.assert_allclose(m.std[0], s)  # no spread between identical means
    assert list(m.atoms) == [7, 9]  # the heavier member leads its group


def test_distinguishable_candidates_are_left_alone():
    s = np.full(H, 0.1)
    ps = _set([_line(0.0), _line(30.0), _line(-30.0)], [s, s, s], [0.5, 0.3, 0.2])
    m = merge_duplicates(ps)
    np.testing.assert_array_equal(m.paths, ps.paths)
    np.testing.assert_array_equal(m.std, ps.std)
    np.testing.assert_allclose(m.weights, ps.weights)


def test_merged_moments_are_the_mixtures():
    rng = np.random.default_rng(0)
    paths = np.stack([_line(0.0) + rng.normal(0, 0.05, (H, 2)) for _ in range(4)])
    std = rng.uniform(0.5, 1.0, (4, H))
    w = np.array([0.1, 0.4, 0.2, 0.3])
    m = merge_duplicates(_set(paths, std, w))
    assert len(m.weights) == 1
    mean = np.einsum("j,jhi->hi", w, paths)
    # second moment per axis: E[x x] = sum_j w_j (sigma_j^2 + mu_j mu_j), summed over axes
    second = np.einsum("j,jh->h", w, 2 * std ** 2 + (paths ** 2).sum(-1))
    np.testing.assert_allclose(m.paths[0], mean, atol=1e-12)
    np.testing.assert_allclose(2 * m.std[0] ** 2 + (m.paths[0] ** 2).sum(-1), second,
                               atol=1e-12)


def test_the_test_is_at_every_step_and_scales_with_the_std():
    s = np.full(H, 0.2)
    a = _line(0.0)
    b = a.copy()
    b[-1] += [0.0, 1.0]  # apart at the last step only: 1 m against sqrt(2) 0.2 std
    assert len(merge_duplicates(_set([a, b], [s, s], [0.6, 0.4])).weights) == 2
    wide = np.full(H, 1.0)  # the same gap within the wider std's region
    assert len(merge_duplicates(_set([a, b], [wide, wide], [0.6, 0.4])).weights) == 1


def test_members_join_the_leader_not_the_chain():
    s = np.full(H, 0.2)
    r = duplicate_radius(0.95) * np.sqrt(2) * 0.2  # the largest gap that still merges
    step = np.array([0.0, 0.8 * r])
    paths = [_line(0.0) + k * step for k in range(3)]  # each within reach of the next
    m = merge_duplicates(_set(paths, [s, s, s], [0.5, 0.3, 0.2]))
    assert len(m.weights) == 2  # the third is too far from the leader
    np.testing.assert_allclose(m.weights, [0.8, 0.2])


def test_batch_equals_one_set_at_a_time_with_padding():
    rng = np.random.default_rng(1)
    P, J = 6, 5
    paths = torch.as_tensor(np.stack([np.stack([_line(rng.choice([0.0, 5.0, 90.0]))
                                                for _ in range(J)]) for _ in range(P)]))
    std = torch.as_tensor(rng.uniform(0.1, 0.6, (P, J, H)))
    w = torch.as_tensor(rng.uniform(0.1, 1.0, (P, J)))
    mask = torch.as_tensor(rng.uniform(size=(P, J)) > 0.2)
    mask[:, 0] = True
    w = torch.where(mask, w, torch.zeros_like(w))
    w = w / w.sum(1, keepdim=True)
    from bayes_casnsc.prediction import BatchPrediction
    batch = BatchPrediction(
        paths=paths, std=std, weights=w, mask=mask, atoms=torch.arange(J).expand(P, J),
        log_likelihoods=torch.zeros(P, J, dtype=torch.float64),
        log_prior=torch.log(w), source_atom=torch.zeros(P, dtype=torch.long),
        source_log_likelihoods=torch.zeros(P, 1, dtype=torch.float64),
        p0=torch.zeros(P, 2, dtype=torch.float64), t_now=torch.zeros(P, dtype=torch.float64),
        t=torch.as_tensor(T))
    mb = merge_duplicates(batch)
    assert torch.allclose(mb.weights.sum(1), torch.ones(P, dtype=torch.float64))
    # the stored log prior still gives the weights for any beta
    assert torch.allclose(torch.softmax(0.3 * mb.log_likelihoods + mb.log_prior, 1), mb.weights)
    for i in range(P):
        one = merge_duplicates(batch.prediction_set(i, ""))
        got = mb.prediction_set(i, "")
        np.testing.assert_allclose(got.paths, one.paths, atol=1e-12)
        np.testing.assert_allclose(got.std, one.std, atol=1e-12)
        np.testing.assert_allclose(got.weights, one.weights, atol=1e-12)
        np.testing.assert_array_equal(got.atoms, one.atoms)


def test_groups_do_not_depend_on_the_slot_order():
    rng = np.random.default_rng(2)
    J = 7
    paths = np.stack([_line(rng.choice([0.0, 3.0, 60.0, 62.0])) for _ in range(J)])
    std = rng.uniform(0.1, 0.5, (J, H))
    w = rng.dirichlet(np.ones(J))  # distinct weights: one visiting order
    ref = merge_duplicates(_set(paths, std, w))
    perm = rng.permutation(J)
    got = merge_duplicates(_set(paths[perm], std[perm], w[perm], np.arange(J)[perm]))
    np.testing.assert_allclose(got.paths, ref.paths, atol=1e-12)
    np.testing.assert_allclose(got.weights, ref.weights, atol=1e-12)
    np.testing.assert_array_equal(got.atoms, ref.atoms)
    g = duplicate_groups(torch.as_tensor(paths)[None], torch.as_tensor(std)[None],
                         torch.as_tensor(w)[None], torch.ones(1, J, dtype=torch.bool))
    assert int(g[0, int(np.argmax(w))]) == 0


def test_wrong_input_type_is_refused():
    with pytest.raises(ParameterError, match="BatchPrediction or a PredictionSet"):
        merge_duplicates({"paths": []})


def test_estimator_option_merges_its_own_prediction(fitted_bcasnsc3, small_dataset):
    ds = small_dataset
    wins = [t.window(t.info["decision_time"]) for t in ds.test[:6]]
    obs, t_now = [w.observed for w in wins], [w.t_now for w in wins]
    plain = fitted_bcasnsc3.predict_batch(obs, ds.scene, t_now)
    m = copy.copy(fitted_bcasnsc3)  # a predict-time option: the fitted state is shared
    m.set_params(merge_duplicates=0.95)
    got = m.predict_batch(obs, ds.scene, t_now)
    want = merge_duplicates(plain, 0.95)
    assert torch.equal(got.mask, want.mask)
    assert torch.allclose(got.paths, want.paths) and torch.allclose(got.weights, want.weights)
    assert int(got.mask.sum()) <= int(plain.mask.sum())
    one = m.predict(obs[0], ds.scene, t_now[0])
    np.testing.assert_allclose(one.weights, got.prediction_set(0, "").weights, atol=1e-12)
    for bad in (0.0, 1.0, 2, "x"):
        with pytest.raises(ParameterError, match="merge_duplicates"):
            copy.copy(fitted_bcasnsc3).set_params(merge_duplicates=bad).predict(
                obs[0], ds.scene, t_now[0])


def test_zero_weight_candidates_stay_and_padding_is_inert():
    from bayes_casnsc.prediction import BatchPrediction
    s = np.full(H, 0.1)
    far = _line(90.0, speed=2.0)
    # a real candidate of weight exactly 0 (float32 softmax underflow) is kept, not dropped
    got = merge_duplicates(_set([_line(0.0), far, _line(0.0)], [s, s, s], [0.6, 0.0, 0.4]))
    assert len(got.weights) == 2
    np.testing.assert_allclose(got.paths[1], far)
    np.testing.assert_allclose(got.weights, [1.0, 0.0])
    # a padded slot holding NaN touches no group; float32 paths with float64 weights work
    paths = torch.as_tensor(np.stack([_line(0.0), _line(0.0), np.full((H, 2), np.nan)]),
                            dtype=torch.float32)[None]
    batch = BatchPrediction(
        paths=paths, std=torch.full((1, 3, H), 0.1), weights=torch.tensor([[0.7, 0.3, 0.0]],
                                                                           dtype=torch.float64),
        mask=torch.tensor([[True, True, False]]), atoms=torch.tensor([[3, 4, -1]]),
        log_likelihoods=torch.zeros(1, 3), log_prior=torch.zeros(1, 3),
        source_atom=torch.zeros(1, dtype=torch.long), source_log_likelihoods=torch.zeros(1, 1),
        p0=torch.zeros(1, 2), t_now=torch.zeros(1), t=torch.as_tensor(T, dtype=torch.float32))
    m = merge_duplicates(batch)
    assert m.paths.dtype == torch.float32 and bool(torch.isfinite(m.paths).all())
    assert m.mask.tolist() == [[True]] and m.atoms.tolist() == [[3]]
    assert torch.allclose(m.paths[0, 0], paths[0, 0])
