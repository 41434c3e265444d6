import json

import numpy as np
import pytest

from bayes_casnsc.scene import Crosswalk, Curb, SceneMap


def corner_map(theta=0.0, shift=(0.0, 0.0)):
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s], [s, c]])

    def tf(p):
        return np.asarray(p, float) @ R.T + shift

    curbs = [Curb("h", tf([[20, 5], [5, 5]])), Curb("v", tf([[5, 5], [5, 20]]))]
    cw = [Crosswalk("cw", tf([[5, 6], [-5, 6], [-5, 9], [5, 9]]), "P1")]
    zone = tf([[5, 5], [10, 5], [10, 10], [5, 10]])
    corners = [{"id": "c", "point": tf([5, 5]), "curb_l": "h", "curb_r": "v", "zone": zone,
                "crosswalks": ["cw"]}]
    return SceneMap(curbs, corners, cw, roi=(-30, -30, 30, 30)), tf


def test_corner_frame_and_curb_distances():
    m, tf = corner_map()
    corner = m.corner_list()[0]
    np.testing.assert_allclose(corner.e_l, [1, 0], atol=1e-12)
    np.testing.assert_allclose(corner.e_r, [0, 1], atol=1e-12)
    # a point on the sidewalk 2 m from curb h and 3 m from curb v
    np.testing.assert_allclose(corner.curb_distances(np.array([[8.0, 7.0]])), [[2.0, 3.0]])
    # on the road beside curb h: negative c_l
    assert corner.curb_distances(np.array([[8.0, 3.0]]))[0, 0] == pytest.approx(-2.0)


def test_curb_distances_rigid_invariance():
    m0, _ = corner_map()
    m1, tf = corner_map(0.7, (3.0, -4.0))
    p = np.array([[8.0, 7.0], [12.0, 5.5], [4.0, 9.0]])
    np.testing.assert_allclose(m1.corner_list()[0].curb_distances(tf(p)),
                               m0.corner_list()[0].curb_distances(p), atol=1e-9)


def test_orientation_and_zones():
    m, tf = corner_map(np.deg2rad(23))
    assert np.degrees(m.orientation) == pytest.approx(23.0, abs=1e-6)
    m2, _ = corner_map(np.deg2rad(113))  # modulo 90 degrees
    assert np.degrees(m2.orientation) == pytest.approx(23.0, abs=1e-6)
    np.testing.assert_array_equal(m.corner_zone_index(tf([[7, 7], [0, 0]])), [0, -1])
    assert m.crosswalk_index(tf([[0, 7.5]]))[0] == 0


def test_bad_geometry_errors():
    with pytest.raises(ValueError, match="parallel"):
        SceneMap([Curb("a", [[0, 0], [10, 0]]), Curb("b", [[0, 1], [10, 1]])],
                 [{"id": "c", "point": [0, 0], "curb_l": "a", "curb_r": "b"}])
    with pytest.raises(ValueError, match="unknown curb 'zz'"):
        SceneMap([Curb("a", [[0, 0], [10, 0]])],
                 [{"id": "c", "point": [0, 0], "curb_l": "a", "curb_r": "zz"}])
    with pytest.raises(ValueError, match="right-handed"):
        SceneMap([Curb("h", [[20, 5], [5, 5]]), Curb("v", [[5, 5], [5, 20]])],
                 [{"id": "c", "point": [5, 5], "curb_l": "v", "curb_r": "h"}])
    with pytest.raises(ValueError, match="NaN"):
        Curb("a", [[0, 0], [np.nan, 1]])
    with pytest.raises(ValueError, match="degenerate"):
        Crosswalk("x", [[0, 0], [1, 1], [2, 2]])


def test_dict_round_trip():
    m, _ = corner_map(0.3)
    back = SceneMap.from_dict(m.to_dict())
    assert back.orientation == pytest.approx(m.orientation)
    np.testing.assert_allclose(back.corner_list()[0].e_l, m.corner_list()[0].e_l)
    assert back.crosswalks["cw"].signal_id == "P1"


def test_scene_checks_on_load():
    from bayes_casnsc.data.synthetic import make_dataset
    from bayes_casnsc.scene.scene import Scene

    ds = make_dataset(seed=0, n_train=2, n_test=1)
    d = ds.scene.to_dict()
    # a self-intersecting corner zone (a bow tie)
    bad = json.loads(json.dumps(d))
    z = bad["map"]["corners"][0]["zone"]
    bad["map"]["corners"][0]["zone"] = [z[0], z[2], z[1], z[3]]
    with pytest.raises(ValueError, match="zone is not a simple polygon"):
        Scene.from_dict(bad)
    # a crosswalk naming a signal the timeline lacks
    bad = json.loads(json.dumps(d))
    bad["map"]["crosswalks"][0]["signal"] = "P9"
    with pytest.raises(ValueError, match="names signal 'P9'.*does not look like the map"):
        Scene.from_dict(bad)
    assert Scene.from_dict(d).map.roi == ds.scene.map.roi
