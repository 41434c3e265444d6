"""Shared fixtures: a small synthetic intersection and a model fitted on it (once per run)."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

#: CASNSC sizes of the shared fitted fixtures (fitted once per session). Not
#: ``bayes_casnsc.methods.QUICK`` on purpose: the thresholds of the tests that use these
#: fixtures were set with exactly these sizes.
TEST_FIT = dict(n_atoms=12, gp_iters=20, max_points_per_gp=150, dict_max_iter=80)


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
            "ASNSC": lambda: CASNSC(feature_set="asnsc", seed=0, n_atoms=6, gp_iters=5,
                                    max_points_per_gp=40, dict_max_iter=20)}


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
