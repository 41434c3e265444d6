import numpy as np
import pytest

from bayes_casnsc.data import Track, TrackSet, read_tracks_csv, write_tracks_csv


def test_csv_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    ts = TrackSet([
        Track(f"p{i}", np.arange(20) * 0.1 + i, rng.normal(size=(20, 2)), scene_id="s",
              labels=np.arange(20) % 3)
        for i in range(3)
    ])
    path = write_tracks_csv(ts, tmp_path / "t.csv")
    back = read_tracks_csv(path)
    assert back.ids == ts.ids
    for a, b in zip(ts, back):
        np.testing.assert_array_equal(a.t, b.t)
        np.testing.assert_array_equal(a.xy, b.xy)
        np.testing.assert_array_equal(a.labels, b.labels)
        assert b.scene_id == "s"


def test_csv_rows_out_of_order_are_sorted(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("track_id,t,x,y,speed\nA,0.2,2,0,1\nA,0.0,0,0,1\nA,0.1,1,0,1\n")
    tr = read_tracks_csv(p).by_id("A")
    np.testing.assert_allclose(tr.xy[:, 0], [0, 1, 2])


def test_csv_errors(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("track_id,t,x\nA,0,1\n")
    with pytest.raises(ValueError, match=r"missing column\(s\) \['y'\]"):
        read_tracks_csv(p)
    p.write_text("track_id,t,x,y\nA,0,1,oops\n")
    with pytest.raises(ValueError, match=":2: non-numeric"):
        read_tracks_csv(p)
    p.write_text("track_id,t,x,y\nA,0,1,1\nA,0,2,2\n")
    with pytest.raises(ValueError, match="duplicate"):
        read_tracks_csv(p)
    p.write_text("track_id,t,x,y\nA,0,1,1\nA,0.1,nan,2\n")
    with pytest.raises(ValueError, match="non-finite"):
        read_tracks_csv(p)
    with pytest.raises(FileNotFoundError):
        read_tracks_csv(tmp_path / "missing.csv")
