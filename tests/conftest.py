"""Shared fixtures: a small synthetic intersection and a model fitted on it (once per run)."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

if os.environ.get("PYTEST_XDIST_WORKER"):
    # The suite runs on two pytest-xdist workers (``-n 2`` in pyproject.toml), one per core of
    # a 2-core machine: each worker computes on one torch thread, and the environment makes
    # the subprocesses it starts (notebook kernels, experiment scripts, CLI runs) and its own
    # BLAS do the same, so that two workers do not oversubscribe the cores.
    for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[_var] = "1"
    import torch

    torch.set_num_threads(1)

#: CASNSC sizes of the shared fitted fixtures (fitted once per session). Not
#: ``bayes_casnsc.methods.QUICK`` on purpose: the thresholds of the tests that use these
#: fixtures were set with exactly these sizes.
TEST_FIT = dict(n_atoms=12, gp_iters=20, max_points_per_gp=150, dict_max_iter=80)
#: Light CASNSC sizes (the experiment scripts' smoke sizes) of the tests whose assertions hold
#: at any size: two fits compared with each other, parallel folds against serial ones, a
#: command's plumbing.
LIGHT_FIT = dict(n_atoms=6, gp_iters=5, max_points_per_gp=40, dict_max_iter=20)


@pytest.fixture
def light_quick(monkeypatch):
    """The table rows of a quick run (``standard_methods(quick=True)``: ``--quick``, the quick
    benchmark's cross-validation) fitted with :data:`LIGHT_FIT` instead of ``methods.QUICK``,
    for the tests of a command's plumbing (what it fits on, what it writes), which holds at
    any size."""
    from types import MappingProxyType

    import bayes_casnsc.methods

    monkeypatch.setattr(bayes_casnsc.methods, "QUICK", MappingProxyType(LIGHT_FIT))


@pytest.fixture(scope="session")
def small_dataset():
    from bayes_casnsc.data.synthetic import make_dataset

    return make_dataset(seed=1, n_train=80, n_test=20)


@pytest.fixture(scope="session")
def fitted_asnsc(small_dataset):
    from bayes_casnsc import CASNSC

    return CASNSC(feature_set="asnsc", **TEST_FIT).fit(small_dataset.train, small_dataset.scene)


@pytest.fixture(scope="session")
def fitted_casnsc3(small_dataset):
    from bayes_casnsc import CASNSC

    return CASNSC(feature_set="casnsc3", **TEST_FIT).fit(small_dataset.train, small_dataset.scene)


@pytest.fixture(scope="session")
def fitted_bcasnsc3(small_dataset):
    from bayes_casnsc import CASNSC
    from bayes_casnsc.transitions import TransitionModelConfig

    return CASNSC(feature_set="casnsc3", transition_model="bayes", **TEST_FIT,
                  transition_config=TransitionModelConfig(svi_steps=400, num_samples=200)
                  ).fit(small_dataset.train, small_dataset.scene)


#: The cross-validation that the parallel paths are compared with (two folds, sliding cases).
CV_KW = dict(protocol="sliding", folds=2, seed=1, max_cases_per_fold=8)


@pytest.fixture(scope="session")
def cv_methods():
    """CVM and a light ASNSC (the comparisons of serial and parallel folds hold at any size)."""
    from bayes_casnsc import CASNSC, ConstantVelocity

    return {"CVM": ConstantVelocity,
            "ASNSC": lambda: CASNSC(feature_set="asnsc", seed=0, **LIGHT_FIT)}


@pytest.fixture(scope="session")
def serial_and_jobs2_cv(small_dataset, cv_methods):
    """:data:`CV_KW` of :func:`cv_methods` on 40 training tracks, serial and with ``jobs=2``,
    this process's torch on one thread (the workers' count) so that both give the same
    numbers: ``(serial, parallel)``, computed once for the tests that compare them."""
    import os

    import torch

    from bayes_casnsc.evaluation import cross_validate

    tracks, before = small_dataset.train[:40], torch.get_num_threads()
    torch.set_num_threads(1)
    mp = pytest.MonkeyPatch()
    try:
        serial = cross_validate(cv_methods, tracks, small_dataset.scene, **CV_KW)
        mp.setattr(os, "cpu_count", lambda: 2)  # jobs=2 -> one torch thread each, as serial
        par = cross_validate(cv_methods, tracks, small_dataset.scene, jobs=2, **CV_KW)
    finally:
        mp.undo()
        torch.set_num_threads(before)
    return serial, par


# ------------------------------------------------------------------- pytest-xdist groups
#: Session fixtures that fit models or run cross-validations. The files whose tests use them
#: (joined when a file uses two of them) form one xdist group each, run by one worker, so
#: that each is computed once (``--dist loadgroup`` in pyproject.toml; without the groups
#: every worker would compute its own copy) and so are those files' module fixtures.
SHARED_FIXTURES = ("fitted_asnsc", "fitted_casnsc3", "fitted_bcasnsc3", "serial_and_jobs2_cv")
#: Files whose tests are scheduled one by one: each is an end-to-end run in a subprocess or
#: a kernel (an experiment script, a notebook) that shares no fixture with the others.
UNGROUPED_FILES = ("test_experiments.py", "test_notebooks.py")


def _xdist_groups(items) -> list[str | None]:
    """The group of each test: its file, or the files joined by :data:`SHARED_FIXTURES`
    (named by those fixtures), or None in :data:`UNGROUPED_FILES`."""
    parent: dict[str, str] = {}

    def find(x):
        while parent.setdefault(x, x) != x:
            x = parent[x]
        return x

    files = [item.nodeid.split("::", 1)[0] for item in items]
    for item, f in zip(items, files):
        for name in set(getattr(item, "fixturenames", ())).intersection(SHARED_FIXTURES):
            parent[find(f)] = find(name)
    names = {}
    for x in list(parent):
        if x in SHARED_FIXTURES:
            names.setdefault(find(x), []).append(x)
    return [None if item.path.name in UNGROUPED_FILES
            else "+".join(sorted(names[find(f)])) if find(f) in names else f
            for item, f in zip(items, files)]


def pytest_collection_modifyitems(config, items):
    """On an xdist worker, mark each test with its group (:func:`_xdist_groups`) and order the
    groups so that the long ones start first and the tail of the run is short tests: the
    shared-fixture groups, then the groups and tests with a ``slow`` test, then the rest; a
    group's tests keep their order."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    groups = _xdist_groups(items)
    keys = []
    for item, group in zip(items, groups):
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
        keys.append(group or item.nodeid)
    rank, first = {}, {}
    for i, (item, key) in enumerate(zip(items, keys)):
        first.setdefault(key, i)
        r = 0 if any(name in key.split("+") for name in SHARED_FIXTURES) else (
            1 if item.get_closest_marker("slow") else 2)
        rank[key] = min(rank.get(key, 2), r)
    order = sorted(range(len(items)), key=lambda i: (rank[keys[i]], first[keys[i]], i))
    items[:] = [items[i] for i in order]
