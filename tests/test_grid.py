import numpy as np
import pytest

from bayes_casnsc.data import Track
from bayes_casnsc.dictionary.grid import GridSpec, encode_tracks
from bayes_casnsc.kinematics import smoothed_velocity, unit_velocity


def test_cell_index_and_centers():
    g = GridSpec.from_bounds((0, 0, 4, 2), 1.0)
    assert (g.n_cols, g.n_rows) == (4, 2)
    np.testing.assert_array_equal(g.cell_index([[0.5, 0.5], [3.5, 1.5], [5, 0], [-0.1, 1]]),
                                  [0, 7, -1, -1])
    np.testing.assert_allclose(g.centers()[5], [1.5, 1.5])
    with pytest.raises(ValueError, match="positive"):
        GridSpec.from_bounds((0, 0, 1, 1), 0.0)


def test_encoding_of_a_straight_walk():
    # walk east along y = 0.5 through cells 0..3 at 1 m/s
    t = np.arange(41) * 0.1
    tr = Track("a", t, np.stack([t, 0.5 + 0 * t], 1))
    g = GridSpec.from_bounds((0, 0, 4, 2), 1.0)
    Z = encode_tracks([tr], g, 0.1, activeness=0.5).numpy()[0]
    G = g.n_cells
    np.testing.assert_allclose(Z[:4], 1.0)  # v_x
    np.testing.assert_allclose(Z[G:G + 4], 0.0, atol=1e-12)  # v_y
    np.testing.assert_allclose(Z[2 * G:2 * G + 4], 0.5)  # activeness
    assert np.all(Z[4:G] == 0) and np.all(Z[2 * G + 4:] == 0)


def test_smoothed_velocity_exact_on_lines_and_stationary_mask():
    t = np.arange(20) * 0.1
    xy = np.stack([2 * t, -t], 1)
    np.testing.assert_allclose(smoothed_velocity(xy, 0.1), np.tile([2.0, -1.0], (20, 1)))
    u, speed, moving = unit_velocity(np.zeros((10, 2)), 0.1)
    assert not moving.any() and np.all(u == 0)
