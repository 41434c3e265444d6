import numpy as np
import pytest

from bayes_casnsc.data import Track, TrackSet


def make(n=50, dt=0.1, tid="a"):
    t = np.arange(n) * dt
    return Track(tid, t, np.stack([1.3 * t, 0 * t], 1))


def test_validation_errors_name_the_problem():
    t = np.arange(5) * 0.1
    xy = np.zeros((5, 2))
    bad = xy.copy()
    bad[2, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        Track("x", t, bad)
    bad[2, 0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        Track("x", t, bad)
    with pytest.raises(ValueError, match="duplicate times"):
        Track("x", np.array([0, 0.1, 0.1, 0.2, 0.3]), xy)
    with pytest.raises(ValueError, match="decreasing"):
        Track("x", np.array([0, 0.2, 0.1, 0.3, 0.4]), xy)
    with pytest.raises(ValueError, match=r"shape \(T, 2\)"):
        Track("x", t, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="5 samples but xy has 4"):
        Track("x", t, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="at least 2"):
        Track("x", [0.0], [[0.0, 0.0]])
    with pytest.raises(TypeError, match="numeric"):
        Track("x", ["a", "b"], xy[:2])


def test_immutable_copy():
    xy = np.zeros((3, 2))
    tr = Track("a", [0, 1, 2], xy)
    xy[0, 0] = 5
    assert tr.xy[0, 0] == 0
    with pytest.raises(ValueError):
        tr.xy[0, 0] = 1


def test_resample_linear_and_labels():
    tr = Track("a", [0.0, 0.25, 1.0], [[0, 0], [1, 0], [4, 0]], labels=[1, 2, 3])
    r = tr.resample(0.1)
    np.testing.assert_allclose(r.t, np.arange(11) * 0.1)
    # x is piecewise linear: 4 m/s on [0, .25], 4 m/s after
    np.testing.assert_allclose(r.xy[:, 0], 4 * r.t, atol=1e-12)
    assert r.labels[0] == 1 and r.labels[2] == 2 and r.labels[-1] == 3
    with pytest.raises(ValueError, match="positive"):
        tr.resample(0)


def test_window_split_sizes_and_errors():
    tr = make(100)
    w = tr.window(3.0, 2.5, 5.0, 0.1)
    assert len(w.observed) == 26 and len(w.future) == 50
    assert w.observed.t[-1] == pytest.approx(3.0)
    assert w.future.t[0] == pytest.approx(3.1)
    with pytest.raises(ValueError, match="not covered"):
        tr.window(1.0)
    with pytest.raises(ValueError, match="resample"):
        Track("u", [0, 0.1, 0.3, 0.4], np.zeros((4, 2))).window(0.2, 0.1, 0.1)


def test_trackset_unique_ids_and_lookup():
    ts = TrackSet([make(tid="a"), make(tid="b")])
    assert ts.ids == ["a", "b"]
    assert ts.by_id("b").track_id == "b"
    assert len(ts.subset(["b"])) == 1
    with pytest.raises(ValueError, match="duplicate track id"):
        TrackSet([make(tid="a"), make(tid="a")])
    with pytest.raises(KeyError, match="zz"):
        ts.by_id("zz")
    with pytest.raises(TypeError):
        TrackSet([1, 2])
