"""Lanelet2 map import: corner finding, crosswalks, zones (synthetic lines and the SinD maps)."""

import importlib.util
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

from bayes_casnsc.scene import SceneMap
from bayes_casnsc.scene.lanelet import (
    LaneletConfig,
    crosswalk_arm_labels,
    scene_map_from_lines,
    with_association,
)

SIND = Path(os.environ.get("BAYES_CASNSC_SIND",
                           Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "sind"))
CHONGQING_MAP = SIND / "Chongqing" / "NR_ll2.osm"
CHANGCHUN_MAP = SIND / "Changchun" / "Changchun_Pudong.osm"

W, R, G, CW, L, S = 6.0, 4.0, 0.5, 4.0, 30.0, 4.0  # road half width, radius, setback, ...
THETA = math.radians(23.0)
OFFSET = np.array([12.0, -7.0])


def _rot(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def world(p, k=0):
    """Local NE-block coordinates rotated by k * 90 deg, then to the world frame."""
    return np.asarray(p, float) @ _rot(k * math.pi / 2).T @ _rot(THETA).T + OFFSET


def intersection_lines():
    """Curbstones (each block split into straight / arc / straight pieces, as in SinD), zebra
    borders and stop lines of a rotated four-way intersection with rounded corners."""
    curbs, zebras, stops = {}, {}, {}
    ang = np.linspace(-math.pi / 2, -math.pi, 9)
    arc = np.c_[W + R + R * np.cos(ang), W + R + R * np.sin(ang)]  # (W+R, W) -> (W, W+R)
    x0 = W + R + G
    for k in range(4):
        curbs[f"{-100 - 3 * k}"] = world([[W + L, W], [W + R, W]], k)
        curbs[f"{-101 - 3 * k}"] = world(arc, k)
        curbs[f"{-102 - 3 * k}"] = world([[W, W + R], [W, W + L]], k)
        zebras[f"{-200 - 2 * k}"] = world([[x0, -W], [x0, W]], k)
        zebras[f"{-201 - 2 * k}"] = world([[x0 + CW, -W], [x0 + CW, W]], k)
        stops[f"{-300 - k}"] = world([[x0 + CW + 1.0, 0.0], [x0 + CW + 1.0, W]], k)
    return curbs, zebras, stops


def test_corners_from_curb_chains():
    curbs, zebras, _ = intersection_lines()
    imp = scene_map_from_lines(curbs, zebras=zebras, scene_id="syn")
    m = imp.map
    assert sorted(m.corners) == ["NE", "NW", "SE", "SW"]
    assert len(m.crosswalks) == 4 and imp.info["crosswalk_source"] == "zebras"
    assert sorted(crosswalk_arm_labels(m).values()) == ["E", "N", "S", "W"]
    for k, cid in enumerate(["NE", "NW", "SW", "SE"]):
        c = m.corners[cid]
        # corner point where the straight curbs meet; frame right-handed along the curbs
        np.testing.assert_allclose(c.point, world([[W, W]], k)[0], atol=1e-6)
        assert c.e_l[0] * c.e_r[1] - c.e_l[1] * c.e_r[0] > 0.99
        np.testing.assert_allclose(c.e_l, world([[1, 0]], k)[0] - world([[0, 0]], k)[0], atol=1e-6)
        assert {c.curb_l, c.curb_r} == {f"{cid}_l", f"{cid}_r"} and f"{cid}_arc" in m.curbs
        # crosswalks in corner-relative order: first across the road beside curb l
        arms = crosswalk_arm_labels(m)
        assert [arms[x] for x in c.crosswalks] == [["E", "N"], ["N", "W"], ["W", "S"], ["S", "E"]][k]
        # the zone: square of side z clipped to the sidewalk (the cut behind the arc removed)
        z = max(S + 0.5, R + G + CW + 0.8)
        assert imp.info["zone_size"][cid] == pytest.approx(z)
        assert c.zone_shape.area == pytest.approx(z * z - (R * R - math.pi * R * R / 4), rel=0.02)
        d = c.curb_distances(c.zone)
        assert d.min() > -1e-6 and d.max() <= z + 1e-6
    assert imp.info["warnings"] == []


def test_json_round_trip_gives_the_same_frames():
    curbs, zebras, _ = intersection_lines()
    m = scene_map_from_lines(curbs, zebras=zebras).map
    m2 = SceneMap.from_dict(m.to_dict())
    for cid, c in m.corners.items():
        np.testing.assert_allclose(m2.corners[cid].e_l, c.e_l, atol=1e-12)
        np.testing.assert_allclose(m2.corners[cid].e_r, c.e_r, atol=1e-12)
        np.testing.assert_allclose(m2.corners[cid].zone, c.zone, atol=1e-12)


def test_crosswalks_from_stop_lines():
    curbs, zebras, stops = intersection_lines()
    m = scene_map_from_lines(curbs, stop_lines=stops,
                             config=LaneletConfig(crosswalk_offset=1.0, crosswalk_width=CW)).map
    ref = scene_map_from_lines(curbs, zebras=zebras).map
    assert sorted(m.crosswalks) == [f"stop_{k}" for k in sorted(stops)]
    # each band coincides with the zebra crosswalk of its arm
    arms, ref_arms = crosswalk_arm_labels(m), crosswalk_arm_labels(ref)
    for cid, cw in m.crosswalks.items():
        other = next(ref.crosswalks[r] for r, a in ref_arms.items() if a == arms[cid])
        assert cw.shape.symmetric_difference(other.shape).area < 0.02 * other.shape.area
    for c in m.corner_list():
        assert len(c.crosswalks) == 2


def test_association_and_errors():
    curbs, zebras, _ = intersection_lines()
    m = scene_map_from_lines(curbs, zebras=zebras).map
    cw = sorted(m.crosswalks)
    m2 = with_association(m, {cw[0]: "P1"})
    assert m2.crosswalks[cw[0]].signal_id == "P1" and m2.crosswalks[cw[1]].signal_id is None
    assert m.crosswalks[cw[0]].signal_id is None  # the original is unchanged
    with pytest.raises(ValueError, match="names crosswalk"):
        with_association(m, {"nope": "P1"})
    with pytest.raises(TypeError, match="mapping"):
        with_association(m, [("a", "b")])
    with pytest.raises(ValueError, match="crosswalk_source"):
        LaneletConfig(crosswalk_source="paint")
    with pytest.raises(ValueError, match="at least one curbstone"):
        scene_map_from_lines({})
    with pytest.raises(ValueError, match="sidewalk_width"):
        LaneletConfig(sidewalk_width=-1)
    with pytest.raises(TypeError, match="config must be a LaneletConfig"):
        scene_map_from_lines(curbs, config={"sidewalk_width": 3.0})


def test_config_overrides():
    base = LaneletConfig(sidewalk_width=3.0)
    cfg = LaneletConfig.with_options(base, zone_margin=1.5)
    assert cfg.sidewalk_width == 3.0 and cfg.zone_margin == 1.5 and base.zone_margin == 0.8
    assert LaneletConfig.with_options() == LaneletConfig()
    with pytest.raises(TypeError, match="unknown map option"):
        LaneletConfig.with_options(sidewalk=3.0)
    with pytest.raises(ValueError, match="zebra_min_gap"):
        LaneletConfig(zebra_min_gap=13.0)
    curbs, zebras, _ = intersection_lines()
    wide = scene_map_from_lines(curbs, zebras=zebras, config=LaneletConfig(max_zone=6.0))
    assert max(wide.info["zone_size"].values()) == pytest.approx(6.0)


def test_straight_curbs_give_no_corner():
    m = scene_map_from_lines({"1": np.array([[0.0, 0.0], [30.0, 0.0]]),
                              "2": np.array([[0.0, 10.0], [30.0, 10.2]])}).map
    assert m.corners == {} and len(m.curbs) == 2


def test_missing_lanelet2_names_the_extra(monkeypatch, tmp_path):
    from bayes_casnsc.scene.lanelet import load_lanelet_map

    monkeypatch.setitem(sys.modules, "lanelet2", None)
    with pytest.raises(ImportError, match=r"pip install 'bayes_casnsc\[maps\]'"):
        load_lanelet_map(tmp_path / "x.osm")


# ---------------------------------------------------------------------------- with lanelet2
needs_lanelet2 = pytest.mark.skipif(importlib.util.find_spec("lanelet2") is None,
                                    reason="lanelet2 not installed (pip install 'bayes_casnsc[maps]')")


def write_osm(path, curbs=(), lines=(), crosswalk_lanelets=()):
    """Write line strings ``[(points, attrs)]`` and crosswalk lanelets with lanelet2."""
    import lanelet2
    from lanelet2.core import AttributeMap, Lanelet, LaneletMap, LineString3d, Point3d, getId
    from lanelet2.projection import LocalCartesianProjector

    def ls(pts, attrs):
        return LineString3d(getId(), [Point3d(getId(), float(x), float(y), 0.0) for x, y in pts],
                            AttributeMap(attrs))

    m = LaneletMap()
    for pts in curbs:
        m.add(ls(pts, {"type": "curbstone", "subtype": "low"}))
    for pts, attrs in lines:
        m.add(ls(pts, attrs))
    for left, right in crosswalk_lanelets:
        m.add(Lanelet(getId(), ls(left, {"type": "zebra"}), ls(right, {"type": "zebra"}),
                      AttributeMap({"type": "lanelet", "subtype": "crosswalk"})))
    lanelet2.io.write(str(path), m, LocalCartesianProjector(lanelet2.io.Origin(0, 0)))
    return path


@needs_lanelet2
def test_osm_with_crosswalk_lanelets(tmp_path):
    from bayes_casnsc.scene.lanelet import import_lanelet_map

    curbs, zebras, _ = intersection_lines()
    z = list(zebras.values())
    path = write_osm(tmp_path / "x.osm", curbs=list(curbs.values()),
                     crosswalk_lanelets=[(z[2 * k], z[2 * k + 1]) for k in range(4)])
    imp = import_lanelet_map(path)
    m = imp.map
    assert imp.info["crosswalk_source"] == "lanelets" and len(m.crosswalks) == 4
    assert all(k.startswith("lanelet_") for k in m.crosswalks)
    assert sorted(m.corners) == ["NE", "NW", "SE", "SW"] and m.scene_id == "x"
    for k, cid in enumerate(["NE", "NW", "SW", "SE"]):
        np.testing.assert_allclose(m.corners[cid].point, world([[W, W]], k)[0], atol=0.02)
        assert len(m.corners[cid].crosswalks) == 2


@needs_lanelet2
def test_bad_osm_files(tmp_path):
    from bayes_casnsc.scene.lanelet import load_lanelet_map

    with pytest.raises(FileNotFoundError, match="not found"):
        load_lanelet_map(tmp_path / "missing.osm")
    bad = tmp_path / "bad.osm"
    bad.write_text("this is not xml")
    with pytest.raises(ValueError, match="not a readable lanelet2"):
        load_lanelet_map(bad)
    path = write_osm(tmp_path / "nocurb.osm", lines=[([(0, 0), (5, 0)], {"type": "zebra"})])
    with pytest.raises(ValueError, match="no 'curbstone'"):
        load_lanelet_map(path)


# ---------------------------------------------------------------------------- the SinD maps
def _need(path):
    if not path.is_file():
        pytest.skip(f"SinD map {path} not found (set BAYES_CASNSC_SIND to the data folder)")


def _check_corners(m: SceneMap):
    centre = np.mean([c.point for c in m.corner_list()], axis=0)
    for c in m.corner_list():
        assert c.e_l[0] * c.e_r[1] - c.e_l[1] * c.e_r[0] > 0.99  # right-handed, ~90 deg
        # the corner's bend lies in the quadrant of its frame, near the corner point
        arc = m.curbs[f"{c.id}_arc"].points
        assert c.curb_distances(arc).min() > -0.5
        assert np.linalg.norm(arc - c.point, axis=1).min() < 15.0
        # the intersection centre is on the roadway side of both curbs
        assert (c.curb_distances(centre[None])[0] < 0).all()
        # compass id from the corner's position around the centre
        d = c.point - centre
        assert c.id == ("N" if d[1] > 0 else "S") + ("E" if d[0] > 0 else "W")
        # the zone is on the sidewalk: c_l, c_r >= 0 and no curb runs through it
        assert c.zone is not None and c.zone_shape.area > 5.0
        assert c.curb_distances(c.zone).min() > -1e-6
        inner = c.zone_shape.buffer(-0.05)
        for cb in m.curbs.values():
            assert not inner.intersects(cb.line), (c.id, cb.id)
        assert len(c.crosswalks) == 2


@needs_lanelet2
def test_chongqing_map():
    from bayes_casnsc.scene.lanelet import import_lanelet_map

    _need(CHONGQING_MAP)
    imp = import_lanelet_map(CHONGQING_MAP)
    m = imp.map
    assert imp.info["crosswalk_source"] == "zebras"
    assert len(m.corners) == 4 and len(m.crosswalks) == 4
    assert len(m.curbs) == 12  # 16 curbstones in 4 chains, each split into l / arc / r
    assert all(len(v) == 4 for v in imp.info["corner_curbs"].values())
    assert sorted(crosswalk_arm_labels(m).values()) == ["E", "N", "S", "W"]
    assert imp.info["warnings"] == []
    _check_corners(m)
    # crosswalks are 5-6 m wide bands between the zebra borders
    for cw in m.crosswalks.values():
        rect = cw.shape.minimum_rotated_rectangle
        sides = np.linalg.norm(np.diff(np.asarray(rect.exterior.coords)[:3], axis=0), axis=1)
        assert 5.0 < sides.min() < 6.5 and 20.0 < sides.max() < 27.0


@needs_lanelet2
def test_changchun_map():
    from bayes_casnsc.scene.lanelet import import_lanelet_map

    _need(CHANGCHUN_MAP)
    imp = import_lanelet_map(CHANGCHUN_MAP)
    m = imp.map
    assert imp.info["crosswalk_source"] == "stop_lines"  # the map draws no crosswalks
    assert len(m.corners) == 4 and len(m.crosswalks) == 4
    assert imp.info["excluded_curbs"] == ["-106221", "-106222"]  # spurs that double back
    assert len(m.curbs) == 14
    _check_corners(m)
    # each band spans the road between the curbs: both ends within 0.5 m of a curb
    curbs = shapely.union_all([c.line for c in m.curbs.values()])
    for cw in m.crosswalks.values():
        for p in cw.polygon:
            assert curbs.distance(shapely.Point(p)) < 0.5
