"""Tests of the synthetic signalized-intersection simulator."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import shapely

from bayes_casnsc.data.io import read_scene_json, write_scene_json
from bayes_casnsc.data.synthetic import (
    CORNER_IDS,
    CROSSWALK_IDS,
    DEFAULT_GEOMETRY,
    N_SEGMENTS,
    ROUTES,
    SECOND_ROUTES,
    TRANSFER_GEOMETRY,
    Behaviour,
    IntersectionGeometry,
    SignalPlan,
    SyntheticDataset,
    choice_probabilities,
    classify_first_route,
    make_dataset,
    second_choice_probabilities,
    segment_name,
    simulate_intersection,
)
from bayes_casnsc.scene.signals import SignalState


@pytest.fixture(scope="module")
def dataset() -> SyntheticDataset:
    return make_dataset(seed=0)


@pytest.fixture(scope="module")
def big():
    return simulate_intersection(1000, seed=11)


@pytest.fixture(scope="module")
def transfer():
    return simulate_intersection(200, seed=3, geometry=TRANSFER_GEOMETRY)


def _all_tracks(ds: SyntheticDataset):
    return list(ds.train) + list(ds.test)


def _walkable_from_scene(scene, geometry: IntersectionGeometry):
    """Sidewalks + crosswalks, built independently of the simulator from the scene's corner
    frames (derived by the map from the curbs) and crosswalk polygons."""
    s, r, L = geometry.sidewalk_width, geometry.corner_radius, geometry.arm_length
    ang = np.linspace(1.5 * np.pi, np.pi, 32)
    arc = np.stack([r + r * np.cos(ang), r + r * np.sin(ang)], axis=1)
    ab = np.vstack([[[L, 0.0]], arc, [[0.0, L], [s, L], [s, s], [L, s]]])  # corner frame
    parts = []
    for c in scene.map.corner_list():
        parts.append(shapely.Polygon(c.point + ab[:, :1] * c.e_l + ab[:, 1:] * c.e_r))
    parts += [cw.shape for cw in scene.map.crosswalks.values()]
    return shapely.union_all(parts)


def _runs(labels) -> list[int]:
    """The label sequence of a track with repeats removed."""
    return [int(labels[0])] + [int(x) for x, p in zip(labels[1:], labels[:-1]) if x != p]


def _crossing_direction(scene, xid: str) -> np.ndarray:
    """Unit vector across the road (along the crosswalk's long side)."""
    poly = scene.map.crosswalks[xid].polygon
    edges = np.diff(np.vstack([poly, poly[:1]]), axis=0)
    e = edges[np.argmax(np.linalg.norm(edges, axis=1))]
    return e / np.linalg.norm(e)


def _arm_direction(scene, corner: str, arm: str) -> np.ndarray:
    c = scene.map.corners[corner]
    return c.e_l if arm == "l" else c.e_r


# ------------------------------------------------------------------------------ basics
def test_determinism_and_seed_dependence():
    a, sa = simulate_intersection(25, seed=7)
    b, sb = simulate_intersection(25, seed=7)
    c, _ = simulate_intersection(25, seed=8)
    assert a.ids == b.ids == [f"syn{i:04d}" for i in range(25)]
    for ta, tb in zip(a, b):
        np.testing.assert_array_equal(ta.t, tb.t)
        np.testing.assert_array_equal(ta.xy, tb.xy)
        np.testing.assert_array_equal(ta.labels, tb.labels)
        assert ta.info == tb.info
        assert ta.scene_id == "synthetic"
    assert sa.to_dict() == sb.to_dict()
    assert any(
        ta.t.shape != tc.t.shape or not np.allclose(ta.xy, tc.xy) for ta, tc in zip(a, c)
    )


def test_split_218_55_disjoint(dataset):
    assert len(dataset.train) == 218 and len(dataset.test) == 55
    train, test = set(dataset.train.ids), set(dataset.test.ids)
    assert not train & test
    assert len(train | test) == 273
    assert dataset.geometry == DEFAULT_GEOMETRY
    again = make_dataset(seed=0)
    assert again.train.ids == dataset.train.ids
    assert make_dataset(seed=1).train.ids != dataset.train.ids


def test_sampling_and_lengths(dataset):
    tracks = _all_tracks(dataset)
    covered = 0
    for tr in tracks:
        assert tr.is_uniform(0.1)
        np.testing.assert_allclose(tr.t / 0.1, np.round(tr.t / 0.1), atol=1e-6)
        assert np.all(np.isfinite(tr.xy))
        assert tr.duration >= 7.5
        assert tr.labels is not None and tr.labels.shape == tr.t.shape
        td = tr.info["decision_time"]
        if td - 2.5 >= tr.t[0] - 1e-9 and td + 5.0 <= tr.t[-1] + 1e-9:
            covered += 1
            w = tr.window(td)
            assert len(w.observed) == 26 and len(w.future) == 50
    assert covered >= 0.95 * len(tracks)
    # tracks overlap in time
    spans = sorted((tr.t[0], tr.t[-1]) for tr in tracks)
    assert sum(b[0] < a[1] for a, b in zip(spans, spans[1:])) > len(tracks) // 2


def test_speeds_plausible(dataset):
    for tr in _all_tracks(dataset):
        v = tr.info["speed"]
        assert 0.8 <= v <= 1.9
        step = np.linalg.norm(np.diff(tr.xy, axis=0), axis=1) / 0.1
        assert 0.5 < np.median(step) < 2.6


def test_tracks_stay_on_sidewalks_and_crosswalks(dataset, transfer):
    for tracks, scene, geom in (
        (_all_tracks(dataset), dataset.scene, DEFAULT_GEOMETRY),
        (list(transfer[0]), transfer[1], TRANSFER_GEOMETRY),
    ):
        area = _walkable_from_scene(scene, geom)
        loose = area.buffer(0.3)
        xy = np.concatenate([tr.xy for tr in tracks])
        assert np.all(shapely.contains_xy(loose, xy[:, 0], xy[:, 1]))
        assert np.mean(shapely.contains_xy(area, xy[:, 0], xy[:, 1])) > 0.995


# ------------------------------------------------------------------------------ scene
@pytest.mark.parametrize("geom", [DEFAULT_GEOMETRY, TRANSFER_GEOMETRY])
def test_corners_frames_zones_and_crosswalk_order(geom):
    _, scene = simulate_intersection(2, seed=0, geometry=geom)
    smap = scene.map
    assert list(smap.corners) == list(CORNER_IDS)
    assert sorted(smap.crosswalks) == sorted(CROSSWALK_IDS)
    for c in smap.corner_list():
        cross = c.e_l[0] * c.e_r[1] - c.e_l[1] * c.e_r[0]
        assert cross > 0.999  # right-handed and orthogonal
        assert c.zone is not None and c.zone_shape.area > geom.sidewalk_width ** 2
        # the zone lies on the block side of both curbs
        cd = c.curb_distances(c.zone)
        assert np.all(cd > -1e-9)
        # the derived frame runs exactly along the straight curbs
        for cid, e in ((c.curb_l, c.e_l), (c.curb_r, c.e_r)):
            pts = smap.curbs[cid].points
            d = (pts[-1] - pts[0]) / np.linalg.norm(pts[-1] - pts[0])
            assert abs(abs(d @ e) - 1.0) < 1e-9
        # first crosswalk crosses the road beside curb l, the second beside curb r
        xl, xr = (smap.crosswalks[x] for x in c.crosswalks)
        cl = c.curb_distances(xl.polygon.mean(axis=0)[None])[0]
        cr = c.curb_distances(xr.polygon.mean(axis=0)[None])[0]
        assert cl[0] < 0 < cl[1] and cr[1] < 0 < cr[0]
    signals = {cw.id: cw.signal_id for cw in smap.crosswalks.values()}
    assert signals == {"N": "P1", "S": "P1", "E": "P2", "W": "P2"}
    xmin, ymin, xmax, ymax = smap.roi
    allpts = np.concatenate([c.points for c in smap.curbs.values()])
    assert np.all(allpts >= [xmin + 1.5, ymin + 1.5]) and np.all(allpts <= [xmax - 1.5, ymax - 1.5])


@pytest.mark.parametrize("rotation, expected", [(23.0, 23.0), (-35.0, -35.0), (100.0, 10.0),
                                                (0.0, 0.0), (-50.0, 40.0)])
def test_orientation_is_rotation_mod_90(rotation, expected):
    geom = IntersectionGeometry(rotation_deg=rotation)
    _, scene = simulate_intersection(1, seed=0, geometry=geom)
    got = np.degrees(scene.map.orientation)
    assert abs((got - expected + 45) % 90 - 45) < 1e-6


def test_signal_plan_and_timeline(dataset):
    scene = dataset.scene
    sig = scene.signals
    assert set(sig.signal_ids) == {"P1", "P2"}
    t_end = max(tr.t[-1] for tr in _all_tracks(dataset))
    assert sig.t_end == pytest.approx(t_end)
    t = np.arange(0.0, t_end, 0.25)
    s1, s2 = sig.state("P1", t), sig.state("P2", t)
    assert not np.any(s1 == SignalState.UNKNOWN) and not np.any(s2 == SignalState.UNKNOWN)
    # never green together; short all-red intervals; P1 green 22/60 of the time
    assert not np.any((s1 == SignalState.GREEN) & (s2 == SignalState.GREEN))
    both_red = np.mean((s1 == SignalState.RED) & (s2 == SignalState.RED))
    assert 0.12 < both_red < 0.22
    assert np.mean(s1 == SignalState.GREEN) == pytest.approx(22 / 60, abs=0.02)
    # the cycle is 60 s
    ch = sig.change_times("P1")[1:]
    np.testing.assert_allclose(np.diff(ch[sig.change_states("P1")[1:] == SignalState.GREEN]), 60.0)
    # the phase comes from the seed
    other = simulate_intersection(5, seed=1)[1].signals
    assert not np.array_equal(other.change_times("P1")[1:4], sig.change_times("P1")[1:4])
    fixed = simulate_intersection(5, seed=0, plan=SignalPlan(phase_s=0.0))[1].signals
    assert fixed.state("P1", 0.0) == SignalState.GREEN
    assert fixed.state("P1", 23.0) == SignalState.YELLOW
    assert fixed.state("P2", 31.0) == SignalState.GREEN


def test_scene_json_round_trip(tmp_path, transfer):
    for scene in (make_dataset(seed=2, n_train=5, n_test=2).scene, transfer[1]):
        path = write_scene_json(scene, tmp_path / "scene.json")
        back = read_scene_json(path)
        assert back.scene_id == scene.scene_id
        a, b = scene.map, back.map
        assert list(a.curbs) == list(b.curbs)
        for cid in a.curbs:
            np.testing.assert_allclose(a.curbs[cid].points, b.curbs[cid].points)
        assert list(a.corners) == list(b.corners)
        for cid, ca in a.corners.items():
            cb = b.corners[cid]
            np.testing.assert_allclose(ca.point, cb.point)
            np.testing.assert_allclose(ca.e_l, cb.e_l)
            np.testing.assert_allclose(ca.e_r, cb.e_r)
            np.testing.assert_allclose(ca.zone, cb.zone)
            assert (ca.curb_l, ca.curb_r, ca.crosswalks) == (cb.curb_l, cb.curb_r, cb.crosswalks)
        for xid, xa in a.crosswalks.items():
            np.testing.assert_allclose(xa.polygon, b.crosswalks[xid].polygon)
            assert xa.signal_id == b.crosswalks[xid].signal_id
        np.testing.assert_allclose(a.roi, b.roi)
        assert a.orientation == pytest.approx(b.orientation)
        t = np.linspace(0, scene.signals.t_end, 500)
        for sid in ("P1", "P2"):
            np.testing.assert_array_equal(scene.signals.state(sid, t), back.signals.state(sid, t))
        assert back.info["seed"] == scene.info["seed"]


# ------------------------------------------------------------------------------ decisions
def test_decision_time_is_first_zone_entry(dataset, transfer):
    for tracks, scene in ((_all_tracks(dataset), dataset.scene), (list(transfer[0]), transfer[1])):
        names = list(scene.map.corners)
        for tr in tracks:
            zi = scene.map.corner_zone_index(tr.xy)
            k = int(np.flatnonzero(zi >= 0)[0])
            assert abs(tr.t[k] - tr.info["decision_time"]) <= 0.2 + 1e-9
            assert names[zi[k]] == tr.info["start_corner"]
            pre = tr.t < tr.info["decision_time"] - 1e-9
            assert np.all(tr.labels[pre] < 8) and np.all(tr.labels[~pre] >= 8)


def test_info_consistent_with_scene(dataset):
    scene = dataset.scene
    for tr in _all_tracks(dataset):
        info = tr.info
        assert info["route"] in ROUTES
        probs = info["choice_probs"]
        assert set(probs) == set(ROUTES) and sum(probs.values()) == pytest.approx(1.0)
        corner = scene.map.corners[info["start_corner"]]
        arm = info["start_arm"]
        assert arm in ("l", "r")
        turn, ahead = corner.crosswalks if arm == "l" else corner.crosswalks[::-1]
        assert info["crosswalks"] == {"ahead": ahead, "turn": turn}
        td = info["decision_time"]
        for key, xid in (("ahead", ahead), ("turn", turn)):
            sid = scene.map.crosswalks[xid].signal_id
            st = SignalState(int(scene.signals.state(sid, td))).name.lower()
            assert info["signal_states"][key] == st
        expect = choice_probabilities(info["signal_states"]["ahead"],
                                      info["signal_states"]["turn"])
        assert probs == pytest.approx(expect)
        if info["route"] == "walk_on":
            assert info["crosswalk"] is None and info["end_corner"] == info["start_corner"]
            assert info["end_arm"] != arm and info["waited_s"] == 0.0
        else:
            assert info["crosswalk"] == (ahead if info["route"] == "cross_straight" else turn)
            assert info["end_corner"] != info["start_corner"]


def test_second_decision_info_consistent_with_scene(dataset, transfer):
    for tracks, scene in ((_all_tracks(dataset), dataset.scene), (list(transfer[0]), transfer[1])):
        for tr in tracks:
            info = tr.info
            keys = ("second_route", "second_corner", "second_decision_time",
                    "second_choice_probs", "second_signal_state", "second_crosswalk")
            if info["route"] == "walk_on":
                assert all(info[k] is None for k in keys)
                assert info["second_waited_s"] == 0.0 and not info["second_crossed_on_red"]
                continue
            assert info["second_route"] in SECOND_ROUTES
            # the far corner is the one across the first crosswalk
            far = info["second_corner"]
            xw = info["crosswalk"]
            assert far != info["start_corner"]
            assert xw in scene.map.corners[far].crosswalks
            assert xw in scene.map.corners[info["start_corner"]].crosswalks
            # the other crosswalk of the far corner, its signal state at the second decision
            other = info["second_crosswalk"]
            assert set(scene.map.corners[far].crosswalks) == {xw, other}
            t2 = info["second_decision_time"]
            assert t2 > info["decision_time"] + 2.0
            sid = scene.map.crosswalks[other].signal_id
            assert sid != scene.map.crosswalks[xw].signal_id
            st = SignalState(int(scene.signals.state(sid, t2))).name.lower()
            assert info["second_signal_state"] == st
            probs = info["second_choice_probs"]
            assert set(probs) == set(SECOND_ROUTES) and sum(probs.values()) == pytest.approx(1.0)
            assert probs == pytest.approx(second_choice_probabilities(st))
            # where the track ends
            route2 = info["second_route"]
            if route2 == "cross_other":
                assert info["end_corner"] not in (far, info["start_corner"])
                assert other in scene.map.corners[info["end_corner"]].crosswalks
                # the diagonal corner: it shares no crosswalk with the start corner
                assert not set(scene.map.corners[info["end_corner"]].crosswalks) & \
                    set(scene.map.corners[info["start_corner"]].crosswalks)
            else:
                assert info["end_corner"] == far
                assert info["second_waited_s"] == 0.0 and not info["second_crossed_on_red"]
                e = _arm_direction(scene, far, info["end_arm"])
                along = abs(e @ _crossing_direction(scene, xw))
                if route2 == "continue":
                    assert along == pytest.approx(1.0, abs=1e-6)
                else:
                    assert along == pytest.approx(0.0, abs=1e-6)


def test_labels_follow_the_route(big):
    tracks, _ = big
    seen = set()
    for tr in tracks:
        seen.update(np.unique(tr.labels).tolist())
        runs = _runs(tr.labels)
        route = tr.info["route"]
        ci = CORNER_IDS.index(tr.info["start_corner"])
        arm = ("l", "r").index(tr.info["start_arm"])
        assert runs[0] == 2 * ci + arm
        end = 16 + 2 * CORNER_IDS.index(tr.info["end_corner"]) + ("l", "r").index(tr.info["end_arm"])
        assert runs[-1] == end
        route2 = tr.info["second_route"]
        if route == "walk_on":
            assert len(runs) == 2 and route2 is None
            continue
        # approach -> crossing -> departure, or approach -> crossing -> crossing -> departure
        assert len(runs) == (4 if route2 == "cross_other" else 3)
        assert runs[0] < 8 and 8 <= runs[1] < 16 and runs[-1] >= 16
        xi = CROSSWALK_IDS.index(tr.info["crosswalk"])
        assert (runs[1] - 8) // 2 == xi
        assert segment_name(runs[1]) == (
            f"crossing({tr.info['crosswalk']},{tr.info['start_corner']}->"
            f"{tr.info['second_corner']})")
        if route2 == "cross_other":
            assert 8 <= runs[2] < 16
            assert segment_name(runs[2]) == (
                f"crossing({tr.info['second_crosswalk']},{tr.info['second_corner']}->"
                f"{tr.info['end_corner']})")
        else:
            assert segment_name(runs[2]).startswith(f"departure({tr.info['second_corner']},")
    assert seen == set(range(N_SEGMENTS))
    names = [segment_name(k) for k in range(N_SEGMENTS)]
    assert len(set(names)) == N_SEGMENTS
    assert names[0] == "approach(NE,l)" and names[23] == "departure(SE,r)"
    assert names[9] == "crossing(E,NE->SE)"


def test_second_decision_at_far_corner_zone_entry(dataset, transfer):
    for tracks, scene in ((_all_tracks(dataset), dataset.scene), (list(transfer[0]), transfer[1])):
        names = list(scene.map.corners)
        n_second = 0
        for tr in tracks:
            if tr.info["second_route"] is None:
                continue
            n_second += 1
            t1, t2 = tr.info["decision_time"], tr.info["second_decision_time"]
            far = names.index(tr.info["second_corner"])
            zi = scene.map.corner_zone_index(tr.xy)
            k = int(np.flatnonzero(zi == far)[0])
            assert abs(tr.t[k] - t2) <= 0.2 + 1e-9
            # before it the pedestrian is in the start zone or on the road, never in the far zone
            before = tr.t < t2 - 0.25
            assert np.all(zi[before] != far)
            # between the decisions it crosses the road, outside every zone
            mid = (tr.t > t1 + 0.5) & (tr.t < t2 - 0.5)
            assert np.any(zi[mid] == -1)
            # the first crossing's label runs from the first decision up to the second one
            lab = tr.labels
            first = (tr.t >= t1 - 1e-9) & (tr.t < t2 - 1e-9)
            assert np.all(lab[first] == lab[np.searchsorted(tr.t, t1 - 1e-9)])
            assert 8 <= lab[first][0] < 16
            k2 = int(np.searchsorted(tr.t, t2 - 1e-9))
            assert lab[k2] != lab[k2 - 1]
            if tr.info["second_route"] == "cross_other":
                assert 8 <= lab[k2] < 16
            else:
                assert lab[k2] >= 16
        assert n_second > 0.75 * len(tracks)


def test_tracks_end_beyond_the_last_corner(dataset, transfer):
    for tracks, scene in ((_all_tracks(dataset), dataset.scene), (list(transfer[0]), transfer[1])):
        xmin, ymin, xmax, ymax = scene.map.roi
        for tr in tracks:
            assert np.all(tr.xy >= [xmin, ymin]) and np.all(tr.xy <= [xmax, ymax])
            c = scene.map.corners[tr.info["end_corner"]]
            e = c.e_l if tr.info["end_arm"] == "l" else c.e_r
            dist = (tr.xy[-1] - c.point) @ e
            assert 10.0 - 0.4 <= dist <= 16.0 + 0.3


def test_paths_are_smooth():
    """Without noise, wander and waiting, the heading turns by small steps (no kinks)."""
    beh = Behaviour(measurement_noise=0.0, wander_std=0.0, p_wait=0.0)
    for geom in (DEFAULT_GEOMETRY, TRANSFER_GEOMETRY):
        tracks, _ = simulate_intersection(300, seed=9, geometry=geom, behaviour=beh)
        assert {tr.info["second_route"] for tr in tracks} == set(SECOND_ROUTES) | {None}
        for tr in tracks:
            d = np.diff(tr.xy, axis=0)
            step = np.linalg.norm(d, axis=1)
            d = d[step > 0.03]
            h = np.arctan2(d[:, 1], d[:, 0])
            dh = np.abs((np.diff(h) + np.pi) % (2 * np.pi) - np.pi)
            assert np.degrees(dh.max()) < 20.0
            radius = 0.5 * (step[step > 0.03][1:] + step[step > 0.03][:-1]) / np.maximum(dh, 1e-12)
            assert radius.min() > 0.5


def test_distinct_routes(dataset):
    tracks = _all_tracks(dataset)
    seqs = Counter(tuple(_runs(tr.labels)) for tr in tracks)
    # 8 walk_on + 16 first crossings x 3 second routes = 56 possible routes
    assert 48 <= len(seqs) <= 56
    lengths = Counter(len(k) for k in seqs)
    assert lengths[2] <= 8 and lengths[3] <= 32 and 12 <= lengths[4] <= 16
    assert {lab for k in seqs for lab in k} == set(range(N_SEGMENTS))
    # parts recombine: every crossing segment is followed by several different segments
    nxt: dict[int, set] = {}
    for k in seqs:
        for a, b in zip(k, k[1:]):
            nxt.setdefault(a, set()).add(b)
    assert all(len(nxt[c]) >= 2 for c in range(8, 16))


def test_path_before_second_decision_does_not_depend_on_it():
    quiet = dict(measurement_noise=0.0, p_wait=0.0)
    a, _ = simulate_intersection(120, seed=4, behaviour=Behaviour(**quiet))
    b, _ = simulate_intersection(120, seed=4, behaviour=Behaviour(
        utility_turn_away=1.0, utility_cross_other=3.0, **quiet))
    changed = 0
    for ta, tb in zip(a, b):
        assert ta.info["route"] == tb.info["route"]
        assert ta.info["decision_time"] == tb.info["decision_time"]
        assert ta.info["second_decision_time"] == tb.info["second_decision_time"]
        t2 = ta.info["second_decision_time"]
        if t2 is None:
            np.testing.assert_array_equal(ta.xy, tb.xy)
            continue
        pre = ta.t < t2 - 1e-9
        assert np.array_equal(ta.t[pre], tb.t[:pre.sum()])
        np.testing.assert_allclose(ta.xy[pre], tb.xy[:pre.sum()], atol=1e-9)
        np.testing.assert_array_equal(ta.labels[pre], tb.labels[:pre.sum()])
        changed += ta.info["second_route"] != tb.info["second_route"]
    assert changed > 20
    # with waiting at the first crossing the second decision instant is unchanged too
    a, _ = simulate_intersection(120, seed=4)
    b, _ = simulate_intersection(120, seed=4, behaviour=Behaviour(utility_cross_other=3.0))
    for ta, tb in zip(a, b):
        for key in ("route", "decision_time", "waited_s", "second_decision_time",
                    "second_signal_state", "second_corner", "second_crosswalk"):
            assert ta.info[key] == tb.info[key]


def test_second_choice_frequencies_match_true_probabilities(big):
    tracks, _ = big
    sec = [tr for tr in tracks if tr.info["second_route"] is not None]
    assert len(sec) > 800
    counts = Counter(tr.info["second_route"] for tr in sec)
    for r in SECOND_ROUTES:
        mean_p = np.mean([tr.info["second_choice_probs"][r] for tr in sec])
        assert abs(counts[r] / len(sec) - mean_p) < 0.07
    # every option occurs often: about 50 / 22 / 28 %
    freq = {r: counts[r] / len(sec) for r in SECOND_ROUTES}
    assert 0.42 < freq["continue"] < 0.58
    assert 0.15 < freq["turn_away"] < 0.30
    assert 0.18 < freq["cross_other"] < 0.36

    # the signal of the other crosswalk matters
    def cross_freq(state):
        sub = [tr for tr in sec if tr.info["second_signal_state"] == state]
        return np.mean([tr.info["second_route"] == "cross_other" for tr in sub]), len(sub)

    f_green, n_green = cross_freq("green")
    f_red, n_red = cross_freq("red")
    assert n_green > 100 and n_red > 300
    assert f_green > 0.55 and f_red < 0.3 and f_green > 2.5 * f_red
    # continue and turn_away keep their ratio
    for state in ("green", "red"):
        sub = [tr.info["second_route"] for tr in sec if tr.info["second_signal_state"] == state]
        ratio = sub.count("turn_away") / max(1, sub.count("continue"))
        assert ratio == pytest.approx(np.exp(-0.8), abs=0.2)


def test_second_choice_probability_table():
    b = Behaviour()
    assert (b.utility_continue, b.utility_turn_away, b.utility_cross_other) == (0.0, -0.8, -1.2)
    p = second_choice_probabilities("green", b)
    u = np.array([0.0, -0.8, -1.2 + 2.5])
    np.testing.assert_allclose([p[r] for r in SECOND_ROUTES], np.exp(u) / np.exp(u).sum())
    assert list(p) == list(SECOND_ROUTES)
    assert p == second_choice_probabilities(SignalState.GREEN)
    q = second_choice_probabilities("red")
    assert q["continue"] > q["turn_away"] > q["cross_other"]
    assert second_choice_probabilities("unknown") == pytest.approx(q)
    y = second_choice_probabilities("yellow")
    assert q["cross_other"] < y["cross_other"] < p["cross_other"]
    for st in ("green", "red", "yellow", 0, 1, 2):
        assert sum(second_choice_probabilities(st).values()) == pytest.approx(1.0)
    other = Behaviour(utility_cross_other=5.0)
    assert second_choice_probabilities("red", other)["cross_other"] > 0.9
    with pytest.raises(ValueError, match="purple"):
        second_choice_probabilities("purple")
    with pytest.raises(ValueError, match="behaviour"):
        second_choice_probabilities("red", "fast")


def test_choice_frequencies_match_true_probabilities(big):
    tracks, _ = big
    routes = [tr.info["route"] for tr in tracks]
    counts = Counter(routes)
    for r in ROUTES:
        mean_p = np.mean([tr.info["choice_probs"][r] for tr in tracks])
        assert abs(counts[r] / len(tracks) - mean_p) < 0.07
    # the signal matters strongly
    def freq(state):
        sub = [tr for tr in tracks if tr.info["signal_states"]["ahead"] == state]
        return np.mean([tr.info["route"] == "cross_straight" for tr in sub]), len(sub)

    f_green, n_green = freq("green")
    f_red, n_red = freq("red")
    assert n_green > 100 and n_red > 100
    assert f_green > 0.75 and f_red < 0.35 and f_green > 3 * f_red


def test_choice_probability_table():
    b = Behaviour()
    p = choice_probabilities("green", "red", b)
    u = np.array([2.5, -0.3, -0.4])
    np.testing.assert_allclose([p[r] for r in ROUTES], np.exp(u) / np.exp(u).sum())
    assert p == choice_probabilities(SignalState.GREEN, 0)
    q = choice_probabilities("red", "red")
    assert q["cross_straight"] > q["cross_turn"] > q["walk_on"]
    assert choice_probabilities("unknown", "red") == pytest.approx(q)
    y = choice_probabilities("yellow", "red")
    assert q["cross_straight"] < y["cross_straight"] < p["cross_straight"]
    for st in [("green", "red"), ("red", "green"), ("yellow", "yellow")]:
        assert sum(choice_probabilities(*st).values()) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="purple"):
        choice_probabilities("purple", "red")


def test_waiting_at_red(big):
    tracks, scene = big
    red_choosers = [tr for tr in tracks
                    if tr.info["route"] != "walk_on"
                    and tr.info["signal_states"]["ahead" if tr.info["route"] == "cross_straight"
                                                  else "turn"] == "red"]
    waited = [tr for tr in red_choosers if tr.info["waited_s"] > 0]
    assert len(red_choosers) > 30
    assert 0.3 < len(waited) / len(red_choosers) <= 0.75
    assert all(tr.info["waited_s"] == 0 for tr in tracks if tr not in red_choosers)
    for tr in waited:
        step = np.linalg.norm(np.diff(tr.xy, axis=0), axis=1)
        # standing: displacement over 1 s is tiny for about waited_s seconds
        disp = np.linalg.norm(tr.xy[10:] - tr.xy[:-10], axis=1)
        assert np.sum(disp < 0.3) * 0.1 >= tr.info["waited_s"] - 1.5
        assert not tr.info["crossed_on_red"]
        assert np.max(step) < 0.5
        # they wait in the crossing segment, at the curb of their crosswalk
        if tr.info["waited_s"] > 3.0:
            still = np.flatnonzero(disp < 0.2)
            assert still.size and np.all((tr.labels[still] >= 8) & (tr.labels[still] < 16))
    # some cross on red
    assert any(tr.info["crossed_on_red"] for tr in red_choosers)


def test_waiting_at_red_second_crossing(big):
    tracks, _ = big
    red = [tr for tr in tracks if tr.info["second_route"] == "cross_other"
           and tr.info["second_signal_state"] == "red"]
    waited = [tr for tr in red if tr.info["second_waited_s"] > 0]
    assert len(red) > 30
    assert 0.3 < len(waited) / len(red) <= 0.75
    assert all(tr.info["second_waited_s"] == 0 for tr in tracks if tr not in red)
    assert any(tr.info["second_crossed_on_red"] for tr in red)
    for tr in waited:
        assert not tr.info["second_crossed_on_red"]
        t2 = tr.info["second_decision_time"]
        after = tr.t >= t2 - 1e-9
        disp = np.linalg.norm(tr.xy[10:] - tr.xy[:-10], axis=1)
        still = np.flatnonzero((disp < 0.2) & after[:-10])
        assert np.sum((disp < 0.3) & after[:-10]) * 0.1 >= tr.info["second_waited_s"] - 1.5
        # they wait in the second crossing's segment, at the far corner
        if tr.info["second_waited_s"] > 3.0:
            second = _runs(tr.labels)[2]
            assert still.size and np.all(tr.labels[still] == second)
        assert np.max(np.linalg.norm(np.diff(tr.xy, axis=0), axis=1)) < 0.5


def test_transfer_geometry(transfer):
    tracks, scene = transfer
    assert len(tracks) == 200
    assert np.degrees(scene.map.orientation) == pytest.approx(-35.0)
    assert set(tr.info["route"] for tr in tracks) == set(ROUTES)
    assert set(tr.info["second_route"] for tr in tracks) == set(SECOND_ROUTES) | {None}
    for tr in tracks:
        assert tr.duration >= 7.5
    ds = make_dataset(seed=1, n_train=20, n_test=5, geometry=TRANSFER_GEOMETRY)
    assert ds.geometry == TRANSFER_GEOMETRY and len(ds.train) == 20


# ------------------------------------------------------------------------------ route classification
def _decision_futures(tracks, future_s: float = 5.0):
    """(track, true future (H, 2)) at the first decision of every track that covers it."""
    out = []
    for tr in tracks:
        try:
            w = tr.window(tr.info["decision_time"], future_s=future_s)
        except ValueError:
            continue
        out.append((tr, w.future.xy))
    return out


def _rate(pairs, geometry=DEFAULT_GEOMETRY):
    got = [classify_first_route(fut, tr, geometry) for tr, fut in pairs]
    truth = [tr.info["route"] for tr, _ in pairs]
    return np.mean([g == t for g, t in zip(got, truth)]), got, truth


def test_classify_first_route_recovers_true_routes(dataset, big):
    # the true 5 s futures from the decision instant on are classified as the true route;
    # measured 100 % on both sets (1000 tracks of seed 11 and the 273 of make_dataset(0)),
    # 99.8 % over 10 000 tracks of seeds 20-29
    for tracks in (big[0], _all_tracks(dataset)):
        pairs = _decision_futures(tracks)
        assert len(pairs) >= 0.95 * len(tracks)
        rate, got, truth = _rate(pairs)
        assert rate >= 0.95
        for route in ROUTES:  # no route is sacrificed for the others
            sel = [g for g, t in zip(got, truth) if t == route]
            assert len(sel) > 20 and np.mean([g == route for g in sel]) >= 0.9
    # the waiting pedestrians (standing at the curb for the whole 5 s) included
    waiting = [(tr, f) for tr, f in _decision_futures(big[0]) if tr.info["waited_s"] > 8.0]
    assert len(waiting) > 20 and _rate(waiting)[0] >= 0.95


def test_classify_first_route_transfer_geometry(transfer):
    # narrow sidewalks and wide corner arcs: cross_straight first walks up the other arm
    # like walk_on, so 5 s futures are more ambiguous (179 / 200 here), 8 s futures much
    # less (196 / 200)
    rate5 = _rate(_decision_futures(transfer[0]), TRANSFER_GEOMETRY)[0]
    rate8 = _rate(_decision_futures(transfer[0], 8.0), TRANSFER_GEOMETRY)[0]
    assert rate5 >= 0.85 and rate8 >= 0.95
    # the wrong geometry gives a different (worse) answer
    assert _rate(_decision_futures(transfer[0], 8.0), DEFAULT_GEOMETRY)[0] < rate8


def test_classify_first_route_batch_and_route_probabilities(big):
    tracks = big[0]
    pairs = _decision_futures(tracks)[:30]
    tr, fut = pairs[0]
    # the futures of other tracks that started at the same corner and arm, as candidates
    same = [f for t, f in pairs if (t.info["start_corner"], t.info["start_arm"]) ==
            (tr.info["start_corner"], tr.info["start_arm"])]
    h = min(len(f) for f in same)
    cands = np.stack([f[:h] for f in same])
    routes = classify_first_route(cands, tr)
    assert isinstance(routes, list) and len(routes) == len(same)
    assert routes == [classify_first_route(c, tr) for c in cands]
    assert routes[0] == tr.info["route"]
    # predicted route probabilities: the candidate weights summed per route
    w = np.full(len(same), 1.0 / len(same))
    probs = {r: float(sum(wi for wi, ri in zip(w, routes) if ri == r)) for r in ROUTES}
    assert sum(probs.values()) == pytest.approx(1.0)
    assert set(probs) == set(tr.info["choice_probs"])
    # a single point, a list input and a torch tensor work
    assert classify_first_route(fut[:1].tolist(), tr) in ROUTES
    torch = pytest.importorskip("torch")
    assert classify_first_route(torch.tensor(fut, dtype=torch.float32), tr) == tr.info["route"]


def test_classify_first_route_hand_made_paths(big):
    tracks, scene = big
    tr = tracks[0]
    g = DEFAULT_GEOMETRY
    c = scene.map.corners[tr.info["start_corner"]]
    e_u, e_v = (c.e_l, c.e_r) if tr.info["start_arm"] == "l" else (c.e_r, c.e_l)

    def world(uv):
        uv = np.asarray(uv, dtype=float)
        return c.point + uv[..., :1] * e_u + uv[..., 1:] * e_v

    q0 = tr.xy[int(np.argmin(np.abs(tr.t - tr.info["decision_time"])))]
    d = float((q0 - c.point) @ e_v)  # the approach lane
    u0 = float((q0 - c.point) @ e_u)
    assert u0 == pytest.approx(g.zone_size, abs=0.3)
    line = np.linspace(0.0, 1.0, 20)[:, None]

    def towards(p):
        return world((1 - line) * [u0, d] + line * np.asarray(p))

    m = g.crosswalk_center
    cases = {
        "cross_straight": [towards([-3.0, d]), towards([-1.0, m]), towards([0.5, d])],
        "cross_turn": [towards([m, -3.0]), towards([m, 0.5])],
        "walk_on": [towards([d, g.zone_size + 1.0]), towards([d, 4.0])],
    }
    for route, paths in cases.items():
        for p in paths:
            assert classify_first_route(p, tr) == route
    # standing still at the decision position: a tie, resolved to the first route
    assert classify_first_route(np.repeat(q0[None], 10, axis=0), tr) == ROUTES[0]
    # only the first exit from the block counts: crossing ahead, then turning right round
    ahead_then_turn = np.vstack([towards([-3.0, d]), world(np.stack(
        [np.full(20, -3.0), np.linspace(d, -20.0, 20)], -1))])
    assert classify_first_route(ahead_then_turn, tr) == "cross_straight"


def test_classify_first_route_bad_input(big):
    tracks, _ = big
    tr = tracks[0]
    fut = tr.window(tr.info["decision_time"]).future.xy
    for bad in (fut[0], fut[:, :1], fut[None, None], np.zeros((0, 2)), np.zeros((3, 0, 2))):
        with pytest.raises(ValueError, match="shape"):
            classify_first_route(bad, tr)
    nan = fut.copy()
    nan[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN or inf \(first at index \(3, 1\)"):
        classify_first_route(nan, tr)
    with pytest.raises(ValueError, match="numeric"):
        classify_first_route([["a", "b"]], tr)
    with pytest.raises(ValueError, match="track must be a Track"):
        classify_first_route(fut, tr.xy)
    with pytest.raises(ValueError, match="info lacks"):
        classify_first_route(fut, tr.replace(info={}))
    with pytest.raises(ValueError, match="start corner"):
        classify_first_route(fut, tr.replace(info={**tr.info, "start_arm": "x"}))
    with pytest.raises(ValueError, match="outside the track"):
        classify_first_route(fut, tr.replace(info={**tr.info, "decision_time": 1e6}))
    with pytest.raises(ValueError, match="geometry"):
        classify_first_route(fut, tr, geometry="default")


# ------------------------------------------------------------------------------ errors
@pytest.mark.parametrize("kwargs, match", [
    (dict(n_tracks=0), "n_tracks"),
    (dict(n_tracks=-3), "n_tracks"),
    (dict(n_tracks=2.5), "n_tracks"),
    (dict(n_tracks=True), "n_tracks"),
    (dict(n_tracks=3, seed=-1), "seed"),
    (dict(n_tracks=3, dt=0.0), "dt"),
    (dict(n_tracks=3, duration_s=-5.0), "duration_s"),
    (dict(n_tracks=3, geometry="big"), "geometry"),
    (dict(n_tracks=3, behaviour=Behaviour(start_distance=(2.0, 10.0))), "start_distance"),
    (dict(n_tracks=3, scene_id=5), "scene_id"),
])
def test_simulate_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate_intersection(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(road_half_width=-1.0), "road_half_width.*-1.0"),
    (dict(sidewalk_width=-4.0), "sidewalk_width.*-4.0"),
    (dict(sidewalk_width=1.0), "sidewalk_width"),
    (dict(corner_radius=-0.5), "corner_radius.*-0.5"),
    (dict(corner_radius=10.0), "corner_radius"),
    (dict(crosswalk_width=0.0), "crosswalk_width"),
    (dict(arm_length=5.0), "arm_length"),
    (dict(rotation_deg=float("nan")), "rotation_deg"),
    (dict(offset=(1.0,)), "offset"),
    (dict(road_half_width="wide"), "road_half_width"),
])
def test_geometry_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        IntersectionGeometry(**kwargs)


@pytest.mark.parametrize("factory, kwargs, match", [
    (SignalPlan, dict(cycle_s=0.0), "cycle_s"),
    (SignalPlan, dict(green_s=-2.0), "green_s"),
    (SignalPlan, dict(green_s=58.0, yellow_s=3.0), "green_s"),
    (Behaviour, dict(p_wait=1.5), "p_wait"),
    (Behaviour, dict(speed_range=(1.9, 0.8)), "speed_range"),
    (Behaviour, dict(speed_std=-0.1), "speed_std"),
    (Behaviour, dict(measurement_noise=-0.01), "measurement_noise"),
    (Behaviour, dict(utility_cross_other="low"), "utility_cross_other"),
    (Behaviour, dict(utility_turn_away=float("inf")), "utility_turn_away"),
    (Behaviour, dict(utility_continue=None), "utility_continue"),
])
def test_plan_and_behaviour_bad_arguments(factory, kwargs, match):
    with pytest.raises(ValueError, match=match):
        factory(**kwargs)


def test_make_dataset_bad_arguments():
    with pytest.raises(ValueError, match="n_train"):
        make_dataset(n_train=0)
    with pytest.raises(ValueError, match="n_test"):
        make_dataset(n_test=-1)
    with pytest.raises(ValueError, match="bogus"):
        make_dataset(bogus=1)
    with pytest.raises(ValueError, match="label"):
        segment_name(24)
