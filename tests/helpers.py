"""Small helpers shared by the tests."""


def decision_windows(ds, n):
    """The first ``n`` decision windows of ``ds.test`` (tracks without one are passed over)."""
    out = []
    for tr in ds.test:
        try:
            out.append(tr.window(tr.info["decision_time"]))
        except ValueError:
            continue
        if len(out) == n:
            break
    return out


def moved_scene(scene, dx=0.0, dy=0.0, **overrides):
    """``scene`` through its JSON document, the geometry shifted by ``(dx, dy)`` and the
    map's keys in ``overrides`` replaced."""
    import numpy as np

    from bayes_casnsc.scene import Scene, SceneMap

    d = scene.map.to_dict()
    sh = np.array([dx, dy])
    for c in d["curbs"]:
        c["points"] = (np.asarray(c["points"]) + sh).tolist()
    for c in d["crosswalks"]:
        c["polygon"] = (np.asarray(c["polygon"]) + sh).tolist()
    for c in d["corners"]:
        c["point"] = (np.asarray(c["point"]) + sh).tolist()
        if c.get("zone") is not None:
            c["zone"] = (np.asarray(c["zone"]) + sh).tolist()
    d.update(overrides)
    return Scene(SceneMap.from_dict(d), scene.signals, scene.scene_id)
