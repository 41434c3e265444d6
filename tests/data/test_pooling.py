"""Several intersections as one scene: every sample keeps the features of its own scene,
the signals stay each part's, a model fitted on the pool predicts on each part as given,
and the sets that read the whole map are refused."""

import warnings

import numpy as np
import pytest
from helpers import moved_scene

from bayes_casnsc import CASNSC
from bayes_casnsc.data.pooling import as_parts, is_pooled, pool_scenes, pooled_parts
from bayes_casnsc.evaluation import cross_validate, leave_one_scene_out
from bayes_casnsc.exceptions import DataError, ParameterError, SceneMismatchWarning
from bayes_casnsc.features import get_feature_set
from bayes_casnsc.scene import Scene, SceneMap, SignalTimeline
from bayes_casnsc.scene.signals import SignalState

#: Light fits: these tests check plumbing, not accuracy.
LIGHT = dict(n_atoms=6, gp_iters=3, max_points_per_gp=30, dict_max_iter=20)


@pytest.fixture(scope="module")
def two_parts(small_dataset):
    """The synthetic intersection's tracks split in two, the second half on a copy of the
    scene moved 300 m (its tracks moved with it)."""
    ds = small_dataset
    a, b = ds.train[:40], ds.train[40:]
    moved = moved_scene(ds.scene, 300.0, 40.0)
    moved = Scene(moved.map, ds.scene.signals, scene_id="moved")
    b = [tr.replace(xy=tr.xy + [300.0, 40.0]) for tr in b]
    return (a, ds.scene), (b, moved)


def test_every_sample_keeps_the_features_of_its_own_scene(two_parts):
    (a, sa), (b, sb) = two_parts
    pooled = pool_scenes([(a, sa), (b, sb)])
    assert is_pooled(pooled.scene) and not is_pooled(sa)
    assert [p["name"] for p in pooled_parts(pooled.scene)] == [sa.scene_id or "scene0",
                                                                "moved"]
    assert len(pooled.tracks) == len(a) + len(b)
    fs = get_feature_set("casnsc3")
    # the first part keeps its coordinates and ids
    assert pooled.tracks[0].track_id == a[0].track_id
    np.testing.assert_array_equal(pooled.tracks[0].xy, a[0].xy)
    for tr, orig, scene in [(pooled.tracks[0], a[0], sa), (pooled.tracks[len(a)], b[0], sb)]:
        np.testing.assert_allclose(fs.fn(tr.xy, tr.t, pooled.scene),
                                   fs.fn(orig.xy, orig.t, scene), atol=1e-9)
        np.testing.assert_allclose(fs.rotations(tr.xy, pooled.scene),
                                   fs.rotations(orig.xy, scene), atol=1e-12)
    # the second part is moved beyond the first and renamed
    assert pooled.tracks[len(a)].track_id == f"moved/{b[0].track_id}"
    assert pooled.offsets[1, 0] > sa.map.roi[2] - sa.map.roi[0]
    assert all(cid.startswith("moved/") for cid in list(pooled.scene.map.corners)[4:])


def test_a_part_whose_signals_end_first_turns_unknown_there():
    smap = SceneMap(curbs=[], roi=(0, 0, 10, 10))
    s1 = Scene(smap, SignalTimeline({"p": [(0.0, "green"), (5.0, "red")]}, t_end=10.0))
    s2 = Scene(smap, SignalTimeline({"p": [(0.0, "red")]}, t_end=100.0))
    from bayes_casnsc.data.pooling import _pooled_signals

    sig = _pooled_signals([s1.signals, s2.signals], ["", "b/"])
    assert sig.t_end == 100.0 and sorted(sig.signal_ids) == ["b/p", "p"]
    st = sig.state("p", np.array([1.0, 6.0, 50.0]))
    assert list(st) == [SignalState.GREEN, SignalState.RED, SignalState.UNKNOWN]
    assert list(sig.state("b/p", np.array([50.0]))) == [SignalState.RED]


def test_bad_parts_are_refused_clearly(small_dataset):
    ds = small_dataset
    with pytest.raises(DataError, match="at least one"):
        pool_scenes([])
    with pytest.raises(DataError, match="not a \\(tracks, Scene\\) pair"):
        pool_scenes([(ds.train, ds.scene), ds.train])
    bare = Scene(SceneMap(roi=(0, 0, 10, 10)))
    with pytest.raises(DataError, match="no corners"):
        pool_scenes([(ds.train, ds.scene), (ds.train[:3], bare)])
    assert as_parts(ds.train) is None and as_parts([(ds.train, ds.scene)]) is not None


def test_a_pooled_model_predicts_on_each_part_as_given(two_parts):
    (a, sa), (b, sb) = two_parts
    m = CASNSC(feature_set="casnsc3", frame="corner", **LIGHT).fit([(a, sa), (b, sb)])
    assert [p["name"] for p in m.provenance_["parts"]] == [p["name"] for p in
                                                           pooled_parts(pool_scenes(
                                                               [(a, sa), (b, sb)]).scene)]
    tr = a[0]
    obs = tr.replace(t=tr.t[:26], xy=tr.xy[:26], labels=None)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneMismatchWarning)
        pa = m.predict(obs, sa, float(obs.t[-1]))
        ob = obs.replace(xy=obs.xy + [300.0, 40.0])
        pb = m.predict(ob, sb, float(ob.t[-1]))
    # the same walk at the same place of the two copies: the same weights, moved paths
    np.testing.assert_allclose(pa.weights, pb.weights, atol=1e-6)
    np.testing.assert_allclose(pa.paths + np.array([300.0, 40.0]), pb.paths, atol=1e-6)
    # on another scene it still warns
    with pytest.warns(SceneMismatchWarning):
        m.predict(obs, moved_scene(sa, 0.0, 7.0), float(obs.t[-1]))


def test_pooled_fits_refuse_sets_that_read_the_whole_map(two_parts):
    with pytest.raises(ParameterError, match="casnsc2"):
        CASNSC(feature_set="casnsc2", **LIGHT).fit(list(two_parts))
    with pytest.raises(ParameterError, match="pairs alone"):
        CASNSC(feature_set="casnsc3", **LIGHT).fit(list(two_parts), two_parts[0][1])


def test_extra_training_intersections_keep_the_folds_and_cases(two_parts):
    from bayes_casnsc import ConstantVelocity

    (a, sa), (b, sb) = two_parts
    seen = []
    rows = {"CVM": ConstantVelocity,
            "CASNSC-3": lambda: CASNSC(feature_set="casnsc3", frame="corner", **LIGHT)}
    res = cross_validate(rows, a, sa, protocol="decision", folds=2, seed=0,
                         extra_train=[(b, sb)],
                         on_fit=lambda f, name, model, train: seen.append(len(train)))
    alone = cross_validate({"CVM": ConstantVelocity}, a, sa, protocol="decision", folds=2,
                           seed=0)
    assert res.n_cases == alone.n_cases
    # every training fold holds its own tracks and all of the other intersection's
    assert seen and all(n > len(b) for n in seen)
    out = leave_one_scene_out({"CVM": ConstantVelocity}, [(a, sa), (b, sb)], ["A", "B"],
                              protocol="decision")
    assert [r.dataset for r in out] == ["B -> A", "A -> B"]
