"""The estimator protocol of CASNSC and ConstantVelocity: parameters, repr, clone, modes,
fitted state through save/load."""

import dataclasses
import inspect

import numpy as np
import pytest
import torch
from helpers import decision_windows

from bayes_casnsc import CASNSC, ConstantVelocity, NotFittedError, ParameterError
from bayes_casnsc.base import clone, fitted_attributes
from bayes_casnsc.casnsc.estimator import STATE_ATTRIBUTES
from bayes_casnsc.transitions import TransitionModelConfig


@pytest.mark.parametrize("cls", [CASNSC, ConstantVelocity])
def test_get_params_is_the_constructor_signature(cls):
    names = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    est = cls()
    assert list(est.get_params()) == names
    assert all(est.get_params()[k] == inspect.signature(cls.__init__).parameters[k].default
               for k in names)


def test_set_params_and_unknown_names():
    m = CASNSC()
    assert m.set_params(n_atoms=7, lam=0.2) is m
    assert (m.n_atoms, m.lam) == (7, 0.2)
    with pytest.raises(ParameterError, match="no parameter.*'n_atom'"):
        m.set_params(n_atom=3)


def test_repr_shows_exactly_the_non_default_parameters():
    assert repr(CASNSC()) == "CASNSC()"
    m = CASNSC(feature_set="casnsc3", n_atoms=12, transition_model="bayes", seed=3)
    assert repr(m) == ("CASNSC(feature_set='casnsc3', n_atoms=12, transition_model='bayes', "
                       "seed=3)")
    assert repr(ConstantVelocity(window_s=0.4)) == "ConstantVelocity(window_s=0.4)"


@pytest.mark.slow
def test_clone_refits_to_the_same_predictions(fitted_casnsc3, small_dataset):
    copy = CASNSC(**fitted_casnsc3.get_params())
    assert not fitted_attributes(copy)
    assert clone(fitted_casnsc3).get_params() == fitted_casnsc3.get_params()
    copy.fit(small_dataset.train, small_dataset.scene)
    wins = decision_windows(small_dataset, 4)
    args = ([w.observed for w in wins], small_dataset.scene, [w.t_now for w in wins])
    a, b = fitted_casnsc3.predict_batch(*args), copy.predict_batch(*args)
    torch.testing.assert_close(a.paths, b.paths, rtol=0, atol=1e-12)
    torch.testing.assert_close(a.weights, b.weights, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kw, bad", [
    (dict(temper=False), "temper"),
    (dict(transition_features=("signals", "curbs")), "transition_features"),
    (dict(transition_config=TransitionModelConfig(svi_steps=10)), "transition_config"),
    (dict(transition_model="bayes", count_prior=False), "count_prior"),
])
def test_parameters_without_effect_in_the_chosen_mode_are_refused(kw, bad, small_dataset):
    with pytest.raises(ParameterError, match=f"'{bad}'.* no effect with transition_model"):
        CASNSC(feature_set="casnsc3", **kw).fit(small_dataset.train, small_dataset.scene)


def test_wrong_types_and_values_raise_one_error_class(small_dataset):
    for kw in (dict(n_atoms=2.5), dict(n_atoms=-1), dict(temper="yes"), dict(lam=float("nan")),
               dict(transition_model="nope"), dict(seed=True)):
        with pytest.raises(ParameterError):
            CASNSC(**kw).fit(small_dataset.train)


def test_unfitted_errors():
    with pytest.raises(NotFittedError, match="not fitted"):
        CASNSC().candidates(0)
    with pytest.raises(NotFittedError, match="not fitted"):
        CASNSC().save("never.pt")


def _same(a, b, where):
    if isinstance(a, torch.Tensor):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=where)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            _same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif hasattr(a, "to_state"):
        _same(a.to_state(), b.to_state(), where)
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            if f.name != "cache":  # what prediction builds on demand (GP banks)
                _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif hasattr(a, "to_dict"):
        assert a.to_dict() == b.to_dict(), where
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), where
    else:
        assert a == b, where


@pytest.mark.parametrize("fixture", ["fitted_asnsc", "fitted_bcasnsc3"])
def test_every_fitted_attribute_survives_save_and_load(fixture, request, tmp_path):
    m = request.getfixturevalue(fixture)
    loaded = CASNSC.load(m.save(tmp_path / "m.pt"))
    assert loaded.get_params() == m.get_params()
    fa, fb = fitted_attributes(m), fitted_attributes(loaded)
    assert set(fa) == set(fb) == {"state_"}  # what fit learns is one value
    for k in fa:
        _same(fa[k], fb[k], k)
    for k in STATE_ATTRIBUTES:  # and its parts read as the attributes they were
        _same(getattr(m, k), getattr(loaded, k), k)
    _same(m.cv_results_, loaded.cv_results_, "cv_results_")


def test_auto_n_atoms_rule_and_short_tracks_left_out_with_a_count():
    import warnings

    from bayes_casnsc.casnsc.fitting import auto_n_atoms, prepare_tracks
    from bayes_casnsc.data.tracks import Track, TrackSet
    from bayes_casnsc.exceptions import DataError, DataWarning

    assert [auto_n_atoms(n) for n in (2, 4, 15, 35, 40, 96, 240)] == [2, 4, 4, 8, 10, 24, 24]
    t = 0.1 * np.arange(60)
    good = [Track(f"g{i}", t, np.c_[t, np.full_like(t, i)]) for i in range(3)]
    short = [Track(f"s{i}", t[:10], np.c_[t[:10], np.zeros(10)]) for i in range(2)]
    with pytest.warns(DataWarning, match="left out 2 of 5 training tracks shorter than 30"):
        out = prepare_tracks(TrackSet(good + short), 0.1, 15)
    assert [tr.track_id for tr in out] == ["g0", "g1", "g2"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        prepare_tracks(TrackSet(good), 0.1, 15)  # nothing left out: no warning
    with pytest.raises(DataError, match="all 2 training tracks are shorter"):
        prepare_tracks(TrackSet(short), 0.1, 15)


def test_incomplete_or_mismatched_model_files_are_refused(fitted_asnsc, tmp_path):
    import torch

    from bayes_casnsc.casnsc.persistence import model_state
    from bayes_casnsc.exceptions import DataError
    from bayes_casnsc.features import FeatureSet, register_feature_set

    state = model_state(fitted_asnsc)
    del state["gps"]
    torch.save(state, tmp_path / "a.pt")
    with pytest.raises(DataError, match="not a complete bayes_casnsc model file.*'gps'"):
        CASNSC.load(tmp_path / "a.pt")
    # the same name registered with another number of features
    register_feature_set(FeatureSet("tmp_changed", ("a",), lambda xy, t, s: xy[:, :1]),
                         overwrite=True)
    state = model_state(fitted_asnsc)
    state["params"]["feature_set"] = "tmp_changed"
    torch.save(state, tmp_path / "b.pt")
    with pytest.raises(DataError, match="was the feature set changed"):
        CASNSC.load(tmp_path / "b.pt")
