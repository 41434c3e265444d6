import json

import numpy as np
import pytest
from conftest import CV_KW

from bayes_casnsc import ConstantVelocity
from bayes_casnsc.data.tracks import Track
from bayes_casnsc.evaluation import (
    FoldModels,
    case_stratum,
    cross_validate,
    decision_cases,
    evaluate_transfer,
    kfold_split,
    make_cases,
    sliding_cases,
    table_markdown,
)
from bayes_casnsc.exceptions import DataError, ParameterError


def test_kfold_split_by_track_is_a_partition():
    ids = [f"t{i}" for i in range(23)]
    folds = kfold_split(ids, 5, seed=3)
    tests = [set(te) for _, te in folds]
    assert set().union(*tests) == set(ids)
    assert sum(len(t) for t in tests) == len(ids)
    for tr, te in folds:
        assert not set(tr) & set(te)
        assert set(tr) | set(te) == set(ids)
    assert folds == kfold_split(ids, 5, seed=3)
    with pytest.raises(ParameterError, match="folds"):
        kfold_split(ids, 1)
    with pytest.raises(DataError, match="cannot split 3"):
        kfold_split(ids[:3], 5)


def test_decision_cases_end_at_corner_zone_entry(small_dataset):
    cases = decision_cases(small_dataset.test, small_dataset.scene)
    assert len(cases) >= 0.9 * len(small_dataset.test)
    zones = small_dataset.scene.map
    for c in cases:
        obs = c.window.observed
        assert len(obs) == 26 and len(c.window.future) == 50
        inside = zones.corner_zone_index(obs.xy) >= 0
        assert inside[-1] and not inside[:-1].any()
        tr = small_dataset.test.by_id(c.track_id)
        assert c.window.t_now == pytest.approx(tr.info["decision_time"], abs=0.11)


def test_sliding_cases_and_strata(small_dataset):
    cases = sliding_cases(small_dataset.test)
    assert {c.stratum for c in cases} == {"straight", "turning"}
    for c in cases:
        assert c.window.observed.t[-1] - c.window.observed.t[0] == pytest.approx(2.5)
    # windows are 1 s apart within a track
    t0 = [c.window.t_now for c in cases if c.track_id == cases[0].track_id]
    d = np.diff(t0)
    assert np.all(d >= 1.0 - 1e-6) and np.allclose(d, np.round(d), atol=1e-6)


def _window(heading_last_deg: float, future_deg: float, future_speed: float):
    """An observation walking east at 1.3 m/s whose last 0.5 s turn to ``heading_last_deg``,
    then a future at ``future_speed`` towards ``future_deg``."""
    dt = 0.1
    obs = [np.zeros(2)]
    for i in range(25):
        a = np.radians(heading_last_deg) if i >= 20 else 0.0
        obs.append(obs[-1] + 1.3 * dt * np.array([np.cos(a), np.sin(a)]))
    fd = np.radians(future_deg)
    fut = [obs[-1] + (h + 1) * dt * future_speed * np.array([np.cos(fd), np.sin(fd)])
           for h in range(50)]
    xy = np.array(obs + fut)
    tr = Track("t", dt * np.arange(len(xy)), xy)
    return tr.window(2.5)


def test_case_stratum_reads_the_ground_truth_only():
    assert case_stratum(_window(0.0, 0.0, 1.3)) == "straight"
    assert case_stratum(_window(0.0, 60.0, 1.3)) == "turning"
    assert case_stratum(_window(0.0, 10.0, 0.2)) == "stopping"
    # a pedestrian already turning at the end of the observation and going on that way:
    # the constant-velocity heading (last 0.5 s) points at 60 deg, the observed chord near 0:
    # the future at 60 deg is a turn from the chord, whatever CVM's heading says
    assert case_stratum(_window(60.0, 60.0, 1.3)) == "turning"
    assert case_stratum(_window(0.0, 29.0, 1.3)) == "straight"
    assert case_stratum(_window(0.0, 31.0, 1.3), turn_deg=30.0) == "turning"


def test_cross_validate_cvm_table_follows_the_contract(small_dataset):
    tracks = small_dataset.train.concat(small_dataset.test)
    res = cross_validate({"CVM": ConstantVelocity}, tracks, small_dataset.scene,
                         protocol="sliding", folds=3, seed=0, dataset="unit",
                         max_cases_per_fold=120)  # a seeded subset: AUC is slow per case
    table = res.table()
    json.dumps(table)
    assert table["protocol"] == "sliding" and table["folds"] == 3
    row = table["rows"][0]
    for key in ("accuracy_pct", "mhd_m", "auc_m2", "time_s", "ade_m", "fde_m"):
        assert np.isfinite(row[key])
        lo, hi = row["ci95"][key]
        assert lo <= row[key] <= hi
    for key in ("nll", "ece", "brier"):
        assert key in row
    # constant velocity is right when pedestrians walk straight, not when they turn
    assert row["strata"]["straight"]["accuracy_pct"] > 90
    assert row["strata"]["turning"]["accuracy_pct"] < row["strata"]["straight"]["accuracy_pct"] - 30
    assert "paired" not in row  # the reference has no difference with itself
    md = table_markdown(table)
    assert "| CVM |" in md and "stratum: turning" in md
    with pytest.raises(ParameterError, match="protocol must be one of"):
        cross_validate({"CVM": ConstantVelocity}, tracks, small_dataset.scene, protocol="x")


def test_calibration_fields_for_a_single_candidate_method(small_dataset):
    """CVM has one candidate of weight 1: Brier = 1 - hit, ECE = 1 - hit rate."""
    res = cross_validate({"CVM": ConstantVelocity}, small_dataset.train, small_dataset.scene,
                         folds=2, seed=0)
    recs = [r for r in res.records if r["method"] == "CVM"]
    hits = np.array([r["calib"][0][1] for r in recs], dtype=float)
    for r in recs:
        assert r["calib"][0][0] == pytest.approx(1.0)
        assert r["brier"] == pytest.approx(1.0 - float(r["calib"][0][1]))
        assert np.isfinite(r["nll"])
    row = res.table()["rows"][0]
    assert row["ece"] == pytest.approx(1.0 - hits.mean())
    assert row["brier"] == pytest.approx(1.0 - hits.mean())
    lo, hi = row["ci95"]["ece"]
    assert lo <= row["ece"] <= hi
    conf, hit = res.reliability("CVM")
    assert conf.shape == hit.shape == (len(recs),)


def test_protocol_arguments_are_checked(small_dataset):
    with pytest.raises(ParameterError, match="needs a scene"):
        decision_cases(small_dataset.test, None)
    with pytest.raises(ParameterError, match="step_s"):
        sliding_cases(small_dataset.test, step_s=0.0)
    with pytest.raises(ParameterError, match="protocol"):
        make_cases("bogus", small_dataset.test, small_dataset.scene)
    by_name = make_cases("decision", small_dataset.test, small_dataset.scene)
    direct = decision_cases(small_dataset.test, small_dataset.scene)
    assert [c.case_id for c in by_name] == [c.case_id for c in direct]


class _Recorder:
    """A constant-velocity model that counts its fits (to check the fit hook's model)."""

    def __init__(self):
        self.cvm = ConstantVelocity()

    def fit(self, tracks, scene):
        self.cvm.fit(tracks, scene)
        self.n_train = len(tracks)
        return self

    def predict(self, observed, scene, t_now):
        return self.cvm.predict(observed, scene, t_now)


def test_hooks_see_every_fit_and_prediction_and_do_not_change_records(small_dataset):
    tracks = small_dataset.train
    fits, preds = [], []
    res = cross_validate({"CVM": ConstantVelocity, "REC": _Recorder}, tracks,
                         small_dataset.scene, folds=2, seed=0, max_cases_per_fold=5,
                         on_fit=lambda f, n, m, tr: fits.append((f, n, m, len(tr))),
                         on_prediction=lambda f, n, c, p: preds.append((f, n, c.case_id, p)))
    assert [(f, n) for f, n, _, _ in fits] == [(0, "CVM"), (0, "REC"), (1, "CVM"), (1, "REC")]
    assert all(m.n_train == n for _, name, m, n in fits if name == "REC")
    assert [(f, n, c) for f, n, c, _ in preds] == [(r["fold"], r["method"], r["case_id"])
                                                   for r in res.records]
    assert all(np.isclose(p.weights.sum(), 1.0) for *_, p in preds)
    plain = cross_validate({"CVM": ConstantVelocity, "REC": _Recorder}, tracks,
                           small_dataset.scene, folds=2, seed=0, max_cases_per_fold=5)
    strip = [{k: v for k, v in r.items() if k != "time_s"} for r in res.records]
    assert strip == [{k: v for k, v in r.items() if k != "time_s"} for r in plain.records]
    with pytest.raises(ParameterError, match="on_fit"):
        cross_validate({"CVM": ConstantVelocity}, tracks, small_dataset.scene, on_fit=1)


def test_first_fold_keeps_the_models_train_tracks_and_cases(small_dataset):
    tracks = small_dataset.train
    res = cross_validate({"CVM": ConstantVelocity}, tracks, small_dataset.scene, folds=2,
                         seed=0, max_cases_per_fold=4)
    fold = res.first_fold
    assert isinstance(fold, FoldModels)
    assert list(fold.models) == ["CVM"]
    assert len(fold.cases) == 4
    assert [c.case_id for c in fold.cases] == [r["case_id"] for r in res.records
                                              if r["fold"] == 0]
    test_ids = {c.track_id for c in fold.cases}
    assert not test_ids & set(fold.train.ids)
    with pytest.raises(AttributeError):
        fold.train = None  # frozen


def test_transfer_fits_once_and_scores_every_target_case(small_dataset):
    seen = []
    res = evaluate_transfer({"CVM": ConstantVelocity}, small_dataset.train, small_dataset.scene,
                            small_dataset.test, small_dataset.scene,
                            on_fit=lambda f, n, m, tr: seen.append((f, n)))
    assert seen == [(0, "CVM")]
    assert res.folds == 1 and res.n_cases == len(decision_cases(small_dataset.test,
                                                                 small_dataset.scene))
    assert set(res.fit_time_s) == {"CVM"} and len(res.fit_time_s["CVM"]) == 1


def _record(method, case, track, stratum, acc, fde):
    return {"method": method, "fold": 0, "case_id": case, "track_id": track, "stratum": stratum,
            "time_s": 0.0, "accuracy_pct": acc, "mhd_m": fde, "auc_m2": 1.0, "ade_m": fde,
            "fde_m": fde, "min_ade_m": fde, "min_fde_m": fde, "nll": 1.0, "brier": 0.0,
            "brier_min_fde_m": fde, "calib": [(1.0, True)]}


def test_paired_differences_against_cvm_are_per_case_and_clustered_by_track():
    from bayes_casnsc.evaluation import results_table

    rng = np.random.default_rng(0)
    recs = []
    for t in range(12):
        for w in range(5):
            cid, s = f"{t}@{w}", ("turning" if w == 0 else "straight")
            fde = float(rng.uniform(1, 2))
            recs.append(_record("CVM", cid, t, s, 100.0 if s == "straight" else 0.0, fde))
            # the other method is better by 50 points on turning, 0.5 m better everywhere
            recs.append(_record("M", cid, t, s, 100.0 if s == "straight" else 50.0, fde - 0.5))
    table = results_table(recs, ["CVM", "M"], dataset="u", protocol="sliding", folds=2, seed=0)
    p = table["rows"][1]["paired"]
    assert p["vs"] == "CVM" and p["n_cases"] == 60
    assert p["fde_m"]["diff"] == pytest.approx(-0.5) and p["fde_m"]["ci95"] == pytest.approx([-0.5, -0.5])
    assert p["strata"]["turning"]["accuracy_pct"]["diff"] == pytest.approx(50.0)
    assert p["strata"]["straight"]["accuracy_pct"]["diff"] == pytest.approx(0.0)
    assert p["accuracy_pct"]["n_clusters"] == 12
    assert "paired differences against CVM" in table_markdown(table)


def test_paired_difference_interval_widens_when_cases_cluster():
    from bayes_casnsc.evaluation.metrics import paired_difference

    rng = np.random.default_rng(1)
    track_effect = np.repeat(rng.normal(0, 1, 20), 10)  # 20 tracks of 10 correlated windows
    d = track_effect + rng.normal(0, 0.1, 200)
    per_case = paired_difference(d, np.zeros(200), np.arange(200))
    per_track = paired_difference(d, np.zeros(200), np.repeat(np.arange(20), 10))
    def w(r):
        return r["ci95"][1] - r["ci95"][0]

    assert per_case["diff"] == pytest.approx(per_track["diff"])
    assert w(per_track) > 2 * w(per_case)
    lo, hi = per_track["ci95"]
    assert lo < d.mean() < hi
    with pytest.raises(DataError, match="same length"):
        paired_difference(d, d[:5], np.arange(200))


@pytest.mark.slow
def test_parallel_folds_give_the_serial_records(small_dataset, cv_methods, serial_and_jobs2_cv):
    serial, par = serial_and_jobs2_cv
    key = lambda r: (r["method"], r["fold"], r["case_id"])  # noqa: E731
    a, b = sorted(serial.records, key=key), sorted(par.records, key=key)
    assert len(a) > 0 and [key(r) for r in a] == [key(r) for r in b]
    for ra, rb in zip(a, b):
        assert ra["accuracy_pct"] == pytest.approx(rb["accuracy_pct"], abs=1e-6)
        assert ra["fde_m"] == pytest.approx(rb["fde_m"], abs=1e-6)
    assert set(par.first_fold.models) == {"CVM", "ASNSC"}
    assert len(par.fit_time_s["ASNSC"]) == 2
    with pytest.raises(ParameterError, match="use jobs=1 with hooks"):
        cross_validate(cv_methods, small_dataset.train[:40], small_dataset.scene, jobs=2,
                       on_fit=lambda *a: None, **CV_KW)
