import numpy as np
import pytest

from bayes_casnsc import ConstantVelocity
from bayes_casnsc.data import Track


def test_constant_velocity_extrapolates_the_last_half_second():
    t = np.arange(26) * 0.1
    # constant 1 m/s east, then the last 0.5 s at 2 m/s north-east
    xy = np.stack([t, 0 * t], 1)
    xy[-5:] = xy[-6] + np.outer(np.arange(1, 6) * 0.1, [2.0, 2.0])
    pred = ConstantVelocity().fit().predict(Track("a", t, xy))
    assert pred.paths.shape == (1, 50, 2) and pred.weights.tolist() == [1.0]
    # v = (p_T - p_{T-0.5 s}) / 0.5 s = ((2, 2) * 0.5 - 0) / 0.5 = (2, 2)
    np.testing.assert_allclose(pred.paths[0, -1], xy[-1] + 5.0 * np.array([2.0, 2.0]))
    np.testing.assert_allclose(pred.std[0, [0, -1]], [0.05 + 0.3 * 0.1, 0.05 + 0.3 * 5.0])


def test_errors():
    with pytest.raises(RuntimeError, match="not fitted"):
        ConstantVelocity().predict(Track("a", [0, 0.1], [[0, 0], [1, 0]]))
    with pytest.raises(ValueError, match="needs 6"):
        ConstantVelocity().fit().predict(Track("a", [0, 0.1], [[0, 0], [1, 0]]))
    with pytest.raises(ValueError, match="window_s"):
        ConstantVelocity(window_s=-1).fit()
