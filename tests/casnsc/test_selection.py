"""``prior_mean="auto"`` and ``rollout_speed="auto"``: chosen on held-out training tracks."""

import dataclasses

import numpy as np
import pytest

from bayes_casnsc import CASNSC
from bayes_casnsc.casnsc.predictor import Predictor
from bayes_casnsc.casnsc.selection import HeldOutSelector, choose_prior_mean
from bayes_casnsc.casnsc.state import RolloutRule
from bayes_casnsc.casnsc.tempering import Tempering


def _selector(model, prior_means):
    """The held-out selector of ``model``'s fit, over ``prior_means`` and the first rule."""
    return HeldOutSelector(model._stages(model._plan), tuple(prior_means),
                           (RolloutRule("mean", "none"),), tempered=False, folds=1,
                           seed=model.seed)


def _cases(acc, nll):
    return {(f"t{i}", 0.0): (a, n) for i, (a, n) in enumerate(zip(acc, nll))}


def test_clearly_more_accurate_option_wins_whatever_its_nll():
    n = 40
    a = _cases(np.full(n, 90.0), np.full(n, 2.0))
    b = _cases(np.r_[np.full(n - 10, 90.0), np.full(10, 10.0)], np.full(n, 0.5))
    sel = choose_prior_mean(("a", "b"), [a, b])
    assert sel.chosen == "a"  # b is 20 points worse, far beyond one standard error
    assert sel.scores["b"]["accuracy_pct"] == pytest.approx(70.0)
    assert sel.scores["a"]["n_cases"] == n


def test_within_one_standard_error_the_lower_nll_wins():
    # b loses 30 points on three cases and gains 30 on two: 0.75 points worse on average,
    # well within the standard error of the paired differences (about 1.7 points)
    acc_b = np.full(40, 60.0)
    acc_b[:3], acc_b[3:5] = 30.0, 90.0
    a = _cases(np.full(40, 60.0), np.full(40, 2.0))
    b = _cases(acc_b, np.full(40, 1.0))
    sel = choose_prior_mean(("a", "b"), [a, b])
    diff = 60.0 - acc_b
    se = diff.std(ddof=1) / np.sqrt(40)
    assert sel.scores["b"]["accuracy_se"] == pytest.approx(se)
    assert diff.mean() == pytest.approx(0.75) and diff.mean() < se
    assert sel.chosen == "b"  # so the lower NLL decides
    # the same loss on every case is outside one standard error (zero spread)
    c = _cases(np.full(40, 59.0), np.full(40, 1.0))
    assert choose_prior_mean(("a", "c"), [a, c]).chosen == "a"


def test_only_common_cases_count_and_no_case_keeps_the_default():
    a = _cases([90.0, 10.0], [1.0, 1.0])
    b = {("t0", 0.0): (90.0, 0.5), ("other", 1.0): (0.0, 9.0)}
    sel = choose_prior_mean(("a", "b"), [a, b])
    assert sel.scores["a"]["n_cases"] == 1 and sel.chosen == "b"
    assert choose_prior_mean(("a", "b"), [a, {}]).chosen == "a"
    assert choose_prior_mean(("a", "b"), [a, {}]).scores == {}


def test_auto_prior_mean_is_chosen_and_persisted(fitted_bcasnsc3, fitted_asnsc, tmp_path):
    m = fitted_bcasnsc3  # prior_mean="auto" (the default)
    assert set(m.selection_scores_) == {"constant_velocity", "zero"}
    # the rule of the module, applied to the stored figures, gives the fitted choice
    s = m.selection_scores_
    best = max(s, key=lambda k: s[k]["accuracy_pct"])
    within = [k for k in s if s[best]["accuracy_pct"] - s[k]["accuracy_pct"]
              <= s[k]["accuracy_se"] + 1e-12]
    assert m.prior_mean_ == min(within, key=lambda k: s[k]["nll"])
    assert m._heading_prior == (m.prior_mean_ == "constant_velocity")
    m2 = CASNSC.load(m.save(tmp_path / "m.pt"))
    assert m2.prior_mean_ == m.prior_mean_ and m2.selection_scores_ == m.selection_scores_
    # the paper's rows (count weights) keep the zero mean, with nothing chosen
    assert fitted_asnsc.prior_mean_ == "zero" and fitted_asnsc.selection_scores_ == {}
    assert CASNSC(transition_model="bayes", prior_mean="zero")._plan.prior_means == ("zero",)


def test_cv_results_is_one_table_of_every_choice(fitted_bcasnsc3, fitted_asnsc):
    """``cv_results_`` holds the prior-mean and rollout figures of the selection, the
    tempering grids and the behaviour context, one chosen option per stage, in columns of
    equal length; the prior-mean rows are ``selection_scores_``."""
    m = fitted_bcasnsc3
    t = m.cv_results_
    n = len(t["stage"])
    assert n > 0 and all(len(v) == n for v in t.values())
    stages = set(t["stage"])
    assert {"prior mean", "rollout", "temperature", "std scale"} <= stages
    for st in stages:
        assert sum(c for s_, c in zip(t["stage"], t["chosen"]) if s_ == st) == 1, st
    rows = {o: i for i, (s_, o) in enumerate(zip(t["stage"], t["option"])) if s_ == "prior mean"}
    assert set(rows) == set(m.selection_scores_)
    for o, i in rows.items():
        assert t["nll"][i] == m.selection_scores_[o]["nll"]
        assert t["chosen"][i] == (o == m.prior_mean_)
    beta = [float(o) for s_, o, c in zip(t["stage"], t["option"], t["chosen"])
            if s_ == "temperature" and c]
    assert beta == [m.temperature_]
    assert fitted_asnsc.cv_results_["stage"] == []  # the paper's row chooses nothing


def test_inner_models_share_the_dictionary_and_transition_model(fitted_bcasnsc3,
                                                                small_dataset):
    """The inner model of the second prior mean reuses the first's dictionary, segmentation
    and Pyro transition model, and predicts exactly as one fitted from scratch."""
    import numpy as np

    from bayes_casnsc.casnsc.fitting import prepare_tracks
    from bayes_casnsc.casnsc.tempering import inner_split, validation_cases

    m = fitted_bcasnsc3
    tracks = prepare_tracks(small_dataset.train, m.dt, m.min_segment)
    held = _selector(m, ("constant_velocity", "zero")).inner_models(
        tracks, small_dataset.scene, m.n_atoms_)
    (cv, val), (zero, val0) = held["constant_velocity"][0], held["zero"][0]
    assert val.ids == val0.ids
    assert zero.state.prior.model is cv.state.prior.model and zero.state.atoms is cv.state.atoms
    assert cv.state.prior_mean == "constant_velocity" and zero.state.prior_mean == "zero"
    assert zero.state.tempering == Tempering() and zero.state.behaviour_model is None
    inner, val1 = inner_split(tracks, m.seed, 1)[0]
    assert val1.ids == val.ids
    scratch = CASNSC(**(m.get_params() | dict(prior_mean="zero", temper=False, behaviours=(),
                                              rollout_speed="mean", speed_spread="none",
                                              progress=False)))
    scratch.fit(inner, small_dataset.scene)
    cases = validation_cases(val, small_dataset.scene, zero)
    obs, tn = [c.window.observed for c in cases], [c.window.t_now for c in cases]
    a = zero.predict_batch(obs, small_dataset.scene, tn)
    b = scratch.predict_batch(obs, small_dataset.scene, tn)
    np.testing.assert_array_equal(a.weights.numpy(), b.weights.numpy())
    np.testing.assert_array_equal(a.paths.numpy(), b.paths.numpy())


def test_auto_rollout_speed_is_the_model_fitted_with_its_choice(small_dataset, tmp_path):
    """``rollout_speed="auto"`` with ``speed_spread="auto"`` scores every (speed, spread)
    pair on the inner split's held-out cases (no model refitted) and is the model fitted
    with the pair it chose: same prior mean, tempering and predictions; saved and loaded
    with its choice. Light fits: the two are compared with each other."""
    from conftest import LIGHT_FIT
    from helpers import decision_windows

    from bayes_casnsc.transitions import TransitionModelConfig

    kw = dict(feature_set="casnsc3", transition_model="bayes", behaviours=("keep",),
              transition_config=TransitionModelConfig(svi_steps=60, num_samples=40),
              **LIGHT_FIT)
    auto = CASNSC(**kw).fit(small_dataset.train[:60], small_dataset.scene)
    assert (auto.rollout_speed, auto.speed_spread) == ("auto", "auto")  # the defaults
    assert auto.rollout_speed_ in ("mean", "chord")
    assert auto.speed_spread_ in ("none", "observed")
    assert set(auto.speed_scores_) == {"mean/none", "mean/observed", "chord/none",
                                       "chord/observed"}
    assert all(v["n_cases"] > 0 for v in auto.speed_scores_.values())
    fixed = CASNSC(rollout_speed=auto.rollout_speed_, speed_spread=auto.speed_spread_,
                   **kw).fit(small_dataset.train[:60], small_dataset.scene)
    assert fixed.speed_scores_ == {}
    assert (fixed.rollout_speed_, fixed.speed_spread_) == (auto.rollout_speed_,
                                                           auto.speed_spread_)
    assert (auto.rollout_rule, auto.spread_rule) == (auto.rollout_speed_, auto.speed_spread_)
    assert auto.prior_mean_ == fixed.prior_mean_
    assert (auto.temperature_, auto.std_scale_) == (fixed.temperature_, fixed.std_scale_)
    for w in decision_windows(small_dataset, 2):
        a = auto.predict(w.observed, small_dataset.scene, w.t_now)
        b = fixed.predict(w.observed, small_dataset.scene, w.t_now)
        np.testing.assert_allclose(a.paths, b.paths, atol=1e-9)
        np.testing.assert_allclose(a.std, b.std, atol=1e-9)
        np.testing.assert_allclose(a.weights, b.weights, atol=1e-9)
    loaded = CASNSC.load(auto.save(tmp_path / "m.pt"))
    assert (loaded.rollout_speed_, loaded.speed_spread_) == (auto.rollout_speed_,
                                                             auto.speed_spread_)
    assert loaded.speed_scores_ == auto.speed_scores_


def test_auto_rollout_choices_hold_out_once(small_dataset, monkeypatch):
    """The inner models are fitted with the first speed and spread, so that they do not hold
    tracks out themselves: one inner split, whatever the number of options."""
    from conftest import TEST_FIT

    from bayes_casnsc.casnsc import stages
    from bayes_casnsc.transitions import TransitionModelConfig

    calls = []
    original = stages.StageFitter.state

    def counted(self, *args, **kwargs):
        calls.append(args[3])  # the rollout rule of each fitted state
        return original(self, *args, **kwargs)

    monkeypatch.setattr(stages.StageFitter, "state", counted)
    m = CASNSC(feature_set="casnsc3", transition_model="bayes", behaviours=(),
               prior_mean="constant_velocity",
               transition_config=TransitionModelConfig(svi_steps=50, num_samples=20),
               **TEST_FIT).fit(small_dataset.train[:60], small_dataset.scene)
    # one inner state (one split, one prior mean) with the first rule, then the final one
    assert calls == [RolloutRule("mean", "none"), m.state_.rule]
    assert len(m.speed_scores_) == 4


def test_auto_rollout_is_the_papers_for_the_count_model(small_dataset):
    """With the counts ``"auto"`` is the paper's mean speed and no spread, as
    ``prior_mean="auto"`` is the paper's zero mean: nothing is held out for it; an explicit
    ``rollout_speed="chord"`` is kept."""
    from conftest import TEST_FIT

    m = CASNSC(feature_set="casnsc3", **TEST_FIT).fit(small_dataset.train[:60],
                                                     small_dataset.scene)
    assert (m.rollout_speed_, m.speed_spread_, m.speed_scores_) == ("mean", "none", {})
    assert (m.rollout_rule, m.spread_rule) == ("mean", "none")
    assert m.fit_cost() == CASNSC(feature_set="casnsc3", rollout_speed="mean",
                                  speed_spread="none").fit_cost()
    assert CASNSC(feature_set="casnsc3", rollout_speed="chord")._plan.rules == (
        RolloutRule("chord", "none"),)


def test_scores_and_spread_read_from_one_prediction_equal_predicting_again(small_dataset):
    """What ``fit`` reads from one prediction of the held-out cases per speed equals what the
    tempered copies and the copies with the observed spread predict (1e-10): the observed
    spread's std, the tempering chosen on it, and the held-out accuracy and NLL."""
    from conftest import TEST_FIT

    from bayes_casnsc.casnsc.selection import scores_from_cases
    from bayes_casnsc.casnsc.tempering import (
        held_out_cases,
        tempering_from_cases,
        with_observed_spread,
    )
    from bayes_casnsc.transitions import TransitionModelConfig

    tracks, scene = small_dataset.train[:60], small_dataset.scene
    m = CASNSC(feature_set="casnsc3", transition_model="bayes", behaviours=(),
               prior_mean="constant_velocity", rollout_speed="mean", speed_spread="none",
               transition_config=TransitionModelConfig(svi_steps=50, num_samples=20),
               **TEST_FIT).fit(tracks, scene)
    held = _selector(m, ("constant_velocity",)).inner_models(
        tracks, scene, m.n_atoms_)["constant_velocity"]
    assert held

    def with_rule(pairs, speed, spread):
        return [(p.with_rule(RolloutRule(speed, spread)), v) for p, v in pairs]

    for speed in ("mean", "chord"):
        none = held_out_cases(with_rule(held, speed, "none"), scene)
        pairs = with_rule(held, speed, "observed")
        direct = held_out_cases(pairs, scene)
        derived = with_observed_spread(none)
        assert len(direct) == len(derived) > 0
        for a, b in zip(direct, derived):
            np.testing.assert_allclose(a.paths, b.paths, atol=1e-10)
            np.testing.assert_allclose(a.std, b.std, rtol=1e-10)
        assert any((a.std > c.std + 1e-6).any() for a, c in zip(derived, none))
        temp = tempering_from_cases(derived)
        assert temp == tempering_from_cases(direct)
        # predicting again with the tempering in the state: its weights are softmax(beta ll
        # + lp) of its own candidates and its std is scaled, so read with beta and factor 1
        tempered = [(Predictor(dataclasses.replace(p.state, tempering=temp), p.config), v)
                    for p, v in pairs]
        slow = scores_from_cases(held_out_cases(tempered, scene),
                                 Tempering(temp.temperature, std_scale=1.0))
        fast = scores_from_cases(derived, temp)
        assert fast.keys() == slow.keys()
        for k in fast:
            np.testing.assert_allclose(fast[k], slow[k], rtol=1e-9, atol=1e-9)
