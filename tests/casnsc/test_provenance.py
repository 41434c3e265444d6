"""A fitted model knows its scene and its data: the scene check and the novelty flag."""

import warnings

import numpy as np
import pytest
import torch
from helpers import decision_windows, moved_scene

from bayes_casnsc import CASNSC
from bayes_casnsc.casnsc.novelty import Novelty
from bayes_casnsc.exceptions import SceneMismatchWarning


def test_model_records_where_it_comes_from(fitted_bcasnsc3, small_dataset):
    m, ds = fitted_bcasnsc3, small_dataset
    p = m.provenance_
    assert p["feature_set"] == "casnsc3" and p["n_tracks"] == m.n_train_tracks_
    xy = np.concatenate([tr.xy for tr in ds.train])
    np.testing.assert_allclose(p["extent"], [*xy.min(0), *xy.max(0)], atol=0.11)
    assert p["scene"]["geometry_sha256"] and p["version"]
    assert isinstance(m.novelty_, Novelty) and m.novelty_.likelihood.n_windows > 50


def test_ordinary_windows_are_not_novel_and_far_ones_are(fitted_bcasnsc3, small_dataset):
    m, ds = fitted_bcasnsc3, small_dataset
    wins = decision_windows(ds, 15)
    b = m.predict_batch([w.observed for w in wins], ds.scene, [w.t_now for w in wins])
    assert b.novel.dtype == torch.bool and b.novel.float().mean() <= 0.2
    assert torch.all(b.novelty[~b.novel] >= m.novelty_.likelihood.threshold)
    assert torch.all(b.support[~b.novel] >= m.novelty_.support.threshold)
    ps = b.prediction_set(0, m.method)
    d = ps.to_dict()
    assert ps.novel == bool(b.novel[0]) and (d["novelty"], d["support"]) == (ps.novelty,
                                                                                ps.support)
    # the same walk 1 km away from every training track: the GPs predict their prior there
    # (with the constant-velocity prior mean the walk is then explained as well as on the
    # data), so it is the support that flags it
    far = [w.observed.replace(xy=w.observed.xy + 1000.0) for w in wins[:4]]
    bf = m.predict_batch(far, ds.scene, [w.t_now for w in wins[:4]])
    assert torch.all(bf.novel)
    assert torch.all(bf.support < m.novelty_.support.threshold)
    assert torch.all(bf.support < -0.99)


def test_another_scene_warns_with_its_differences(fitted_bcasnsc3, small_dataset):
    m, ds = fitted_bcasnsc3, small_dataset
    win = decision_windows(ds, 1)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneMismatchWarning)
        m.predict(win.observed, ds.scene, win.t_now)  # its own scene: no warning
    other = moved_scene(ds.scene, 3.0, 0.0)
    with pytest.warns(SceneMismatchWarning, match="geometry"):
        m.predict(win.observed, other, win.t_now)
    with warnings.catch_warnings():  # checked once per scene object
        warnings.simplefilter("error", SceneMismatchWarning)
        m.predict(win.observed, other, win.t_now)


def test_provenance_and_novelty_round_trip(fitted_bcasnsc3, small_dataset, tmp_path):
    m, ds = fitted_bcasnsc3, small_dataset
    m2 = CASNSC.load(m.save(tmp_path / "m.pt"))
    assert m2.provenance_ == m.provenance_ and m2.novelty_ == m.novelty_
    wins = decision_windows(ds, 5)
    obs, t = [w.observed for w in wins], [w.t_now for w in wins]
    assert torch.equal(m2.predict_batch(obs, ds.scene, t).novel,
                       m.predict_batch(obs, ds.scene, t).novel)
    # a file written before provenance and novelty: no scene check, no flag
    state = torch.load(tmp_path / "m.pt", weights_only=True)
    for key in ("provenance", "novelty"):
        del state[key]
    torch.save(state, tmp_path / "old.pt")
    old = CASNSC.load(tmp_path / "old.pt")
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneMismatchWarning)
        b = old.predict_batch(obs, moved_scene(ds.scene, 3.0, 0.0), t)
    assert b.novel is None and old.predict(obs[0], ds.scene, t[0]).to_dict().get("novel") is None
