import numpy as np
import pytest

from bayes_casnsc.data import Track, TrackSet, read_tracks_csv, write_tracks_csv


def test_csv_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    ts = TrackSet([
        Track(f"p{i}", np.arange(20) * 0.1 + i, np.cumsum(rng.normal(0, 0.1, (20, 2)), 0),
              scene_id="s",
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
    p.write_text("track_id,t,x,y,speed\nA,0.2,0.2,0,1\nA,0.0,0,0,1\nA,0.1,0.1,0,1\n")
    tr = read_tracks_csv(p).by_id("A")
    np.testing.assert_allclose(tr.xy[:, 0], [0, 0.1, 0.2])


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


def _walk_csv(path, t_scale=1.0, xy_scale=1.0, header="track_id,t,x,y"):
    rows = [header]
    for k in range(30):
        rows.append(f"A,{k * 0.1 * t_scale!r},{k * 0.13 * xy_scale!r},0.0")
    return "\n".join(rows) + "\n"


def test_units_are_checked_and_can_be_given(tmp_path):
    import gzip

    from bayes_casnsc.exceptions import DataError

    p = tmp_path / "t.csv"
    p.write_text(_walk_csv(p, t_scale=1000.0))  # t in milliseconds
    with pytest.raises(DataError, match="t looks like milliseconds: .*time-unit ms"):
        read_tracks_csv(p)
    tr = read_tracks_csv(p, time_unit="ms").by_id("A")
    np.testing.assert_allclose(np.diff(tr.t), 0.1)
    p.write_text(_walk_csv(p, xy_scale=100.0))  # x in centimetres
    with pytest.raises(DataError, match="walk at 130 m/s.*centimetres"):
        read_tracks_csv(p)
    p.write_text(_walk_csv(p, xy_scale=0.001))  # x in kilometres
    with pytest.raises(DataError, match="kilometres"):
        read_tracks_csv(p)
    assert len(read_tracks_csv(p, check_units=False)) == 1
    with pytest.raises(ValueError, match="time_unit must be one of"):
        read_tracks_csv(p, time_unit="h")
    # a UTF-8 byte-order mark and a gzip'd file are read as the plain file
    p.write_text("\ufeff" + _walk_csv(p))
    assert read_tracks_csv(p).ids == ["A"]
    g = tmp_path / "t.csv.gz"
    g.write_bytes(gzip.compress(_walk_csv(p).encode()))
    assert len(read_tracks_csv(g).by_id("A")) == 30
    bad = tmp_path / "z.csv"
    bad.write_bytes(gzip.compress(_walk_csv(p).encode()))
    with pytest.raises(DataError, match="not UTF-8 text.*\\.gz"):
        read_tracks_csv(bad)
