"""The novelty threshold and flags (issue 12, item 3), with known answers."""

import io
import json

import numpy as np
import pytest
import torch

from bayes_casnsc.casnsc.novelty import (
    DEFAULT_QUANTILE,
    NoveltyThreshold,
    best_source_ll_per_sample,
    fit_novelty,
    novelty_flags,
)
from bayes_casnsc.exceptions import DataError, ParameterError


def test_threshold_is_the_low_quantile():
    values = np.arange(101.0)[::-1] - 50.0  # -50 ... 50, in any order
    th = fit_novelty(values)
    assert DEFAULT_QUANTILE == 0.01
    assert th == NoveltyThreshold(threshold=-49.0, quantile=0.01, n_windows=101, median=0.0)
    assert fit_novelty(values, quantile=0.25).threshold == -25.0
    # linear interpolation between order statistics: with 11 windows the 1 % quantile lies a
    # tenth of the way from the lowest to the second lowest
    assert fit_novelty(np.arange(11.0)).threshold == pytest.approx(0.1)
    assert fit_novelty([-3.5]).threshold == -3.5


def test_flags():
    th = fit_novelty(np.arange(101.0) - 50.0)
    flags = novelty_flags(np.array([-60.0, -49.0, -48.9, 10.0, -np.inf]), th)
    np.testing.assert_array_equal(flags, [True, False, False, False, True])
    np.testing.assert_array_equal(th.flags([-49.5]), [True])
    np.testing.assert_array_equal(novelty_flags([0.0, 2.0], 1.0), [True, False])
    assert novelty_flags(np.zeros(0), th).shape == (0,)


def test_per_sample_figure():
    ll = np.array([[-10.0, -4.0, -np.inf], [-np.inf, -np.inf, -np.inf], [2.0, 6.0, 1.0]])
    out = best_source_ll_per_sample(ll, [2, 5, 3])
    np.testing.assert_array_equal(out, [-2.0, -np.inf, 2.0])
    with pytest.raises(ParameterError, match="positive"):
        best_source_ll_per_sample(ll, [2, 0, 3])
    with pytest.raises(ParameterError, match=r"\(P, K\)"):
        best_source_ll_per_sample(ll[0], [2])
    with pytest.raises(ParameterError, match="2 entries for 3"):
        best_source_ll_per_sample(ll, [2, 3])


def test_storage():
    th = fit_novelty(np.linspace(-5.0, 1.0, 40), quantile=0.05)
    d = th.to_dict()
    assert set(d) == {"threshold", "quantile", "n_windows", "median"}
    assert NoveltyThreshold.from_dict(json.loads(json.dumps(d))) == th
    buf = io.BytesIO()
    torch.save(d, buf)
    buf.seek(0)
    assert NoveltyThreshold.from_dict(torch.load(buf, weights_only=True)) == th
    with pytest.raises(DataError, match=r"lacks \['median'\]"):
        NoveltyThreshold.from_dict({k: v for k, v in d.items() if k != "median"})


def test_bad_input():
    with pytest.raises(DataError, match="at least one training window"):
        fit_novelty(np.zeros(0))
    with pytest.raises(DataError, match=r"training window 2 .*-inf"):
        fit_novelty([0.0, 1.0, -np.inf])
    for q in (0.0, 1.0, -0.1, True, "0.1"):
        with pytest.raises(ParameterError, match="quantile"):
            fit_novelty([0.0, 1.0], quantile=q)
    with pytest.raises(ParameterError, match=r"shape \(P,\)"):
        fit_novelty(np.zeros((3, 2)))
    with pytest.raises(ParameterError, match="NaN at index 1"):
        novelty_flags([0.0, np.nan], 0.0)
    with pytest.raises(ParameterError, match="finite number"):
        novelty_flags([0.0], np.inf)
    with pytest.raises(ParameterError, match="finite number"):
        NoveltyThreshold(threshold=np.nan, quantile=0.01, n_windows=3, median=0.0)
    with pytest.raises(ParameterError, match="positive integer"):
        NoveltyThreshold(threshold=0.0, quantile=0.01, n_windows=0, median=0.0)


def test_support_from_the_source_stage_equals_predicting_the_last_sample(fitted_casnsc3,
                                                                         small_dataset):
    """predict_batch reads the support from the source stage's variances at each window's
    last sample; predicting that sample again under every unitary pattern gives the same."""
    from bayes_casnsc.casnsc.novelty import observation_scores, support_scores, window_scores

    wins = [tr.window(tr.t[0] + 3.0) for tr in small_dataset.test[:6]]
    observed, t_now = [w.observed for w in wins], [w.t_now for w in wins]
    _, sup = window_scores(fitted_casnsc3.predictor(), observed, small_dataset.scene, t_now)
    with torch.inference_mode():
        (_, _, _, uni), obs, _ = fitted_casnsc3.predictor().observe_sources(
            observed, small_dataset.scene, t_now, torch.float64, "cpu", 64.0)
        direct = support_scores(uni, obs.X[:, -1])
    np.testing.assert_allclose(sup, direct, rtol=0, atol=1e-12)
    assert np.all((sup <= 0) & (sup >= -1))
    with torch.inference_mode():  # without the source stage's variances: predicted again
        _, obs_, (ll, _) = fitted_casnsc3.predictor().observe_sources(
            observed, small_dataset.scene, t_now, torch.float64, "cpu", 64.0)
        np.testing.assert_allclose(observation_scores(uni, ll, obs_)[1], direct, atol=1e-12)
    pred = fitted_casnsc3.predict_batch(observed, small_dataset.scene, t_now)
    np.testing.assert_allclose(pred.support.numpy(), direct, rtol=0, atol=1e-12)
