"""Grid bounds from the data's robust extent; a single mistyped coordinate is refused with
its track and row instead of a grid of terabytes (issue 12, item 6)."""

import os
from pathlib import Path

import numpy as np
import pytest

from bayes_casnsc import CASNSC
from bayes_casnsc.data import Track
from bayes_casnsc.data.tracks import TrackSet
from bayes_casnsc.dictionary.grid import (
    MAX_GRID_CELLS,
    GridSpec,
    check_outlier_samples,
    robust_extent,
    tracks_grid_bounds,
)
from bayes_casnsc.exceptions import DataError


def walks(n=20, length=60, seed=0):
    """``n`` straight walks at 1.3 m/s across a 40 m square."""
    rng = np.random.default_rng(seed)
    t = np.arange(length) * 0.1
    out = []
    for i in range(n):
        p0 = rng.uniform(0, 40, 2)
        ang = rng.uniform(0, 2 * np.pi)
        xy = p0 + 1.3 * t[:, None] * np.array([np.cos(ang), np.sin(ang)])
        out.append(Track(f"w{i}", t, xy))
    return TrackSet(out)


def test_robust_extent_leaves_out_the_extremes():
    xy = np.c_[np.arange(200.0), -np.arange(200.0)]
    lo, hi = robust_extent(xy, trim=0.01)  # k = 2 samples each end
    np.testing.assert_array_equal(lo, [2.0, -197.0])
    np.testing.assert_array_equal(hi, [197.0, -2.0])
    lo, hi = robust_extent(np.array([[0.0, 0.0], [1e9, 1.0], [2.0, 2.0], [3.0, 3.0]]))
    np.testing.assert_array_equal(hi, [3.0, 2.0])  # k = 1: the 1e9 is left out
    lo, hi = robust_extent(np.array([[0.0, 0.0], [5.0, 5.0]]))  # too few: the plain extent
    np.testing.assert_array_equal(hi, [5.0, 5.0])


def test_one_mistyped_coordinate_is_refused_with_its_track_and_row():
    tracks = list(walks())
    bad = tracks[7]
    xy = bad.xy.copy()
    xy[12, 0] = 1e9
    tracks[7] = bad.replace(xy=xy)
    with pytest.raises(DataError, match=r"track 'w7', row 12 of its samples .*\(1e\+09, "
                                        r".*a mistyped coordinate"):
        check_outlier_samples(tracks)
    # the estimator refuses it before any grid is built (the grid asked for terabytes)
    with pytest.raises(DataError, match=r"track 'w7', row 12"):
        CASNSC(feature_set="asnsc", n_atoms=4, gp_iters=2, dict_max_iter=2).fit(tracks)


def test_grid_bounds_follow_the_data():
    tracks = walks()
    xy = np.concatenate([t.xy for t in tracks])
    b = tracks_grid_bounds(tracks, 2.0)
    np.testing.assert_allclose(b, (*(xy.min(0) - 2.0), *(xy.max(0) + 2.0)))
    # a second group of tracks 300 m away, with more than 1 % of the samples, is data
    far = [t.replace(track_id=f"far{i}", xy=t.xy + 300.0) for i, t in enumerate(list(tracks)[:3])]
    check_outlier_samples(list(tracks) + far)
    # so is one pedestrian walking 80 m up a sidewalk, beyond the robust extent
    t = np.arange(600) * 0.1
    up = Track("up", t, np.c_[20.0 + 0 * t, 30.0 + 1.4 * t])
    check_outlier_samples(list(tracks) + [up])


@pytest.mark.parametrize("recording", ["Chongqing/6_22_NR_1",
                                       "Changchun/changchun_pudong_507_009"])
def test_real_recordings_have_no_outliers(recording):
    from bayes_casnsc.data.sind import read_pedestrian_tracks

    sind = Path(os.environ.get("BAYES_CASNSC_SIND", Path(__file__).resolve().parents[2] / ".."
                               / "shared" / "data" / "sind"))
    f = sind / recording / "Ped_smoothed_tracks.csv"
    if not f.is_file():
        pytest.skip(f"SinD recording {f.parent} not found (set BAYES_CASNSC_SIND)")
    check_outlier_samples(read_pedestrian_tracks(f)[0])  # Changchun: 57.8 m beyond


def test_too_many_cells_are_refused():
    with pytest.raises(DataError, match=r"would have 2.5e\+11 cells .*at most"):
        GridSpec.from_bounds((0, 0, 1e6, 1e6), 2.0)
    g = GridSpec.from_bounds((0, 0, 998, 998), 2.0)
    assert g.n_cells <= MAX_GRID_CELLS
