"""The same tracks far from the origin give the same predictions (issue 12, item 6).

ASNSC (``feature_set="asnsc"``, no scene) is fitted on a small synthetic data set and on the
same tracks shifted by UTM-sized offsets ``(512345, 4412345)`` and by ``(1e9, 1e9)``; the
predictions of the same windows (shifted alike) must agree with the unshifted ones to 1e-6 m
(paths, after un-shifting) and 1e-6 (weights).

"The same tracks" is meant exactly: the tracks are first rounded onto the grid of float64
numbers at 1e9 (spacing 2^-23 = 1.2e-7 m), so that both shifts are exact and every
difference comes from the pipeline's own arithmetic. Measured (this data, QUICK sizes):
UTM 7e-10 m and 1e-13, 1e9 1.1e-7 m and 2e-13. Shifting the raw tracks by 1e9 instead rounds
each input coordinate by up to 6e-8 m, which turns the 0.13 m steps' headings by up to
1e-6 rad and moves the fitted length scales by ~2e-6: measured 5.2e-6 m on paths and
7.3e-7 on weights, so that case is held to 1e-4 m and 1e-5 (the inputs, not the pipeline,
set its limit). Before the GP inputs were centred, the 1e9 fit failed with ``NotPSDError``
and the UTM shift moved paths by 8.6 mm.
"""

import numpy as np
import pytest

from bayes_casnsc import CASNSC
from bayes_casnsc.casnsc.reference import gpytorch_reference_predict
from bayes_casnsc.data.spec import load_data_spec
from bayes_casnsc.data.tracks import TrackSet
from bayes_casnsc.evaluation.protocols import sliding_cases
from bayes_casnsc.methods import QUICK

BIG = np.array([1e9, 1e9])
UTM = np.array([512345.0, 4412345.0])


def _shift(tracks, off):
    return TrackSet([t.replace(xy=t.xy + off) for t in tracks])


@pytest.fixture(scope="module")
def runs():
    d = load_data_spec("synthetic:n_train=40,n_test=12")
    train_ids = set(d.train_ids)
    raw_train = TrackSet([t for t in d.tracks if t.track_id in train_ids])
    raw_test = TrackSet([t for t in d.tracks if t.track_id not in train_ids])
    cases = sliding_cases(raw_test)[::3][:16]
    raw_obs = [c.window.observed for c in cases]
    t_now = [c.window.t_now for c in cases]
    on_grid = lambda tr: tr.replace(xy=(tr.xy + BIG) - BIG)  # noqa: E731
    exact_train = TrackSet([on_grid(t) for t in raw_train])
    exact_obs = [on_grid(o) for o in raw_obs]

    def run(train, obs, off):
        m = CASNSC(feature_set="asnsc", **QUICK).fit(_shift(train, off))
        obs = [o.replace(xy=o.xy + off) for o in obs]
        return m, obs, m.predict_batch(obs, None, t_now)

    out = {"raw": run(raw_train, raw_obs, np.zeros(2))}
    for name, off in (("exact", np.zeros(2)), ("utm", UTM), ("1e9", BIG)):
        out[name] = run(exact_train, exact_obs, off)
    out["t_now"] = t_now
    return out


def _compare(a, b, off, path_tol, weight_tol):
    assert np.array_equal(a.mask.numpy(), b.mask.numpy())
    assert np.array_equal(a.atoms.numpy(), b.atoms.numpy())
    m = a.mask.numpy()
    dev = np.abs(b.paths.numpy() - off - a.paths.numpy())[m].max()
    assert dev <= path_tol, dev
    np.testing.assert_allclose(b.weights.numpy(), a.weights.numpy(), atol=weight_tol, rtol=0)
    np.testing.assert_allclose(b.std.numpy()[m], a.std.numpy()[m], atol=path_tol, rtol=0)


@pytest.mark.parametrize("name,off", [("utm", UTM), ("1e9", BIG)])
def test_shifted_tracks_give_the_same_predictions(runs, name, off):
    base, shifted = runs["exact"][2], runs[name][2]
    assert base.mask.sum(1).max() >= 3  # windows with several candidates: weights are tested
    _compare(base, shifted, off, 1e-6, 1e-6)
    ma, mb = runs["exact"][0], runs[name][0]
    assert all(np.array_equal(x, y) for x, y in zip(ma.labels_, mb.labels_))


def test_raw_tracks_shifted_by_1e9_to_the_stated_tolerance(runs):
    _compare(runs["raw"][2], runs["1e9"][2], BIG, 1e-4, 1e-5)


def test_gpytorch_reference_far_from_the_origin(runs):
    """The stock gpytorch path applies the same input transform (one window)."""
    (m0, obs0, _), (m9, obs9, _) = runs["exact"], runs["1e9"]
    k = 2
    t_now = runs["t_now"][k]
    a = gpytorch_reference_predict(m0, obs0[k], None, t_now)
    b = gpytorch_reference_predict(m9, obs9[k], None, t_now)
    np.testing.assert_array_equal(a.atoms, b.atoms)
    np.testing.assert_allclose(b.paths - BIG, a.paths, atol=1e-6, rtol=0)
    np.testing.assert_allclose(b.weights, a.weights, atol=1e-6, rtol=0)
    batched = m9.predict(obs9[k], None, t_now)
    np.testing.assert_allclose(batched.paths, b.paths, atol=1e-6, rtol=0)
