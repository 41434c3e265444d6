"""The intent correction: known answers, the set it returns, and its fit."""

import numpy as np
import pytest
import torch

from bayes_casnsc.casnsc.batch import with_intent_calibration
from bayes_casnsc.casnsc.intent_calibration import (
    IntentCalibration,
    candidate_ratio,
    fit_intent_calibration,
)
from bayes_casnsc.evaluation.intent import intent_class, intent_probabilities
from bayes_casnsc.exceptions import DataError
from bayes_casnsc.prediction import BatchPrediction

DT = 0.1


def test_known_answer_of_one_offset():
    cal = IntentCalibration(1.0, (0.0, np.log(3.0), 0.0, 0.0))
    q = cal.class_proba([[0.5, 0.5, 0.0, 0.0]])
    np.testing.assert_allclose(q, [[0.25, 0.75, 0.0, 0.0]], atol=1e-12)


def test_a_class_without_weight_gains_none_and_the_identity_is_the_identity():
    p = np.array([[0.9, 0.0, 0.1, 0.0], [0.25, 0.25, 0.25, 0.25]])
    q = IntentCalibration(0.3, (0.0, 2.0, -1.0, 1.0)).class_proba(p)
    assert q[0, 1] == 0.0 and q[0, 3] == 0.0
    np.testing.assert_allclose(q.sum(1), 1.0, atol=1e-12)
    np.testing.assert_allclose(IntentCalibration().class_proba(p), p, atol=1e-12)
    # a temperature alone (slope < 1) flattens without reordering
    flat = IntentCalibration(0.5).class_proba(p)[0]
    assert flat[0] < 0.9 and flat[2] > 0.1 and flat[0] > flat[2]


def _paths(classes_wanted):
    """Mean paths after a straight observation along +x, one per wanted class."""
    obs = np.stack([np.arange(25) * 0.12, np.zeros(25)], 1)  # (25, 2), 1.2 m/s
    t = np.arange(1, 51) * DT
    p0 = obs[-1]
    out = []
    for c in classes_wanted:
        if c == "straight":
            out.append(p0 + np.stack([1.2 * t, 0 * t], 1))
        elif c == "left":
            out.append(p0 + np.stack([0.3 * t, 1.2 * t], 1))
        elif c == "right":
            out.append(p0 + np.stack([0.3 * t, -1.2 * t], 1))
        else:
            out.append(p0 + np.stack([0.01 * t, 0 * t], 1))
    return obs, np.stack(out)


def test_the_reweighted_set_has_the_corrected_intent_and_keeps_ratios_within_a_class():
    names = ["straight", "straight", "left", "right", "stop"]
    obs, paths = _paths(names)
    assert list(intent_class(obs, paths, DT)) == [0, 0, 1, 2, 3]
    w = torch.tensor([[0.5, 0.3, 0.05, 0.05, 0.1]], dtype=torch.float64)
    cal = IntentCalibration(0.7, (0.0, 1.0, 0.5, -0.2))
    classes = torch.as_tensor(intent_class(obs[None], paths[None], DT))
    new = w * candidate_ratio(w, classes, cal)
    np.testing.assert_allclose(new.sum().item(), 1.0, atol=1e-12)
    p = intent_probabilities(obs, paths, w[0].numpy(), DT)
    np.testing.assert_allclose(intent_probabilities(obs, paths, new[0].numpy(), DT),
                               cal.class_proba(p), atol=1e-12)
    assert new[0, 0] / new[0, 1] == pytest.approx(0.5 / 0.3, rel=1e-12)


def test_the_batch_stage_keeps_the_weights_a_softmax_of_its_log_prior():
    names = ["straight", "left", "stop", "straight"]
    obs, paths = _paths(names)
    P, J, H = 2, 4, paths.shape[1]
    paths_b = torch.as_tensor(np.stack([paths, paths]))
    mask = torch.tensor([[True] * 4, [True, True, True, False]])
    ll = torch.tensor([[-1.0, -2.0, -0.5, -3.0], [-1.0, -1.5, -2.0, -torch.inf]],
                      dtype=torch.float64)
    lp = torch.tensor([[-0.2, -3.0, -2.0, -1.0], [-0.5, -2.5, -2.0, -torch.inf]],
                      dtype=torch.float64)
    beta = 0.3
    w = torch.softmax(beta * ll.nan_to_num(neginf=0.0) + lp, 1) * mask
    w = w / w.sum(1, keepdim=True)
    pred = BatchPrediction(paths=paths_b, std=torch.ones(P, J, H, dtype=torch.float64),
                           weights=w, mask=mask, atoms=torch.zeros(P, J, dtype=torch.long),
                           log_likelihoods=ll, log_prior=lp,
                           source_atom=torch.zeros(P, dtype=torch.long),
                           source_log_likelihoods=torch.zeros(P, 1, dtype=torch.float64),
                           p0=torch.as_tensor(np.stack([obs[-1], obs[-1]])),
                           t_now=torch.zeros(P, dtype=torch.float64),
                           t=torch.arange(1, H + 1, dtype=torch.float64) * DT)
    cal = IntentCalibration(0.5, (0.0, 1.5, 0.5, 0.8))
    out = with_intent_calibration(pred, cal, np.stack([obs, obs]), DT)
    again = torch.softmax(beta * out.log_likelihoods.nan_to_num(neginf=0.0) + out.log_prior, 1)
    np.testing.assert_allclose(again[mask].numpy(), out.weights[mask].numpy(), atol=1e-12)
    assert out.weights[1, 3] == 0.0
    for i in range(P):
        m = mask[i].numpy()
        p = intent_probabilities(obs, paths[m], w[i].numpy()[m], DT)
        np.testing.assert_allclose(
            intent_probabilities(obs, paths[m], out.weights[i].numpy()[m], DT),
            cal.class_proba(p), atol=1e-10)


def test_the_fit_recovers_a_known_correction():
    rng = np.random.default_rng(3)
    N = 20000
    p = rng.dirichlet(np.ones(4) * 0.7, size=N)
    true = IntentCalibration(0.5, (0.0, 1.0, -0.5, 0.7))
    q = true.class_proba(p)
    y = np.array([rng.choice(4, p=row) for row in q])
    cal = fit_intent_calibration(p, y)
    assert cal.slope == pytest.approx(0.5, abs=0.05)
    np.testing.assert_allclose(cal.bias, true.bias, atol=0.1)
    assert cal.scores["fitted"]["log_score"] > cal.scores["none"]["log_score"]
    assert cal.scores["fitted"]["n_windows"] == N


def test_calibrated_probabilities_are_left_nearly_alone():
    rng = np.random.default_rng(4)
    p = rng.dirichlet(np.ones(4), size=5000)
    y = np.array([rng.choice(4, p=row) for row in p])
    cal = fit_intent_calibration(p, y)
    assert cal.slope == pytest.approx(1.0, abs=0.08)
    np.testing.assert_allclose(cal.bias, 0.0, atol=0.15)


def test_too_few_windows_keep_the_identity_and_bad_shapes_are_named():
    cal = fit_intent_calibration(np.full((5, 4), 0.25), np.zeros(5, dtype=int))
    assert cal.is_identity and not cal.scores
    with pytest.raises(DataError, match="proba"):
        fit_intent_calibration(np.full((30, 3), 1 / 3), np.zeros(30, dtype=int))


def test_state_round_trip():
    cal = IntentCalibration(0.4, (0.0, 0.1, 0.2, 0.3), {"none": {"log_score": -1.0}})
    assert IntentCalibration.from_state(cal.to_state()) == cal


@pytest.fixture(scope="module")
def calibrated(small_dataset):
    """A light B-CASNSC-3 with the turn behaviours and the intent correction."""
    from bayes_casnsc import CASNSC
    from bayes_casnsc.transitions import TransitionModelConfig

    train = small_dataset.train.subset(list(small_dataset.train.ids)[:40])
    return CASNSC(feature_set="casnsc3", transition_model="bayes", n_atoms=6, gp_iters=5,
                  max_points_per_gp=60, dict_max_iter=30,
                  behaviours=("keep", "wait", "left", "right"), calibrate_intent=True,
                  transition_config=TransitionModelConfig(svi_steps=100, num_samples=50)
                  ).fit(train, small_dataset.scene)


def test_a_fitted_model_corrects_every_set_it_predicts(calibrated, small_dataset):
    from dataclasses import replace

    from bayes_casnsc.casnsc.predictor import Predictor
    from bayes_casnsc.evaluation.protocols import sliding_cases

    m = calibrated
    ic = m.intent_calibration_
    assert ic is not None and not ic.is_identity
    assert set(ic.scores) == {"none", "fitted"} and ic.scores["none"]["n_windows"] >= 20
    assert ic.scores["fitted"]["log_score"] >= ic.scores["none"]["log_score"] - 1e-9
    cv = m.cv_results_
    rows = [i for i, s in enumerate(cv["stage"]) if s == "intent calibration"]
    assert [cv["option"][i] for i in rows] == ["none", "fitted"]
    assert [cv["chosen"][i] for i in rows] == [False, True]
    cases = sliding_cases(small_dataset.test)[:12]
    obs = [c.window.observed for c in cases]
    t_now = [c.window.t_now for c in cases]
    scene = small_dataset.scene
    got = m.predict_batch(obs, scene, t_now)
    plain = Predictor(replace(m.state_, intent_calibration=None),
                      m.predictor().config).predict_batch(obs, scene, t_now)
    assert torch.equal(got.paths, plain.paths) and torch.equal(got.std, plain.std)
    for i, o in enumerate(obs):
        k = plain.mask[i].numpy()
        before = intent_probabilities(o.xy, plain.paths[i].numpy()[k],
                                      plain.weights[i].numpy()[k], m.dt)
        after = intent_probabilities(o.xy, got.paths[i].numpy()[k], got.weights[i].numpy()[k],
                                     m.dt)
        np.testing.assert_allclose(after, ic.class_proba(before), atol=1e-9)


def test_calibrate_intent_is_checked_and_idle_without_behaviours():
    from bayes_casnsc import CASNSC
    from bayes_casnsc.exceptions import ParameterError

    with pytest.raises(ParameterError, match="calibrate_intent"):
        CASNSC(transition_model="bayes", calibrate_intent="yes")._validate_params()
    with pytest.raises(ParameterError, match="calibrate_intent"):
        CASNSC(calibrate_intent=True)._validate_params()  # counts: no behaviours


def test_the_correction_is_saved_and_off_by_default(calibrated, fitted_bcasnsc3, tmp_path):
    from bayes_casnsc import CASNSC

    assert fitted_bcasnsc3.intent_calibration_ is None
    loaded = CASNSC.load(calibrated.save(tmp_path / "m.pt"))
    assert loaded.intent_calibration_ == calibrated.intent_calibration_
