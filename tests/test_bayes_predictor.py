"""B-CASNSC: the Pyro transition model inside the estimator (weights, temperature, I/O)."""

import numpy as np
import pytest
import torch

from bayes_casnsc import CASNSC
from bayes_casnsc.casnsc.tempering import STD_SCALES, TEMPERATURES
from bayes_casnsc.transitions import transition_context


def _window(ds, i=0):
    for tr in ds.test[i:]:
        try:
            return tr.window(tr.info["decision_time"])
        except ValueError:
            continue
    raise RuntimeError("no decision window")


def test_method_name_and_fitted_state(fitted_bcasnsc3):
    m = fitted_bcasnsc3
    assert m.method == "B-CASNSC-3"
    tm = m.transition_model_
    for k, sup in tm.support_.items():
        assert tuple(sup) == tuple(m.candidates(k))  # output columns = the candidates
    assert m.temperature_ in TEMPERATURES
    assert set(m.temperature_scores_) == set(TEMPERATURES)
    # the chosen temperature has the lowest inner-split Brier score
    assert m.temperature_scores_[m.temperature_] == min(m.temperature_scores_.values())


def test_weights_are_posterior_predictive_times_tempered_likelihood(fitted_bcasnsc3,
                                                                    small_dataset):
    m, ds = fitted_bcasnsc3, small_dataset
    win = _window(ds)
    pred = m.predict(win.observed, ds.scene, win.t_now)
    phi, _ = transition_context(win.observed.xy[-1:], np.array([win.t_now]), ds.scene,
                                m.transition_features)
    prior = m.transition_model_.predict_proba(pred.source_atom, phi)[0]
    # the project's model: keep and wait first, with the behaviour categorical's
    # probabilities; the patterns share p(pattern)
    beh = m.behaviour_model_.predict(win.observed.xy[None], np.array([win.t_now]), ds.scene)
    assert beh.categories == ("keep", "wait", "pattern")
    np.testing.assert_array_equal(pred.atoms[:2], [-2, -3])
    np.testing.assert_allclose(pred.weights[:2], beh.proba[0, :2], atol=1e-12)
    np.testing.assert_allclose(pred.paths[:2], beh.paths[0], atol=1e-12)
    logw = m.temperature_ * pred.log_likelihoods[2:] + np.log(prior)
    w = np.exp(logw - logw.max())
    np.testing.assert_allclose(pred.weights[2:], beh.proba[0, 2] * w / w.sum(), atol=1e-9)


def test_save_load_roundtrip(fitted_bcasnsc3, small_dataset, tmp_path):
    m, ds = fitted_bcasnsc3, small_dataset
    win = _window(ds, 3)
    path = m.save(tmp_path / "b.pt")
    m2 = CASNSC.load(path)
    assert m2.method == "B-CASNSC-3" and m2.temperature_ == m.temperature_
    a = m.predict(win.observed, ds.scene, win.t_now)
    b = m2.predict(win.observed, ds.scene, win.t_now)
    np.testing.assert_allclose(a.weights, b.weights, atol=1e-12)
    assert m2.transition_model_.w_summary() == m.transition_model_.w_summary()


def test_batch_log_prior_is_exposed(fitted_bcasnsc3, small_dataset):
    ds = small_dataset
    wins = [_window(ds, i) for i in range(3)]
    b = fitted_bcasnsc3.predict_batch([w.observed for w in wins], ds.scene,
                                      [w.t_now for w in wins])
    # the stored prior and likelihoods give back the weights
    eta = fitted_bcasnsc3.temperature_ * b.log_likelihoods.nan_to_num(neginf=0.0) + b.log_prior
    torch.testing.assert_close(torch.softmax(eta, 1), b.weights)
    assert bool(torch.all(b.weights[~b.mask] == 0))


def test_bad_transition_options(small_dataset):
    with pytest.raises(ValueError, match="transition_model"):
        CASNSC(transition_model="magic").fit(small_dataset.train, small_dataset.scene)
    with pytest.raises(TypeError, match="transition_config"):
        CASNSC(feature_set="casnsc3", transition_model="bayes",
               transition_config={"svi_steps": 3}).fit(small_dataset.train, small_dataset.scene)
    with pytest.raises(ValueError, match="needs a scene"):
        CASNSC(transition_model="bayes", n_atoms=8).fit(small_dataset.train)


def test_std_scale_fitted_on_inner_split(fitted_bcasnsc3, small_dataset):
    m = fitted_bcasnsc3
    assert m.std_scale_ in STD_SCALES
    assert m.std_scale_scores_[m.std_scale_] == min(m.std_scale_scores_.values())
    win = _window(small_dataset)
    pred = m.predict(win.observed, small_dataset.scene, win.t_now)
    raw = CASNSC.predict_batch(m, [win.observed], small_dataset.scene, [win.t_now])
    np.testing.assert_allclose(pred.std, raw.std[0].numpy()[raw.mask[0].numpy()])
    assert CASNSC(feature_set="casnsc3").get_params()["temper"] is True


def test_model_files_with_removed_options_are_refused_by_name(fitted_bcasnsc3, tmp_path):
    """``marginalize_source`` and ``behaviour_agreement`` were measured and removed: a model
    file fitted with either on is refused naming it, one with either off (as every file
    written with the defaults) loads and predicts as before."""
    from bayes_casnsc.exceptions import DataError

    path = fitted_bcasnsc3.save(tmp_path / "m.pt")
    state = torch.load(path, weights_only=True)
    for name in ("marginalize_source", "behaviour_agreement"):
        on = state | {"params": state["params"] | {name: True}}
        torch.save(on, tmp_path / f"{name}.pt")
        with pytest.raises(DataError, match=name):
            CASNSC.load(tmp_path / f"{name}.pt")
        off = state | {"params": state["params"] | {name: False}}
        torch.save(off, tmp_path / f"{name}_off.pt")
        m = CASNSC.load(tmp_path / f"{name}_off.pt")
        assert m.get_params() == fitted_bcasnsc3.get_params()
    with pytest.raises(TypeError, match="marginalize_source"):
        CASNSC(marginalize_source=True)


def test_inner_split_holds_out_a_fifth_or_cross_fits(small_dataset):
    from bayes_casnsc.casnsc.tempering import inner_split

    tracks = small_dataset.train
    (inner, val), = inner_split(tracks, seed=0)
    assert len(val) == len(tracks) // 5 and not set(inner.ids) & set(val.ids)
    pairs = inner_split(tracks, seed=0, folds=5)
    assert len(pairs) == 5
    vals = [tid for _, v in pairs for tid in v.ids]
    assert sorted(vals) == sorted(tracks.ids)  # every track held out exactly once
    for inner, val in pairs:
        assert set(inner.ids) | set(val.ids) == set(tracks.ids)
        assert not set(inner.ids) & set(val.ids)
    with pytest.raises(ValueError, match="held_out_folds"):
        CASNSC(held_out_folds=0).fit(tracks)
    with pytest.raises(ValueError, match="'held_out_folds'.* no effect"):
        CASNSC(held_out_folds=3).fit(tracks)  # counts, no behaviours: nothing is held out
