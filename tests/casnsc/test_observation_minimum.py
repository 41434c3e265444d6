"""An observation needs enough samples of its own in the window (issue 12, item 3): a
2-point observation is not silently interpolated to 26 samples."""

import numpy as np
import pytest

from bayes_casnsc.casnsc.batch import (
    MIN_OBSERVED_FRACTION,
    min_observed_samples,
    observation_window,
)
from bayes_casnsc.data import Track
from bayes_casnsc.exceptions import DataError


def walk(hz, duration=3.0, track_id="p"):
    t = np.arange(0.0, duration + 1e-9, 1.0 / hz)
    return Track(track_id, t, np.c_[1.3 * t, 0.2 * t])


def test_the_documented_minimum():
    assert MIN_OBSERVED_FRACTION == 0.25
    assert min_observed_samples(0.1, 2.5) == 7  # ceil(25 / 4)
    assert min_observed_samples(0.4, 3.2) == 3  # ETH/UCY's horizons: never fewer than 3
    assert min_observed_samples(0.1, 1.0) == 3


def test_two_points_are_refused_with_the_track_and_the_counts():
    two = Track("ped 7", [0.0, 2.5], [[0.0, 0.0], [3.2, 0.1]])
    with pytest.raises(DataError, match=r"observed track 'ped 7' has 2 samples in its last "
                                        r"2.5 s .*needs at least 7 .*25 steps at dt=0.1"):
        observation_window(two, 0.1, 2.5)


@pytest.mark.parametrize("hz", [2.5, 10.0, 1 / 0.1001, 25.0])
def test_usual_sampling_rates_are_accepted(hz):
    win = observation_window(walk(hz), 0.1, 2.5)
    assert len(win) == 26 and win.is_uniform(0.1)


def test_too_sparse_and_a_gap_in_the_window():
    with pytest.raises(DataError, match="has 6 samples"):
        observation_window(walk(2.0), 0.1, 2.5)  # 2 Hz: 6 samples in 2.5 s
    t = np.r_[np.arange(0.0, 1.0, 0.1), [3.0]]  # 10 Hz, then 2 s without samples
    gap = Track("gap", t, np.c_[t, 0 * t])
    with pytest.raises(DataError, match="'gap' has 6 samples in its last 2.5 s"):
        observation_window(gap, 0.1, 2.5)


def test_predict_refuses_it(fitted_asnsc):
    two = Track("two", [0.0, 2.5], [[10.0, 10.0], [13.0, 10.0]])
    with pytest.raises(DataError, match="'two' has 2 samples"):
        fitted_asnsc.predict(two)


def test_t_now_must_follow_the_observed_track(fitted_asnsc, small_dataset):
    """``t_now`` before the last observed sample (future samples in the observation) or long
    after it (a stale start) is refused with the track and both times; within
    ``MAX_T_NOW_GAP_S`` after it is the prediction time."""
    from bayes_casnsc.casnsc.batch import MAX_T_NOW_GAP_S

    m, ds = fitted_asnsc, small_dataset
    tr = ds.test[0]
    obs = tr.slice_time(tr.t[0], tr.t[0] + 3.0)
    last = float(obs.t[-1])
    ok = m.predict(obs, ds.scene, last + 0.5 * MAX_T_NOW_GAP_S)
    assert ok.t_now == pytest.approx(last + 0.5 * MAX_T_NOW_GAP_S)
    for bad in (last - 1.0, last + MAX_T_NOW_GAP_S + 0.5, last + 1e3):
        with pytest.raises(DataError, match=rf"disagrees with observed track '{tr.track_id}'"):
            m.predict(obs, ds.scene, bad)


def test_t_now_outside_the_signal_timeline_warns(small_dataset):
    """Context features read the signals at ``t_now``: outside the timeline they are
    UNKNOWN, which is said, not hidden."""
    from bayes_casnsc import CASNSC
    from bayes_casnsc.data.tracks import TrackSet
    from bayes_casnsc.exceptions import DataWarning

    ds = small_dataset
    m = CASNSC(feature_set="casnsc3", n_atoms=6, gp_iters=5, max_points_per_gp=40,
               dict_max_iter=20).fit(TrackSet(list(ds.train)[:30]), ds.scene)
    tr = ds.test[0]
    sig = ds.scene.signals
    early = tr.replace(t=tr.t + (sig.t_start - 1000.0 - tr.t[-1]))  # before the first change
    with pytest.warns(DataWarning, match="outside the signal timeline"):
        m.predict(early.slice_time(early.t[0], early.t[0] + 3.0), ds.scene)
