"""The route oracle: the simulator's true route probabilities over its routes."""

import numpy as np
import pytest

from bayes_casnsc.data.synthetic import ROUTES, RouteOracle, classify_first_route, make_dataset
from bayes_casnsc.evaluation import decision_cases
from bayes_casnsc.evaluation import metrics as M
from bayes_casnsc.exceptions import DataError, NotFittedError, ParameterError


@pytest.fixture(scope="module")
def data():
    ds = make_dataset(seed=4, n_train=10, n_test=30)
    return ds, decision_cases(ds.test, ds.scene)


def test_oracle_weights_are_the_true_route_probabilities_over_the_routes(data):
    ds, cases = data
    oracle = RouteOracle(tracks=ds.test).fit()
    accs = []
    for c in cases:
        tr = ds.test.by_id(c.track_id)
        pred = oracle.predict(c.window.observed, ds.scene, c.window.t_now)
        probs = tr.info["choice_probs"]
        np.testing.assert_allclose(pred.weights, [probs[r] for r in ROUTES], atol=1e-12)
        i = ROUTES.index(tr.info["route"])
        np.testing.assert_allclose(pred.paths[i], c.window.future.xy, atol=1e-9)
        # every other candidate walks its own route
        for j, r in enumerate(ROUTES):
            if j != i:
                assert classify_first_route(pred.paths[j], tr) == r
        acc = M.classification_accuracy(pred.paths, pred.weights, c.window.observed.xy[-1],
                                        c.window.future.xy)
        assert acc >= 100 * probs[tr.info["route"]] - 1e-9  # the true route always hits
        accs.append(acc)
    assert len(accs) >= 20 and 50 < np.mean(accs) < 100


def test_oracle_errors(data):
    ds, cases = data
    with pytest.raises(ParameterError, match="needs the simulated tracks"):
        RouteOracle().fit()
    with pytest.raises(NotFittedError):
        RouteOracle(tracks=ds.test).predict(cases[0].window.observed)
    oracle = RouteOracle(tracks=ds.test).fit()
    c = cases[0]
    with pytest.raises(DataError, match="first decision"):
        oracle.predict(c.window.observed, ds.scene, c.window.t_now + 2.0)
    with pytest.raises(DataError, match="not among the oracle's tracks"):
        RouteOracle(tracks=ds.train).fit().predict(c.window.observed, ds.scene, c.window.t_now)
