import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bayes_casnsc.features import (
    FeatureSet,
    available_feature_sets,
    get_feature_set,
    register_feature_set,
    traffic_light_feature,
)
from bayes_casnsc.scene import Crosswalk, Curb, Scene, SceneMap, SignalTimeline


def test_registry_and_user_feature_sets():
    assert {"asnsc", "casnsc1", "casnsc2", "casnsc3"} <= set(available_feature_sets())
    fs = FeatureSet("test_radius", ("r",), lambda xy, t, s: np.hypot(xy[:, :1], xy[:, 1:]))
    register_feature_set(fs, overwrite=True)
    assert get_feature_set("test_radius")(np.array([[3.0, 4.0]]), 0.0)[0, 0] == 5.0
    with pytest.raises(ValueError, match="already registered"):
        register_feature_set(fs)
    with pytest.raises(ValueError, match="unknown feature set 'zzz'"):
        get_feature_set("zzz")
    bad = FeatureSet("test_bad", ("a", "b"), lambda xy, t, s: xy[:, :1])
    with pytest.raises(ValueError, match="returned shape"):
        bad(np.zeros((3, 2)), 0.0)


def test_traffic_light_encoding_keeps_all_four_phases_apart():
    # (g_l, g_r): complementary phases at +-0.5, switching together at +-1.5
    levels = np.array([[1, 0], [0, 1], [0, 0], [1, 1]], float)
    np.testing.assert_allclose(traffic_light_feature(levels), [0.5, -0.5, -1.5, 1.5])


def _scene(theta=0.0, shift=(0.0, 0.0), timeline=None, cw_signal="P1"):
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s], [s, c]])

    def tf(p):
        return np.asarray(p, float) @ R.T + np.asarray(shift)

    W = 5.0
    curbs, corners, cws = [], [], []
    quads = [(1, 1), (-1, 1), (-1, -1), (1, -1)]
    for k, (sx, sy) in enumerate(quads):
        a = [[sx * 25, sy * W], [sx * W, sy * W]]
        b = [[sx * W, sy * W], [sx * W, sy * 25]]
        curbs += [Curb(f"a{k}", tf(a)), Curb(f"b{k}", tf(b))]
        la, lb = (f"a{k}", f"b{k}") if sx * sy > 0 else (f"b{k}", f"a{k}")
        corners.append({"id": f"c{k}", "point": tf([sx * W, sy * W]), "curb_l": la, "curb_r": lb,
                        "crosswalks": [f"v{k}", f"h{k}"]})
        cws.append(Crosswalk(f"v{k}", tf([[sx * W, sy * 6], [0, sy * 6], [0, sy * 9], [sx * W, sy * 9]]), cw_signal))
        cws.append(Crosswalk(f"h{k}", tf([[sx * 6, sy * W], [sx * 6, 0], [sx * 9, 0], [sx * 9, sy * W]]), "P2"))
    m = SceneMap(curbs, corners, cws, roi=(-40, -40, 40, 40))
    tl = timeline or SignalTimeline({"P1": [(0, "green"), (30, "red")], "P2": [(0, "red"), (30, "green")]})
    return Scene(m, tl), tf


@settings(max_examples=25, deadline=None)
@given(theta=st.floats(-0.6, 0.6), dx=st.floats(-50, 50), dy=st.floats(-50, 50),
       seed=st.integers(0, 10_000))
def test_rigid_motion_invariance(theta, dx, dy, seed):
    """Moving the scene and the points together leaves casnsc2/casnsc3 unchanged; asnsc moves.
    (Rotations stay within +-0.6 rad so the reduced curb angle, defined modulo 90 degrees,
    does not wrap.)"""
    s0, _ = _scene()
    s1, tf = _scene(theta, (dx, dy))
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-20, 20, size=(30, 2))
    t = rng.uniform(0, 60, size=30)
    for name in ("casnsc2", "casnsc3"):
        fs = get_feature_set(name)
        np.testing.assert_allclose(fs(tf(xy), t, s1), fs(xy, t, s0), atol=1e-7)
    asnsc = get_feature_set("asnsc")
    if abs(dx) + abs(dy) > 1e-3:
        assert not np.allclose(asnsc(tf(xy), t, s1), asnsc(xy, t, s0))


def test_curb_distance_signs_follow_the_corner_frame():
    scene, _ = _scene()
    X = get_feature_set("casnsc3")(np.array([[7.0, 8.0], [7.0, 3.0]]), np.array([0.0, 0.0]), scene)
    # nearest corner (5, 5): sidewalk point 3 m and 2 m from the two curbs; a road point
    # beside the horizontal curb has a negative distance to it
    np.testing.assert_allclose(X[0, :2], [3.0, 2.0])
    assert X[1, 0] < 0
    # at t = 0 the corner's 'l' crosswalk (P1) is green and 'r' (P2) red: tr = 2*1 + 0 - 1.5
    assert X[0, 2] == pytest.approx(0.5)


def test_feature_errors():
    scene, _ = _scene()
    with pytest.raises(ValueError, match="needs a scene"):
        get_feature_set("casnsc3")(np.zeros((2, 2)), 0.0, None)
    empty = Scene(SceneMap([Curb("a", [[0, 0], [1, 0]])], roi=(-1, -1, 2, 2)), SignalTimeline({}))
    with pytest.raises(ValueError, match="has none"):
        get_feature_set("casnsc1")(np.zeros((2, 2)), 0.0, empty)
    with pytest.raises(ValueError, match="names signal 'P9'"):
        _scene(cw_signal="P9")  # refused when the scene is built, before any feature
    # outside the timeline the state is unknown (g = 0.5), not an error
    late = get_feature_set("casnsc1")(np.array([[7.0, 7.0]]), np.array([-5.0]), scene)
    assert late[0, 2] == pytest.approx(2 * 0.5 + 0.5 - 1.5)


def _moved_scene(scene, tf, R):
    from bayes_casnsc.scene import Scene, SceneMap

    d = scene.map.to_dict()
    for c in d["curbs"]:
        c["points"] = tf(c["points"]).tolist()
    for c in d["crosswalks"]:
        c["polygon"] = tf(c["polygon"]).tolist()
    for c in d["corners"]:
        c["point"] = tf(c["point"]).tolist()
        c["zone"] = tf(c["zone"]).tolist()
    corners = np.array([c["point"] for c in d["corners"]])
    d["roi"] = [*(corners.min(0) - 40), *(corners.max(0) + 40)]
    d["orientation_deg"] = None
    return Scene(SceneMap.from_dict(d), scene.signals, scene_id="moved")


def test_casnsc3_predictions_follow_a_rigid_motion_of_the_scene(small_dataset, fitted_casnsc3,
                                                               fitted_asnsc):
    """The same fitted CASNSC-3 model, applied to a rotated and translated copy of the scene
    and of the observed track, predicts the moved paths with the same weights (the session's
    fitted models: the invariance holds for any fit, whatever its sizes)."""
    ds, model = small_dataset, fitted_casnsc3
    theta, shift = 0.4, np.array([30.0, -12.0])
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])

    def tf(p):
        return np.asarray(p, float) @ R.T + shift

    moved = _moved_scene(ds.scene, tf, R)
    for tr in list(ds.test)[:4]:
        win = tr.window(tr.info["decision_time"])
        a = model.predict(win.observed, ds.scene, win.t_now)
        b = model.predict(win.observed.replace(xy=tf(win.observed.xy)), moved, win.t_now)
        np.testing.assert_allclose(b.weights, a.weights, atol=1e-6)
        np.testing.assert_allclose(b.paths, tf(a.paths), atol=1e-5)
        np.testing.assert_allclose(b.std, a.std, atol=1e-6)
    # ASNSC (world positions and velocities) is not invariant
    asnsc = fitted_asnsc
    win = ds.test[0].window(ds.test[0].info["decision_time"])
    a = asnsc.predict(win.observed, ds.scene, win.t_now)
    b = asnsc.predict(win.observed.replace(xy=tf(win.observed.xy)), moved, win.t_now)
    assert not np.allclose(b.paths[b.best], tf(a.paths[a.best]), atol=0.5)


@pytest.mark.parametrize("name", ["asnsc", "casnsc1", "casnsc2", "casnsc3"])
def test_batch_program_equals_numpy_features(name, small_dataset):
    """The programs of the rollout give the numpy features and frames exactly, on tensors
    and on numpy arrays."""
    import torch

    scene = small_dataset.scene
    fs = get_feature_set(name)
    rng = np.random.default_rng(0)
    xmin, ymin, xmax, ymax = scene.map.roi
    xy = np.c_[rng.uniform(xmin, xmax, 40), rng.uniform(ymin, ymax, 40)]
    t_now = np.array([3.0, 31.0, 47.5])  # three pedestrians, different signal phases
    ped = rng.integers(0, 3, 40)
    program = fs.batch(scene, t_now, torch.float64, "cpu")
    assert program.arrays  # array-generic: the rollout may run it on numpy
    X, R = program(torch.from_numpy(xy), torch.from_numpy(ped))
    Xn, Rn = program(xy, ped)  # numpy in, numpy out
    assert isinstance(Xn, np.ndarray)
    np.testing.assert_allclose(X.numpy(), fs(xy, t_now[ped], scene), atol=1e-12)
    np.testing.assert_allclose(Xn, X.numpy(), atol=1e-12)
    R_ref = fs.rotations(xy, scene)
    if R_ref is None:
        assert R is None and Rn is None
    else:
        np.testing.assert_allclose(R.numpy(), R_ref, atol=1e-12)
        np.testing.assert_allclose(Rn, R_ref, atol=1e-12)
