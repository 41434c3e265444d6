"""Cross-validation on a Dask cluster (``scheduler=``, ``reproduce --scheduler``): the serial
table, the refusals, and the one-line install hint without Dask."""

import argparse
import sys

import pytest
from conftest import CV_KW

from bayes_casnsc import ConstantVelocity
from bayes_casnsc.cli import main
from bayes_casnsc.evaluation import cross_validate
from bayes_casnsc.evaluation.cross_validation import DASK_INSTALL_HINT
from bayes_casnsc.exceptions import ParameterError

SMALL = "synthetic:seed=2,n_train=40,n_test=10"
TIMINGS = ("time_s", "fit_time_s")


def _without_timings(obj):
    """``obj`` (a table, a record list) without its wall-time fields, at every depth."""
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items() if k not in TIMINGS}
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


@pytest.fixture
def one_torch_thread():
    """This process's torch on one thread (the workers' count), restored after the test."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def no_dask(monkeypatch):
    """``import distributed`` fails, as where the ``[dask]`` extra is not installed."""
    monkeypatch.setitem(sys.modules, "distributed", None)


def test_scheduler_without_dask_names_the_extra(no_dask, small_dataset):
    with pytest.raises(ParameterError, match="Dask is not installed") as err:
        cross_validate({"CVM": ConstantVelocity}, small_dataset.train[:20], small_dataset.scene,
                       scheduler="tcp://127.0.0.1:8786", **CV_KW)
    assert DASK_INSTALL_HINT in str(err.value)
    assert DASK_INSTALL_HINT == 'pip install "bayes_casnsc[dask]"'


@pytest.mark.parametrize("how", ["option", "environment"])
def test_reproduce_scheduler_without_dask_is_one_line(how, no_dask, monkeypatch, tmp_path,
                                                      capsys):
    argv = ["reproduce", "--data", SMALL, "--quick", "--folds", "2", "--methods", "CVM",
            "--no-progress", "--no-figures", "--out", str(tmp_path)]
    if how == "option":
        argv += ["--scheduler", "tcp://127.0.0.1:8786"]
    else:
        monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:8786")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert 'pip install "bayes_casnsc[dask]"' in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_scheduler_with_jobs_is_refused(tmp_path, capsys, small_dataset):
    assert main(["reproduce", "--data", SMALL, "--quick", "--jobs", "2", "--scheduler",
                 "tcp://127.0.0.1:8786", "--out", str(tmp_path)]) == 2
    assert "--scheduler tcp://127.0.0.1:8786 and --jobs 2" in capsys.readouterr().err
    with pytest.raises(ParameterError, match="give jobs=1 with a scheduler"):
        cross_validate({"CVM": ConstantVelocity}, small_dataset.train[:20], small_dataset.scene,
                       jobs=2, scheduler="tcp://127.0.0.1:8786", **CV_KW)


def test_reproduce_scheduler_default_is_the_environment_unless_jobs():
    from bayes_casnsc.cli import _scheduler

    env = {"DASK_SCHEDULER_ADDRESS": "tcp://10.0.0.1:8786"}
    ns = argparse.Namespace
    assert _scheduler(ns(scheduler=None, jobs=1), env) == "tcp://10.0.0.1:8786"
    assert _scheduler(ns(scheduler=None, jobs=2), env) is None  # the local workers win
    assert _scheduler(ns(scheduler="tcp://h:1", jobs=1), env) == "tcp://h:1"
    assert _scheduler(ns(scheduler="", jobs=1), env) is None  # '' turns the default off
    assert _scheduler(ns(scheduler=None, jobs=1), {}) is None


def test_scheduler_argument_is_checked(small_dataset):
    pytest.importorskip("distributed")
    tracks = small_dataset.train[:20]
    with pytest.raises(ParameterError, match="got int"):
        cross_validate({"CVM": ConstantVelocity}, tracks, small_dataset.scene, scheduler=8786,
                       **CV_KW)
    with pytest.raises(ParameterError, match="empty string"):
        cross_validate({"CVM": ConstantVelocity}, tracks, small_dataset.scene, scheduler=" ",
                       **CV_KW)
    with pytest.raises(ParameterError, match="use jobs=1 with hooks"):
        cross_validate({"CVM": ConstantVelocity}, tracks, small_dataset.scene,
                       scheduler="tcp://127.0.0.1:8786", on_fit=lambda *a: None, **CV_KW)


@pytest.mark.slow
def test_jobs_and_a_dask_cluster_give_the_serial_table(small_dataset, cv_methods,
                                                       serial_and_jobs2_cv, one_torch_thread,
                                                       capsys):
    distributed = pytest.importorskip("distributed")

    tracks, methods = small_dataset.train[:40], cv_methods
    serial, par = serial_and_jobs2_cv  # the same folds serial and with jobs=2, computed once
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = cross_validate(methods, tracks, small_dataset.scene,
                              scheduler=cluster.scheduler_address, **CV_KW)
        with distributed.Client(cluster) as client:
            capsys.readouterr()
            cvm = cross_validate({"CVM": ConstantVelocity}, tracks, small_dataset.scene,
                                 scheduler=client, progress=True, **CV_KW)
            assert client.status == "running"  # a given client is left open
            assert "2/2" in capsys.readouterr().err  # the bar counts the completed tasks
    expected = _without_timings(serial.table())
    assert len(serial.records) > 0 and expected["rows"][1]["method"] == "ASNSC"
    for res in (par, dask):
        assert _without_timings(res.table()) == expected
        assert _without_timings(res.records) == _without_timings(serial.records)
        assert set(res.first_fold.models) == {"CVM", "ASNSC"}
        assert [len(v) for v in res.fit_time_s.values()] == [2, 2]
        assert ([c.case_id for c in res.first_fold.cases]
                == [c.case_id for c in serial.first_fold.cases])
    assert _without_timings(cvm.records) == _without_timings(
        [r for r in serial.records if r["method"] == "CVM"])


def test_fit_cost_counts_the_inner_fits():
    from bayes_casnsc import CASNSC

    assert ConstantVelocity().fit_cost() == 0.0
    assert CASNSC().fit_cost() == 1.0  # the paper's rows hold nothing out
    # ASNSC-CV: one inner fit on 80 % of the tracks (the keep-going labels)
    assert CASNSC(prior_mean="constant_velocity", behaviours=("keep",)).fit_cost() == 1.8
    # B-CASNSC: the transition model doubles each fit; "auto" fits both prior means inside
    assert CASNSC(transition_model="bayes").fit_cost() == pytest.approx(2 * (1 + 2 * 0.8))
    assert CASNSC(transition_model="bayes", prior_mean="zero",
                  held_out_folds=4).fit_cost() == pytest.approx(2 * (1 + 4 * 0.75))
    with pytest.raises(ParameterError, match="transition_model"):
        CASNSC(transition_model="nope").fit_cost()


def test_parallel_tasks_start_costliest_first():
    from bayes_casnsc import CASNSC
    from bayes_casnsc.evaluation.cross_validation import _costliest_first

    cheap, bayes = ConstantVelocity, lambda: CASNSC(transition_model="bayes")
    paper = CASNSC
    # two folds of (CVM, ASNSC, B-CASNSC) in the serial order: B first, then ASNSC, then CVM,
    # each group in its serial order
    assert _costliest_first([cheap, paper, bayes, cheap, paper, bayes]) == [2, 5, 1, 4, 0, 3]
    assert _costliest_first([object, cheap]) == [0, 1]  # no hint: cost 0, serial order
