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
