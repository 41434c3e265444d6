"""The intent and spatial scores in the records and tables, and the Base rates reference."""

import json

import numpy as np
import pytest

from bayes_casnsc import ConstantVelocity
from bayes_casnsc.baselines import BaseRates
from bayes_casnsc.data.tracks import Track, TrackSet
from bayes_casnsc.evaluation import cross_validate, table_markdown
from bayes_casnsc.evaluation.intent import INTENTS, intent_class
from bayes_casnsc.evaluation.protocols import sliding_cases
from bayes_casnsc.evaluation.scoring import calibration_keys, evaluate_case
from bayes_casnsc.exceptions import DataError

DT = 0.1


def _walk(tid, heading_deg, turn_deg=0.0, speed=1.3, n=120, stop_at=None):
    """A track walking at ``speed``, turning by ``turn_deg`` after 4 s, or stopping at
    ``stop_at`` seconds."""
    t = DT * np.arange(n)
    head = np.radians(heading_deg + np.where(t > 4.0, turn_deg, 0.0))
    v = speed * np.c_[np.cos(head), np.sin(head)]
    if stop_at is not None:
        v[t >= stop_at] = 0.0
    xy = np.cumsum(v * DT, axis=0)
    return Track(tid, t, xy)


def _tracks():
    return TrackSet([_walk("s0", 0), _walk("s1", 90), _walk("l0", 0, 90), _walk("r0", 45, -90),
                     _walk("p0", 0, stop_at=4.0)])


def test_base_rates_are_the_training_windows_class_frequencies():
    tracks = _tracks()
    br = BaseRates().fit(tracks)
    cases = sliding_cases(tracks)
    cls = intent_class(np.stack([c.window.observed.xy for c in cases]),
                       np.stack([c.window.future.xy for c in cases]), DT)
    np.testing.assert_allclose(br.rates_, np.bincount(cls, minlength=4) / len(cls))
    assert br.n_windows_ == len(cases)
    assert br.rates_[INTENTS.index("left")] > 0 and br.rates_[INTENTS.index("right")] > 0
    # the same probabilities for every observation, on constant velocity's path
    w = cases[0].window
    pred, cvm = br.predict(w.observed, None, w.t_now), ConstantVelocity().fit().predict(
        w.observed, None, w.t_now)
    np.testing.assert_array_equal(pred.paths, cvm.paths)
    np.testing.assert_array_equal(pred.info["intent"], br.rates_)
    assert pred.method == "Base rates"
    with pytest.raises(DataError, match="pass tracks"):
        BaseRates().fit()


def test_records_score_the_sets_own_intent_and_batch_equals_case_by_case():
    tracks = _tracks()
    cases = sliding_cases(tracks)
    cvm, br = ConstantVelocity().fit(), BaseRates().fit(tracks)
    for model in (cvm, br):
        preds = [model.predict(c.window.observed, None, c.window.t_now) for c in cases]
        batch = calibration_keys(preds, cases)
        for p, c, b in zip(preds, cases, batch):
            one = evaluate_case(p, c)
            for k, v in b.items():
                assert one[k] == v, k
            proba = np.asarray(b["intent_proba"])
            assert proba.sum() == pytest.approx(1.0)
            # log score with the 1e-3 floor, Brier over the four classes
            assert b["intent_log_score"] == pytest.approx(
                np.log(max(proba[b["intent_true"]], 1e-3)))
            onehot = np.eye(4)[b["intent_true"]]
            assert b["intent_brier"] == pytest.approx(((proba - onehot) ** 2).sum())
            assert set(b["coverage_curve"]) == {"t_s", "50", "80", "95"}
            assert b["coverage_curve"]["t_s"] == pytest.approx([1.0, 2.0, 3.0, 4.0, 5.0])
            assert b["coverage_95"] >= b["coverage_80"] >= b["coverage_50"]
            assert b["energy_score"] > 0
    # constant velocity puts all its mass on its own path's class
    p = cvm.predict(cases[0].window.observed, None, cases[0].window.t_now)
    assert sorted(evaluate_case(p, cases[0])["intent_proba"]) == [0.0, 0.0, 0.0, 1.0]


def test_table_has_the_intent_and_spatial_keys_and_both_references(small_dataset):
    tracks = small_dataset.train.concat(small_dataset.test)
    res = cross_validate({"CVM": ConstantVelocity, "Base rates": BaseRates}, tracks,
                         small_dataset.scene, protocol="sliding", folds=2, seed=0,
                         dataset="unit", max_cases_per_fold=60)
    table = res.table()
    json.dumps(table)
    cvm, br = table["rows"]
    for row in (cvm, br, *br["strata"].values()):
        for key in ("intent_log_score", "intent_brier", "intent_ece", "coverage_80",
                    "coverage_95", "energy_score"):
            assert np.isfinite(row[key]), key
            lo, hi = row["ci95"][key]
            assert lo <= row[key] + 1e-12 and row[key] <= hi + 1e-12, key
        assert len(row["coverage_curve"]["95"]) == 5
    # the same paths: the spatial figures are equal, only the intent differs
    assert br["energy_score"] == cvm["energy_score"]
    assert br["coverage_95"] == cvm["coverage_95"]
    assert br["paired"]["vs"] == "CVM" and cvm["paired_base_rates"]["vs"] == "Base rates"
    d, e = br["paired"]["intent_log_score"], cvm["paired_base_rates"]["intent_log_score"]
    assert d["diff"] == pytest.approx(-e["diff"])
    assert "paired_base_rates" not in br and "paired" not in cvm
    assert set(br["paired"]["strata"]) == set(br["strata"])
    md = table_markdown(table)
    assert "Intent log score" in md and "paired differences against Base rates" in md


def test_merged_scoring_counts_duplicates_as_one_hypothesis():
    """Two indistinguishable candidates on the truth split the weight: matched to one, the
    Brier score calls half of it wrong; merged for the scoring, the one hypothesis is right.
    The prediction itself is unchanged."""
    from bayes_casnsc.evaluation.scoring import merged_keys
    from bayes_casnsc.prediction import PredictionSet

    tracks = _tracks()
    case = sliding_cases(tracks)[0]
    cvm = ConstantVelocity().fit().predict(case.window.observed, None, case.window.t_now)
    far = cvm.paths[0] + np.array([0.0, 30.0]) * cvm.t[:, None] / cvm.t[-1]
    pred = PredictionSet(paths=np.stack([cvm.paths[0], cvm.paths[0] + 1e-3, far]),
                         std=np.repeat(cvm.std, 3, 0), weights=np.array([0.45, 0.45, 0.1]),
                         atoms=np.array([-2, 3, 4]), t=cvm.t, t_now=cvm.t_now, p0=cvm.p0)
    rec = evaluate_case(pred, case)
    assert rec["brier"] > 0.5  # the matched candidate holds 0.45
    assert rec["brier_merged"] == pytest.approx((1 - 0.9) ** 2 + 0.1 ** 2)
    assert sorted(w for w, _ in rec["calib_merged"]) == pytest.approx([0.1, 0.9])
    assert merged_keys(pred, case) == {k: rec[k] for k in ("brier_merged", "calib_merged")}
    np.testing.assert_array_equal(pred.weights, [0.45, 0.45, 0.1])
