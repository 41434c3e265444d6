import csv
import json
from collections import defaultdict

import numpy as np
import pytest

from bayes_casnsc.cli import CSV_COLUMNS, main, predictions_csv
from bayes_casnsc.evaluation.intent import INTENTS
from bayes_casnsc.features import get_feature_set
from bayes_casnsc.methods import QUICK, standard_methods

SMALL = "synthetic:seed=2,n_train=40,n_test=10"


def test_standard_methods_rows_and_quick_sizes():
    methods, skipped = standard_methods(quick=True, seed=3)
    names = ["CVM", "Base rates"] + [get_feature_set(f).method_name
                                     for f in ("asnsc", "casnsc1", "casnsc2", "casnsc3")]
    assert list(methods) == names[:3] + ["ASNSC-CV"] + names[3:] + ["B-CASNSC-3"]
    cv = methods["ASNSC-CV"]()
    assert cv.prior_mean == "constant_velocity" and cv.behaviours == ("keep",)
    assert skipped == []
    est = methods["CASNSC-3"]()
    assert all(getattr(est, k) == v for k, v in QUICK.items())
    assert est.seed == 3 and est.feature_set == "casnsc3"
    bayes = methods["B-CASNSC-3"]()
    assert bayes.transition_model == "bayes" and bayes.n_atoms == QUICK["n_atoms"]
    assert bayes.transition_config.svi_steps == cv.transition_config.svi_steps == 300
    full = standard_methods(quick=False)[0]["ASNSC"]()
    assert full.n_atoms == type(full)().n_atoms  # the estimator's default
    assert standard_methods(quick=False)[0]["B-CASNSC-3"]().transition_config is None
    with pytest.raises(TypeError):
        QUICK["n_atoms"] = 1  # read-only


def test_standard_methods_without_a_scene_skip_the_context_rows():
    methods, skipped = standard_methods(scene_available=False)
    assert list(methods) == ["CVM", "Base rates", "ASNSC", "ASNSC-CV"]  # ASNSC-CV needs no map
    assert len(skipped) == 3 and all("needs a scene" in s for s in skipped)
    assert skipped[0].startswith("CASNSC-1:")


@pytest.mark.slow
@pytest.mark.usefixtures("light_quick")
def test_reproduce_writes_the_results_contract(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["reproduce", "--data", SMALL, "--quick", "--folds", "2", "--out", str(out),
               "--no-progress", "--methods", "CVM,Oracle,Base rates,ASNSC"])
    assert rc == 0
    table = json.loads((out / "table1.json").read_text())
    assert {"dataset", "protocol", "n_cases", "folds", "seed", "rows"} <= set(table)
    assert table["protocol"] == "decision" and table["folds"] == 2
    assert [r["method"] for r in table["rows"]] == ["CVM", "Oracle", "Base rates", "ASNSC"]
    asnsc = table["rows"][3]
    for key in ("intent_log_score", "intent_brier", "intent_ece", "coverage_80",
                "coverage_95", "energy_score"):  # the results contract's intent and space keys
        assert np.isfinite(asnsc[key]) and key in asnsc["strata"]["turning"]
    assert asnsc["paired"]["vs"] == "CVM" and asnsc["paired_base_rates"]["vs"] == "Base rates"
    assert "intent_log_score" in asnsc["paired_base_rates"]["strata"]["turning"]
    cvm, oracle = table["rows"][:2]  # the simulator's truth: the best any predictor reaches
    assert oracle["nll"] < cvm["nll"] and oracle["ece"] < cvm["ece"]
    for row in table["rows"]:
        for key in ("accuracy_pct", "mhd_m", "auc_m2", "time_s", "ade_m", "fde_m"):
            assert np.isfinite(row[key])
            assert len(row["ci95"][key]) == 2
    assert (out / "table1.md").read_text().count("| ASNSC |") >= 1
    assert (out / "atoms.png").stat().st_size > 0
    assert (out / "predictions.png").stat().st_size > 0
    assert "| CVM |" in capsys.readouterr().out


@pytest.fixture(scope="module")
def csv_model(tmp_path_factory):
    """``simulate`` (30 + 5 tracks) and ``fit --quick --n-atoms 8`` on its CSV, once for the
    tests that read the model: ``(tracks.csv, m.pt)``."""
    folder = tmp_path_factory.mktemp("csv_model")
    assert main(["simulate", "--out", str(folder), "--n-train", "30", "--n-test", "5"]) == 0
    csv, model = folder / "tracks.csv", folder / "m.pt"
    assert main(["fit", "--data", f"csv:{csv}", "--quick", "--n-atoms", "8", "--model-out",
                 str(model), "--no-progress"]) == 0
    return csv, model


@pytest.mark.slow
def test_fit_predict_and_csv_without_scene(csv_model, tmp_path, capsys):
    csv, model = csv_model
    capsys.readouterr()
    assert main(["info", str(model)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["method"] == "ASNSC" and info["n_atoms"] == 8 and info["behaviours"] is None
    assert info["n_train_tracks"] == 35 and info["params"]["n_atoms"] == 8
    assert info["prior_mean"] == "zero" and info["scene"] is None
    assert info["trained_on"]["n_tracks"] == 35
    assert np.isfinite(info["novelty"]["likelihood"]["threshold"])
    assert len(info["trained_on"]["extent"]) == 4
    assert main(["predict", "--model", str(model), "--data", f"csv:{csv}", "--track-id",
                 "syn0003", "--out", str(tmp_path / "p.json"),
                 "--figure", str(tmp_path / "p.png")]) == 0
    pred = json.loads((tmp_path / "p.json").read_text())
    assert np.isclose(sum(pred["weights"]), 1.0)
    assert "novel" in pred and isinstance(pred["novel"], bool)
    assert main(["predict", "--model", str(model), "--data", f"csv:{csv}", "--track-id",
                 "syn0003", "--out", str(tmp_path / "p.csv")]) == 0
    _, rows = _read_csv(tmp_path / "p.csv")  # the long form of predict --all, one track
    assert {r["track_id"] for r in rows} == {"syn0003"}
    assert len(rows) == len(pred["weights"]) * 50
    assert main(["predict", "--model", str(model), "--data", f"csv:{csv}", "--all",
                 "--out", str(tmp_path / "all.jsonl")]) == 0
    sets = [json.loads(x) for x in (tmp_path / "all.jsonl").read_text().splitlines()]
    assert len(sets) == 35 and all(np.isclose(sum(s["weights"]), 1.0) for s in sets)
    one = next(s for s in sets if s["track_id"] == "syn0003")
    np.testing.assert_allclose(one["paths"], pred["paths"], atol=1e-9)  # batch = single
    assert np.asarray(pred["paths"]).shape[1:] == (50, 2)
    # a CSV without a scene: the decision protocol and the context rows are skipped, loudly
    out = tmp_path / "r"
    assert main(["reproduce", "--data", f"csv:{csv}", "--quick", "--folds", "2", "--out",
                 str(out), "--no-progress", "--no-figures", "--methods", "CVM"]) == 0
    table = json.loads((out / "table1.json").read_text())
    assert table["protocol"] == "sliding"
    assert any("decision protocol" in s for s in table["skipped"])
    assert "skipped: decision protocol" in capsys.readouterr().err


def _read_csv(path):
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        return reader.fieldnames, list(reader)


def _sets_from_csv_rows(rows):
    """The prediction-set dicts of ``predict --all``'s JSON Lines, rebuilt from the long CSV."""
    by_track = defaultdict(list)
    for r in rows:
        by_track[r["track_id"]].append(r)
    sets = []
    for tid, rs in by_track.items():
        J = 1 + max(int(r["candidate"]) for r in rs)
        H = max(int(r["step"]) for r in rs)
        assert len(rs) == J * H
        grid = {(int(r["candidate"]), int(r["step"])): r for r in rs}
        first = [grid[j, 1] for j in range(J)]
        sets.append({
            "track_id": tid, "t_now": float(rs[0]["t_now"]), "method": rs[0]["method"],
            "source_atom": int(rs[0]["source_atom"]),
            "p0": [float(rs[0]["p0_x"]), float(rs[0]["p0_y"])],
            "t": [float(grid[0, h]["t"]) for h in range(1, H + 1)],
            "weights": [float(r["weight"]) for r in first],
            "atoms": [int(r["atom"]) for r in first],
            "paths": [[[float(grid[j, h]["x"]), float(grid[j, h]["y"])] for h in range(1, H + 1)]
                      for j in range(J)],
            "std": [[float(grid[j, h]["std"]) for h in range(1, H + 1)] for j in range(J)],
            **({} if "novel" not in rs[0] else {
                "novelty": float(rs[0]["novelty"]), "support": float(rs[0]["support"]),
                "novel": rs[0]["novel"] == "True"}),
            **{f"intent_{c}": float(rs[0][f"intent_{c}"]) for c in INTENTS},
            "intent_class": [r["intent_class"] for r in first]})
    return sets


@pytest.mark.slow
def test_predict_all_writes_long_csv_equal_to_the_json_lines(csv_model, tmp_path, capsys):
    data, model = f"csv:{csv_model[0]}", csv_model[1]
    predict = ["predict", "--model", str(model), "--data", data, "--all"]
    assert main(predict + ["--out", str(tmp_path / "all.jsonl")]) == 0
    capsys.readouterr()
    assert main(predict + ["--out", str(tmp_path / "all.csv")]) == 0  # CSV from the suffix
    assert "(CSV)" in capsys.readouterr().out
    assert main(predict + ["--format", "csv", "--out", str(tmp_path / "all.txt")]) == 0
    assert (tmp_path / "all.txt").read_text() == (tmp_path / "all.csv").read_text()
    assert main(predict + ["--format", "jsonl", "--out", str(tmp_path / "j.csv")]) == 0
    assert (tmp_path / "j.csv").read_text() == (tmp_path / "all.jsonl").read_text()
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically

    sets = [json.loads(x) for x in (tmp_path / "all.jsonl").read_text().splitlines()]
    columns, rows = _read_csv(tmp_path / "all.csv")
    assert columns == [*CSV_COLUMNS, "p0_x", "p0_y", "method", "source_atom", "novelty",
                       "support", "novel", *(f"intent_{c}" for c in INTENTS), "intent_class"]
    assert len(rows) == sum(len(s["weights"]) * len(s["t"]) for s in sets)
    weights = defaultdict(dict)
    for r in rows:
        weights[r["track_id"]][r["candidate"]] = float(r["weight"])
    assert len(weights) == len(sets) == 35
    assert all(np.isclose(sum(w.values()), 1.0) for w in weights.values())
    rebuilt = _sets_from_csv_rows(rows)
    assert [s["track_id"] for s in rebuilt] == [s["track_id"] for s in sets]
    for got, want in zip(rebuilt, sets):
        assert got == want  # floats round-trip exactly
    for s_ in sets:  # the intent is the weights summed per candidate class
        for c in INTENTS:
            w = sum(wt for wt, k in zip(s_["weights"], s_["intent_class"]) if k == c)
            assert s_[f"intent_{c}"] == pytest.approx(w, abs=1e-12)


def test_predictions_csv_adds_the_per_prediction_fields_it_finds():
    base = {"method": "M", "t_now": 2.5, "p0": [0.0, 1.0], "t": [0.1, 0.2],
            "paths": [[[1.0, 2.0], [3.0, 4.0]], [[5.0, 6.0], [7.0, 8.0]]],
            "std": [[0.1, 0.2], [0.3, 0.4]], "weights": [0.25, 0.75], "atoms": [3, -2],
            "source_atom": 3}
    records = [dict(base, track_id="a", novel=True, score=[0.5, 0.6], posterior=[0.1] * 5),
               dict(base, track_id=7, novel=None, score=None, posterior=[0.2] * 5)]
    rows = list(csv.reader(predictions_csv(records).splitlines()))
    assert rows[0] == [*CSV_COLUMNS, "p0_x", "p0_y", "method", "source_atom", "novel", "score"]
    assert len(rows) == 1 + 2 * 2 * 2  # the (J, H) arrays of another shape are left out
    assert rows[1] == ["a", "2.5", "0", "0.25", "3", "1", "0.1", "1.0", "2.0", "0.1", "0.0",
                       "1.0", "M", "3", "True", "0.5"]
    assert rows[8][:6] == ["7", "2.5", "1", "0.75", "-2", "2"] and rows[8][-2:] == ["", ""]


@pytest.mark.slow
@pytest.mark.usefixtures("light_quick")
def test_transfer_fits_on_one_data_set_and_tests_on_another(tmp_path, capsys):
    out = tmp_path / "t"  # few target tracks: each sliding case is predicted and scored
    rc = main(["transfer", "--train", "synthetic:seed=2,n_train=20,n_test=5", "--test",
               "synthetic:seed=5,n_train=4,n_test=2",
               "--quick", "--methods", "CVM,CASNSC-3", "--out", str(out), "--no-progress"])
    assert rc == 0
    table = json.loads((out / "table1.json").read_text())
    assert table["protocol"] == "sliding" and table["folds"] == 1
    assert table["train"] == "synthetic:seed=2,quick" and table["test"].startswith("synthetic:seed=5")
    assert [r["method"] for r in table["rows"]] == ["CVM", "CASNSC-3"]
    row = table["rows"][1]
    assert set(row["strata"]) <= {"straight", "turning", "stopping"}
    assert row["paired"]["vs"] == "CVM" and row["paired"]["n_cases"] == table["n_cases"]
    assert "paired differences against CVM" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.usefixtures("light_quick")
def test_transfer_pools_several_training_sets_and_leaves_one_out(tmp_path):
    # few tracks: each sliding case of a test set (with --leave-one-out, each training set)
    # is predicted and scored
    small, other = "synthetic:seed=2,n_train=6,n_test=1", "synthetic:seed=3,n_train=6,n_test=1"
    out = tmp_path / "pooled"
    assert main(["transfer", "--train", small, "--train", other, "--test",
                 "synthetic:seed=5,n_train=3,n_test=1", "--quick", "--methods",
                 "CVM,CASNSC-3", "--out", str(out), "--no-progress"]) == 0
    table = json.loads((out / "table1.json").read_text())
    assert table["train"] == "synthetic:seed=2,quick + synthetic:seed=3,quick"
    assert [r["method"] for r in table["rows"]] == ["CVM", "CASNSC-3"]
    loo = tmp_path / "loo"
    assert main(["transfer", "--train", small, "--train", other, "--leave-one-out",
                 "--quick", "--methods", "CVM,CASNSC-3", "--out", str(loo),
                 "--no-progress"]) == 0
    files = sorted(p.name for p in loo.glob("table1_*.json"))
    assert len(files) == 2 and files[0].startswith("table1_0_synthetic")
    t0 = json.loads((loo / files[0]).read_text())
    assert t0["test"] == "synthetic:seed=2,quick" and t0["train"] == "synthetic:seed=3,quick"
    assert t0["rows"][1]["paired"]["vs"] == "CVM"


def test_out_that_is_a_file_is_refused_before_any_computation(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("x")
    assert main(["reproduce", "--data", SMALL, "--quick", "--out", str(f)]) == 2
    assert "is not a directory" in capsys.readouterr().err
    assert f.read_text() == "x"


@pytest.mark.parametrize("argv, message", [
    (["transfer", "--train", SMALL], "give --test SPEC"),
    (["transfer", "--train", SMALL, "--test", SMALL, "--leave-one-out"], "give --test SPEC"),
    (["transfer", "--train", SMALL, "--leave-one-out"], "two or more --train"),
    (["reproduce", "--data", "bogus"], "unknown data spec 'bogus'"),
    (["reproduce", "--data", "csv:/nonexistent.csv"], "not found"),
    (["reproduce", "--data", SMALL, "--methods", "NOPE"], "unknown or unavailable method"),
    (["predict", "--model", "/nonexistent.pt", "--track-id", "x"], "model file not found"),
    (["predict", "--model", "/nonexistent.pt", "--track-id", "x", "--format", "csv"],
     "--format csv applies to predict --all"),
    (["reproduce", "--data", SMALL, "--max-cases-per-fold", "-1"], "--max-cases-per-fold must be"),
])
def test_errors_exit_2_with_a_message(argv, message, tmp_path, capsys):
    assert main(argv + ["--out", str(tmp_path)] if argv[0] in ("reproduce", "transfer")
                else argv) == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_reproduce_on_eth_ucy_text_with_the_literature_horizons(tmp_path):
    rng = np.random.default_rng(0)
    lines = []
    for pid in range(40):
        ang = rng.uniform(0, 2 * np.pi)
        x0, v = rng.uniform(-5, 5, 2), 1.3 * np.array([np.cos(ang), np.sin(ang)])
        for k in range(30):  # 12 s at 2.5 Hz, frames 10 apart
            p = x0 + 0.4 * k * v + rng.normal(0, 0.02, 2)
            lines.append(f"{10 * (k + pid)}\t{pid}\t{p[0]:.3f}\t{p[1]:.3f}")
    f = tmp_path / "eth.txt"
    f.write_text("\n".join(lines) + "\n")
    out = tmp_path / "r"
    assert main(["reproduce", "--data", f"ethucy:{f}", "--quick", "--folds", "2", "--methods",
                 "CVM,ASNSC", "--obs-s", "3.2", "--horizon-s", "4.8", "--no-figures",
                 "--no-progress", "--out", str(out)]) == 0
    table = json.loads((out / "table1.json").read_text())
    assert table["protocol"] == "sliding" and table["dataset"] == "ethucy:eth.txt"
    cvm = table["rows"][0]
    assert cvm["method"] == "CVM" and cvm["accuracy_pct"] > 95  # straight walkers
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "complete" and run["arguments"]["horizon_s"] == 4.8
