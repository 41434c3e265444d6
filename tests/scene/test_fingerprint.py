"""Scene fingerprints and their comparison (issue 12, item 3)."""

import io

import numpy as np
import pytest
import torch
from helpers import moved_scene

from bayes_casnsc.data.synthetic import build_scene
from bayes_casnsc.scene import Scene, SceneMap, SignalTimeline
from bayes_casnsc.scene.fingerprint import (
    FINGERPRINT_FORMAT,
    compare_fingerprints,
    scene_fingerprint,
)


def signals(ids=("P1", "P2")):
    return SignalTimeline({s: [(0.0, "red" if k else "green"), (30.0, "green" if k else "red")]
                           for k, s in enumerate(ids)})


moved = moved_scene


@pytest.fixture(scope="module")
def scene():
    return build_scene(signals=signals())


def test_fields_and_determinism(scene):
    fp = scene_fingerprint(scene)
    assert fp["format"] == FINGERPRINT_FORMAT and fp["scene_id"] == "synthetic"
    assert (fp["n_curbs"], fp["n_crosswalks"], fp["n_corners"]) == (12, 4, 4)
    assert fp["signal_ids"] == ["P1", "P2"]
    assert fp["crosswalk_signals"] == {"E": "P2", "N": "P1", "S": "P1", "W": "P2"}
    assert len(fp["geometry_sha256"]) == 64
    xy = np.concatenate([c.points for c in scene.map.curbs.values()]
                        + [cw.polygon for cw in scene.map.crosswalks.values()])
    b = fp["bounds"]
    assert b[0] <= xy[:, 0].min() and b[2] >= xy[:, 0].max()
    assert scene_fingerprint(build_scene(signals=signals())) == fp
    # the JSON round trip, the roi and the scene id leave it unchanged
    same = moved(scene, roi=[-100, -100, 100, 100])
    same = Scene(same.map, same.signals, "another recording")
    assert compare_fingerprints(fp, scene_fingerprint(same)) == []
    assert scene_fingerprint(same)["geometry_sha256"] == fp["geometry_sha256"]


def test_order_of_the_map_elements_does_not_matter(scene):
    m = scene.map
    rev = SceneMap(curbs=list(m.curbs.values())[::-1], corners=m.corner_list()[::-1],
                   crosswalks=list(m.crosswalks.values())[::-1], roi=m.roi,
                   orientation=m.orientation)
    assert (scene_fingerprint(Scene(rev, scene.signals))["geometry_sha256"]
            == scene_fingerprint(scene)["geometry_sha256"])


def test_a_moved_map_differs_in_words(scene):
    fp = scene_fingerprint(scene)
    diffs = compare_fingerprints(fp, scene_fingerprint(moved(scene, 812.0, -3.0)))
    assert len(diffs) == 2
    assert diffs[0].startswith(f"map geometry differs (sha256 {fp['geometry_sha256'][:8]}... "
                               "in the model, ")
    assert diffs[1].startswith("map bounds differ by up to 812.0 m: (")
    # float noise (1e-9 m) leaves the hash; a move by a millimetre or more changes it
    assert compare_fingerprints(fp, scene_fingerprint(moved(scene, 1e-9))) == []
    assert compare_fingerprints(fp, scene_fingerprint(moved(scene, 2e-3)))[0].startswith(
        "map geometry differs")


def test_fewer_elements_signals_and_association(scene):
    fp = scene_fingerprint(scene)
    m = scene.map
    cws = [cw for cw in m.crosswalks.values() if cw.id != "N"]
    corners = [{"id": c.id, "point": c.point, "curb_l": c.curb_l, "curb_r": c.curb_r,
                "zone": c.zone, "crosswalks": [x for x in c.crosswalks if x != "N"]}
               for c in m.corner_list()]
    fewer = Scene(SceneMap(list(m.curbs.values()), corners, cws, roi=m.roi), scene.signals)
    diffs = compare_fingerprints(fp, scene_fingerprint(fewer), names=("model", "data"))
    assert "the model's map has 4 crosswalks, the data's 3" in diffs
    d = m.to_dict()
    for c in d["crosswalks"]:
        c["signal"] = {"P1": "V1", "P2": "V2"}[c["signal"]] if c["id"] == "E" else None
    relabelled = Scene(SceneMap.from_dict(d), SignalTimeline({"V1": [(0.0, "red")],
                                                              "V2": [(0.0, "green")]}))
    diffs = compare_fingerprints(fp, scene_fingerprint(relabelled))
    assert diffs[0] == "signal ids differ: ['P1', 'P2'] only in the model, ['V1', 'V2'] only in the scene"
    assert diffs[1].startswith("crosswalk signals differ: 'E': 'P2' in the model, 'V2' in the "
                               "scene; 'N': 'P1' in the model, None in the scene")
    assert len(diffs) == 2  # the geometry is the same


def test_storable_in_a_model_file_and_bad_input(scene):
    fp = scene_fingerprint(scene)
    buf = io.BytesIO()
    torch.save({"scene_fingerprint": fp}, buf)
    buf.seek(0)
    back = torch.load(buf, weights_only=True)["scene_fingerprint"]
    assert back == fp and compare_fingerprints(back, fp) == []
    with pytest.raises(TypeError, match="needs a Scene"):
        scene_fingerprint(scene.map)
    with pytest.raises(ValueError, match="format"):
        compare_fingerprints({"format": "x"}, fp)
    with pytest.raises(TypeError, match="mapping"):
        compare_fingerprints(fp, [1, 2])
