"""SinD loader: real recordings (skipped without the data) and bad input (synthetic files)."""

import importlib.util
import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest
import shapely

from bayes_casnsc.data import sind as sind_mod
from bayes_casnsc.data.sind import (
    infer_signal_association,
    load_recording,
    read_pedestrian_tracks,
    read_traffic_lights,
    stored_association_path,
)
from bayes_casnsc.scene.signals import SignalState

SIND = Path(os.environ.get("BAYES_CASNSC_SIND",
                           Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "sind"))
CHONGQING = SIND / "Chongqing" / "6_22_NR_1"
CHANGCHUN = SIND / "Changchun" / "changchun_pudong_507_009"
HAS_LANELET2 = importlib.util.find_spec("lanelet2") is not None

needs_lanelet2 = pytest.mark.skipif(not HAS_LANELET2, reason="lanelet2 not installed "
                                    "(pip install 'bayes_casnsc[maps]')")


def _need(folder):
    if not HAS_LANELET2:
        pytest.skip("lanelet2 not installed (pip install 'bayes_casnsc[maps]')")
    if not (folder / "Ped_smoothed_tracks.csv").is_file():
        pytest.skip(f"SinD recording {folder} not found (set BAYES_CASNSC_SIND to the data folder)")


@pytest.fixture(scope="module")
def chongqing():
    _need(CHONGQING)
    return load_recording(CHONGQING)


@pytest.fixture(scope="module")
def changchun():
    _need(CHANGCHUN)
    return load_recording(CHANGCHUN)


@pytest.fixture(params=["chongqing", "changchun"])
def rec(request):
    return request.getfixturevalue(request.param)


# ---------------------------------------------------------------------------- real data
def test_counts(chongqing, changchun):
    # no gaps or repeated rows in the sample recordings: every raw track is kept whole
    assert len(chongqing.tracks) == 40 and len(changchun.tracks) == 49
    for r in (chongqing, changchun):
        assert r.info["n_split_tracks"] == 0 and r.info["n_interpolated_samples"] == 0
        assert r.info["n_duplicate_rows"] == 0
        assert all(tr.scene_id == r.name for tr in r.tracks)
    sig = chongqing.scene.signals
    assert sig.signal_ids == ["V1", "V2", "V3", "V4", "P1", "P2", "P3", "P4"]
    assert chongqing.info["lights"]["n_rows"] == 120
    assert chongqing.info["lights"]["n_changes"] == {"V1": 60, "V2": 58, "V3": 60, "V4": 58,
                                                     "P1": 39, "P2": 39, "P3": 39, "P4": 39}
    for p in ("P1", "P2", "P3", "P4"):  # 20 exclusive pedestrian green phases
        assert int(np.sum(sig.change_states(p) == SignalState.GREEN)) == 20
        np.testing.assert_array_equal(sig.change_times(p), sig.change_times("P1"))
    assert sig.t_start == pytest.approx(-14.5145, abs=1e-3)  # the state before the first frame
    assert changchun.scene.signals.signal_ids == ["V1", "V2"]
    assert changchun.info["lights"]["n_rows"] == 76
    assert changchun.info["lights"]["n_changes"] == {"V1": 57, "V2": 56}


def test_units(rec):
    dts = np.concatenate([np.diff(tr.t) for tr in rec.tracks])
    assert np.median(dts) == pytest.approx(0.1, abs=1e-3)  # 29.97 / 3 Hz
    speeds = np.concatenate([np.linalg.norm(np.diff(tr.xy, axis=0), axis=1) / np.diff(tr.t)
                             for tr in rec.tracks])
    assert 0.8 < np.median(speeds[speeds > 0.3]) < 2.0


def test_tracks_lie_on_the_map_and_cross_the_crosswalks(rec):
    m = rec.scene.map
    assert rec.info["fraction_inside_map"] == 1.0
    xy = np.concatenate([tr.xy for tr in rec.tracks])
    x0, y0, x1, y1 = m.roi
    assert np.all((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1))
    assert len(m.corners) == 4 and len(m.crosswalks) == 4
    # a good fraction of the tracks walk over a mapped crosswalk for at least 3 s (measured:
    # 50% in Chongqing, where many walk along the sidewalks or cross diagonally in the
    # exclusive pedestrian phase; 100% in Changchun, whose tracks are crossings)
    on = [np.sum(m.crosswalk_index(tr.xy) >= 0) * 0.1 >= 3.0 for tr in rec.tracks]
    assert np.mean(on) >= {"6_22_NR_1": 0.4, "changchun_pudong_507_009": 0.9}[rec.name]


def test_corners_right_handed_and_zones_on_the_sidewalk(rec):
    for c in rec.scene.map.corner_list():
        assert c.e_l[0] * c.e_r[1] - c.e_l[1] * c.e_r[0] > 0.99
        assert len(c.crosswalks) == 2
        # sample the zone: every point inside has c_l, c_r > 0
        rng = np.random.default_rng(0)
        lo, hi = c.zone.min(axis=0), c.zone.max(axis=0)
        pts = rng.uniform(lo, hi, size=(2000, 2))
        pts = pts[shapely.contains_xy(c.zone_shape, pts[:, 0], pts[:, 1])]
        assert len(pts) > 50
        assert (c.curb_distances(pts) > 0).all()


def test_casnsc3_features_finite(rec):
    from bayes_casnsc import get_feature_set

    fs = get_feature_set("casnsc3")
    xy = np.concatenate([tr.xy for tr in rec.tracks])
    t = np.concatenate([tr.t for tr in rec.tracks])
    X = fs(xy, t, rec.scene)
    assert X.shape == (len(xy), 3) and np.isfinite(X).all()
    assert len(np.unique(X[:, 2])) >= 2  # the light feature changes over the recording


def test_stored_association_is_the_inferred_one(rec):
    assert rec.association_source == f"file:{stored_association_path(rec.name)}"
    assoc, ev = infer_signal_association(rec.tracks, rec.scene.map, rec.scene.signals)
    assert assoc == rec.association
    assert set(assoc) == set(rec.scene.map.crosswalks)  # every crosswalk has its light
    doc = json.loads(stored_association_path(rec.name).read_text())
    assert doc["recording"] == rec.name and doc["association"] == assoc
    assert doc["evidence"]["crosswalks"] == json.loads(json.dumps(ev["crosswalks"]))
    for cw in rec.scene.map.crosswalks.values():
        assert cw.signal_id == assoc[cw.id]


def test_changchun_association_evidence(changchun):
    # the east/west crosswalks follow V1, the north/south ones V2, each by a clear margin
    arms = json.loads(stored_association_path(changchun.name).read_text())["crosswalk_arms"]
    _, ev = infer_signal_association(changchun.tracks, changchun.scene.map,
                                     changchun.scene.signals)
    for cw, e in ev["crosswalks"].items():
        assert e["chosen"] == ("V1" if arms[cw] in "EW" else "V2")
        f = e["green_fraction"]
        assert f[e["chosen"]] >= 0.8 and min(f.values()) <= 0.2 and e["n_entries"] >= 5


def test_chongqing_uses_the_pedestrian_lights(chongqing):
    _, ev = infer_signal_association(chongqing.tracks, chongqing.scene.map,
                                     chongqing.scene.signals)
    assert ev["candidates"] == ["P1", "P2", "P3", "P4"] and ev["identical_candidates"]
    assert sorted(chongqing.association.values()) == ["P1", "P2", "P3", "P4"]


def test_decision_cases(chongqing, changchun):
    from bayes_casnsc.evaluation.protocols import decision_cases

    # measured: 16 (Chongqing) and 6 (Changchun, whose tracks mostly start on the curb)
    n = {r.name: len(decision_cases(r.tracks, r.scene)) for r in (chongqing, changchun)}
    assert n["6_22_NR_1"] >= 10 and n["changchun_pudong_507_009"] >= 3, n


@pytest.mark.slow
def test_fit_predict_end_to_end(chongqing):
    from bayes_casnsc import CASNSC
    from bayes_casnsc.evaluation.protocols import decision_cases

    case = decision_cases(chongqing.tracks, chongqing.scene)[0]
    model = CASNSC(feature_set="casnsc3", n_atoms=8, gp_iters=10, dict_max_iter=40,
                   max_points_per_gp=100).fit(chongqing.tracks, chongqing.scene)
    pred = model.predict(case.window.observed, chongqing.scene, case.window.t_now)
    assert pred.paths.shape[1:] == (50, 2) and np.isfinite(pred.paths).all()
    assert np.sum(pred.weights) == pytest.approx(1.0)


def test_data_spec(chongqing):
    from bayes_casnsc.data.spec import load_data_spec

    d = load_data_spec(f"sind:{CHONGQING}")
    assert d.name == "sind:6_22_NR_1" and len(d.tracks) == 40
    assert set(d.scene.map.crosswalks) == set(chongqing.scene.map.crosswalks)
    with pytest.raises(ValueError, match="needs a recording folder"):
        load_data_spec("sind:")


def test_association_overrides(chongqing, tmp_path, monkeypatch):
    cws = sorted(chongqing.scene.map.crosswalks)
    r = load_recording(CHONGQING, association={cws[0]: "V1"})
    assert r.association_source == "user" and r.scene.map.crosswalks[cws[0]].signal_id == "V1"
    assert r.scene.map.crosswalks[cws[1]].signal_id is None
    path = tmp_path / "assoc.json"
    path.write_text(json.dumps({cws[1]: "P2"}))
    r = load_recording(CHONGQING, association=path)
    assert r.association_source == f"file:{path}" and r.association == {cws[1]: "P2"}
    with pytest.raises(ValueError, match="names crosswalk"):
        load_recording(CHONGQING, association={"nope": "P1"})
    with pytest.raises(ValueError, match=r"light\(s\) \['P9'\]"):
        load_recording(CHONGQING, association={cws[0]: "P9"})
    # a recording without a stored file: inferred, with a warning
    monkeypatch.setattr(sind_mod, "stored_association_path", lambda name: None)
    with pytest.warns(UserWarning, match="no stored signal association"):
        r = load_recording(CHONGQING)
    assert r.association_source == "inferred" and r.association == chongqing.association
    assert "association_evidence" in r.info


# ---------------------------------------------------------------------------- bad input
HEADER = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,ax,ay\n"


def _row(tid, f, x, y, kind="pedestrian"):
    return f"{tid},{f},{f * 100.1001},{kind},{x},{y},0,0,0,0\n"


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_gaps_are_interpolated_or_split(tmp_path):
    frames = list(range(0, 10)) + list(range(12, 21)) + list(range(40, 51))  # gaps 2 and 19
    text = HEADER + "".join(_row("P1", f, 0.1 * f, 1.0) for f in frames)
    text += "".join(_row("P2", f, 5.0, 0.12 * f) for f in range(5, 15))
    tracks, info = read_pedestrian_tracks(_write(tmp_path / "t.csv", text))
    assert tracks.ids == ["P1_a", "P1_b", "P2"]
    a = tracks.by_id("P1_a")
    assert len(a) == 21 and info["n_interpolated_samples"] == 2  # frames 10, 11 filled
    np.testing.assert_allclose(a.xy[10], [1.0, 1.0])
    np.testing.assert_allclose(np.diff(a.t), 0.1001001, rtol=1e-6)
    assert len(tracks.by_id("P1_b")) == 11 and info["n_split_tracks"] == 1
    assert a.info["raw_id"] == "P1"
    # a looser limit interpolates the long gap too
    tracks, _ = read_pedestrian_tracks(tmp_path / "t.csv", max_gap_frames=20)
    assert tracks.ids == ["P1", "P2"]


def test_duplicate_frames(tmp_path):
    rows = [_row("P1", f, 0.1 * f, 0.0) for f in range(10)]
    path = _write(tmp_path / "dup.csv", HEADER + "".join(rows + [rows[3]]))
    tracks, info = read_pedestrian_tracks(path)
    assert len(tracks.by_id("P1")) == 10 and info["n_duplicate_rows"] == 1
    bad = _write(tmp_path / "conflict.csv", HEADER + "".join(rows) + _row("P1", 3, 9.0, 9.0))
    with pytest.raises(ValueError, match="two different rows for frame 3"):
        read_pedestrian_tracks(bad)


def test_bad_track_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="track file not found"):
        read_pedestrian_tracks(tmp_path / "none.csv")
    cars = _write(tmp_path / "cars.csv", HEADER + "".join(_row("V1", f, f, 0, "car") for f in range(5)))
    with pytest.raises(ValueError, match="no pedestrian rows"):
        read_pedestrian_tracks(cars)
    nocol = _write(tmp_path / "nocol.csv", "track_id,frame_id,x,y\nP1,0,0,0\n")
    with pytest.raises(ValueError, match=r"missing column\(s\) \['timestamp_ms', 'agent_type'\]"):
        read_pedestrian_tracks(nocol)
    nan = _write(tmp_path / "nan.csv", HEADER + _row("P1", 0, 0, 0) + "P1,1,100,pedestrian,abc,0,0,0,0,0\n")
    with pytest.raises(ValueError, match="column 'x' has non-numeric value 'abc'"):
        read_pedestrian_tracks(nan)
    mixed = HEADER + "".join(_row("P1", f, f, 0) for f in range(5)) + _row("V1", 0, 0, 0, "car")
    tracks, info = read_pedestrian_tracks(_write(tmp_path / "mixed.csv", mixed))
    assert tracks.ids == ["P1"] and info["n_other_agent_rows"] == 1


LIGHT_HEADER = "RawFrameID,timestamp(ms),Vehicle Traffic light 1,Pedestrian Traffic light 1\n"


def test_traffic_lights(tmp_path):
    text = LIGHT_HEADER + "-30,-1001.0,0,1\n30,1001.0,3,0\n30,1001.0,3,0\n90,3003.0,1,0\n"
    tl, info = read_traffic_lights(_write(tmp_path / "Traffic_Lights.csv", text), t_end=10.0)
    assert tl.signal_ids == ["V1", "P1"] and info["n_duplicate_rows"] == 1
    assert info["signal_columns"]["P1"] == "Pedestrian Traffic light 1"
    np.testing.assert_array_equal(tl.state("V1", [-1.0, 0.0, 2.0, 4.0, 11.0]),
                                  [SignalState.RED, SignalState.RED, SignalState.YELLOW,
                                   SignalState.GREEN, SignalState.UNKNOWN])
    assert info["n_changes"] == {"V1": 2, "P1": 1}


def test_a_light_row_without_timestamp_gets_its_time_from_the_frame_clock(tmp_path):
    from bayes_casnsc.exceptions import DataWarning

    text = LIGHT_HEADER + "0,,0,1\n30,1001.0,3,0\n90,3003.0,1,0\n"  # 33.37 ms per frame
    with pytest.warns(DataWarning, match="1 row\\(s\\) without timestamp.*line 2"):
        tl, info = read_traffic_lights(_write(tmp_path / "L.csv", text), t_end=10.0)
    assert info["n_derived_times"] == 1
    assert info["first_row_s"] == pytest.approx(0.0, abs=1e-9)
    assert tl.state("V1", [0.5])[0] == SignalState.RED
    with pytest.raises(ValueError, match="too few rows"):
        read_traffic_lights(_write(tmp_path / "M.csv", LIGHT_HEADER + "0,,0,1\n30,1001.0,3,0\n"))


def test_bad_traffic_lights(tmp_path):
    bad = _write(tmp_path / "a.csv", LIGHT_HEADER + "0,0,0,1\n30,1001,2,0\n")
    with pytest.raises(ValueError, match=r"a.csv:3: column 'Vehicle Traffic light 1' has "
                                         r"unexpected light value '2'"):
        read_traffic_lights(bad)
    bad = _write(tmp_path / "b.csv", LIGHT_HEADER + "0,0,0,x\n")
    with pytest.raises(ValueError, match="'Pedestrian Traffic light 1' has unexpected light value 'x'"):
        read_traffic_lights(bad)
    bad = _write(tmp_path / "c.csv", LIGHT_HEADER + "0,0,0,1\n0,0,1,1\n")
    with pytest.raises(ValueError, match="different light states at the same time"):
        read_traffic_lights(bad)
    bad = _write(tmp_path / "d.csv", "RawFrameID,Vehicle Traffic light 1\n0,1\n")
    with pytest.raises(ValueError, match="missing column 'timestamp\\(ms\\)'"):
        read_traffic_lights(bad)
    with pytest.raises(FileNotFoundError, match="traffic-light file not found"):
        read_traffic_lights(tmp_path / "none.csv")


def _recording(root, rows, lights=LIGHT_HEADER + "0,-500,0,1\n"):
    folder = root / "city" / "rec1"
    _write(folder / "Ped_smoothed_tracks.csv", HEADER + "".join(rows))
    if lights is not None:
        _write(folder / "Traffic_Lights.csv", lights)
    return folder


def test_bad_recording_folders(tmp_path):
    with pytest.raises(FileNotFoundError, match="recording folder not found"):
        load_recording(tmp_path / "nowhere")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="Ped_smoothed_tracks.csv"):
        load_recording(empty)
    rows = [_row("P1", f, 0.1 * f, 0.0) for f in range(30)]
    folder = _recording(tmp_path / "nolight", rows, lights=None)
    with pytest.raises(FileNotFoundError, match="no traffic-light CSV"):
        load_recording(folder)
    folder = _recording(tmp_path / "nomap", rows)
    with pytest.raises(FileNotFoundError, match=r"no lanelet2 map \(\*.osm\)"):
        load_recording(folder)
    (folder.parent / "a.osm").write_text("")
    (folder.parent / "b.osm").write_text("")
    with pytest.raises(ValueError, match="several maps"):
        load_recording(folder)
    folder = _recording(tmp_path / "nopeds", [_row("V1", f, f, 0, "car") for f in range(9)])
    with pytest.raises(ValueError, match="no pedestrian rows"):
        load_recording(folder)


@needs_lanelet2
def test_map_that_misses_the_tracks(tmp_path):
    osm = SIND / "Chongqing" / "NR_ll2.osm"
    if not osm.is_file():
        pytest.skip(f"SinD map {osm} not found")
    # tracks 1 km away from the map: a wrong map or projection origin
    rows = [_row("P1", f, 1000 + 0.1 * f, 1000.0) for f in range(50)]
    folder = _recording(tmp_path, rows)
    with pytest.raises(ValueError, match=r"do not lie on map .*only 0.0% of the samples"):
        load_recording(folder, map_path=osm)
    # a recording without a stored association and with no crossings gets none, with a warning
    # (one track off the crosswalks and corner zones: the map-fit check is switched off)
    rows = [_row("P1", f, 30 + 0.1 * f, 40.0) for f in range(50)]
    folder = _recording(tmp_path / "ok", rows)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = load_recording(folder, map_path=osm, association=None, min_map_fit=0.0)
    assert any("no stored signal association" in str(x.message) for x in w)
    assert r.association_source == "inferred" and r.name == "rec1"


@pytest.mark.slow
def test_a_15_track_subset_runs_end_to_end_with_defaults(chongqing):
    """A small recording: the project's model with its defaults on 15 tracks of Chongqing
    (n_atoms="auto"), and tracks too short to train on left out with a counted warning."""
    import warnings

    from bayes_casnsc import CASNSC
    from bayes_casnsc.casnsc.fitting import auto_n_atoms
    from bayes_casnsc.data.tracks import TrackSet
    from bayes_casnsc.evaluation import sliding_cases
    from bayes_casnsc.exceptions import DataWarning

    rec = chongqing
    long = [tr for tr in rec.tracks if tr.duration >= 12.0]
    train = TrackSet(long[:15])
    stub = train[0].slice_time(train[0].t[0], train[0].t[0] + 1.0)  # 11 samples
    stub = stub.replace(track_id="stub")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = CASNSC(feature_set="casnsc3", transition_model="bayes").fit(
            TrackSet(list(train) + [stub]), rec.scene)
    msgs = [str(w.message) for w in caught if issubclass(w.category, DataWarning)]
    assert any("left out 1 of 16 training tracks" in s for s in msgs), msgs
    assert m.n_train_tracks_ == 15 and m.n_atoms_ == auto_n_atoms(15) == 4
    cases = sliding_cases(TrackSet(long[15:18]))[:10]
    sets = m.predict_sets([c.window.observed for c in cases], rec.scene,
                          [c.window.t_now for c in cases])
    for s in sets:
        assert np.isclose(s.weights.sum(), 1.0) and np.all(np.isfinite(s.paths))
        assert s.atoms[0] == -2 and s.atoms[1] == -3  # keep, wait
