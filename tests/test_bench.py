"""The benchmark runs end to end (quick sizes) and reports every figure; it asserts no speed."""

import json

import numpy as np
import pytest

from bayes_casnsc.bench import run_benchmark
from bayes_casnsc.cli import main


@pytest.mark.slow
@pytest.mark.usefixtures("light_quick")  # its cross-validation's rows: any size will do
def test_bench_quick_reports_all_figures(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--no-progress", "--json", str(path)]) == 0
    res = json.loads(path.read_text())
    for key in ("predict_single_ms", "predict_batch_ms_per_ped", "speedup_vs_gpytorch_loop",
                "fit_s", "fit_s_scaling", "peak_rss_mb", "device", "threads",
                "predict_batch_stages_ms_per_ped", "max_abs_diff_vs_gpytorch_m",
                "reproduce_quick_s", "fast_variance", "predict_single_ms_fast",
                "predict_batch_ms_per_ped_fast", "predict_batch_stages_ms_per_ped_fast",
                "fast_var_max_path_err_m", "fast_var_max_weight_err", "rollout_engine_ms"):
        assert key in res
    assert set(res["rollout_engine_ms"]) == {"4", "8"}
    assert all(set(v) == {"numpy", "torch"} for v in res["rollout_engine_ms"].values())
    assert set(res["predict_batch_ms_per_ped"]) == {"1", "8", "32"}
    assert set(res["fit_s_scaling"]) == {"1x", "2x", "4x"}
    cv = res["reproduce_quick_s"]
    assert set(cv) == {"jobs1", "jobs2", "speedup"}
    assert cv["speedup"] == pytest.approx(cv["jobs1"] / cv["jobs2"])
    assert res["max_abs_diff_vs_gpytorch_m"] < 1e-6  # same numbers as the gpytorch loop
    fv = res["fast_variance"]
    assert fv["scheme"] == "eig" and set(fv["ranks"]) == {"16", "96"}
    assert res["fast_var_max_weight_err"] == fv["ranks"]["96"]["weight_max"]
    for fig in fv["ranks"].values():
        for key in ("var_rel_max", "path_max_m", "weight_max", "nll_mean_diff",
                    "source_ms_per_ped", "speedup_source"):
            assert np.isfinite(fig[key])
    timings = [res["predict_single_ms"], res["speedup_vs_gpytorch_loop"], res["peak_rss_mb"],
               res["gpytorch_loop_ms"], res["bank_build_s"], res["fit_s_scaling_ratio"],
               res["predict_single_ms_fast"], *res["predict_batch_ms_per_ped_fast"].values(),
               *res["predict_batch_ms_per_ped"].values(), *res["fit_s"].values(),
               *res["fit_s_scaling"].values(), *res["reproduce_quick_s"].values(),
               *(t for v in res["rollout_engine_ms"].values() for t in v.values())]
    assert all(np.isfinite(v) and v > 0 for v in timings)
    assert json.loads(capsys.readouterr().out)["quick"] is True


def test_bench_rejects_bad_options():
    with pytest.raises(ValueError, match="dtype"):
        run_benchmark(quick=True, dtype="float16", progress=False)
    with pytest.raises(ValueError, match="threads"):
        run_benchmark(quick=True, threads=0, progress=False)
