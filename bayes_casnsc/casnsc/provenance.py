"""Where a fitted model comes from: its scene's fingerprint, feature set, package version and
the extent of its training data, stored in the model file and checked when it predicts.

A model's patterns, transitions and behaviours describe the scene it was fitted on. On a
scene whose map or signals differ (:func:`~bayes_casnsc.scene.fingerprint.compare_fingerprints`),
:func:`check_scene` warns with :class:`~bayes_casnsc.exceptions.SceneMismatchWarning` and
the differences, once per scene object: predicting there is a transfer, which the
``transfer`` command measures, not the model's home ground. Single observations far from the
training data are flagged in the predictions themselves (:mod:`.novelty`).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ..data.pooling import pooled_parts
from ..data.tracks import TrackSet
from ..exceptions import SceneMismatchWarning
from ..scene.fingerprint import compare_fingerprints, scene_fingerprint
from ..scene.scene import Scene

__all__ = ["model_provenance", "check_scene"]


def model_provenance(model, tracks: TrackSet, scene: Scene | None) -> dict[str, Any]:
    """Plain values (a model file stores them): ``scene`` (its fingerprint, or None),
    ``feature_set``, ``version`` (of bayes_casnsc), ``extent`` (``[xmin, ymin, xmax, ymax]``
    of the training samples, metres), ``n_tracks`` and ``parts`` (the intersections of a
    pooled scene, :func:`~bayes_casnsc.data.pooling.pooled_parts`; [] otherwise)."""
    from ..version import __version__

    xy = np.concatenate([tr.xy for tr in tracks]) if len(tracks) else np.zeros((0, 2))
    extent = ([float(v) for v in (*xy.min(0), *xy.max(0))] if len(xy) else [])
    return {"scene": None if scene is None else scene_fingerprint(scene),
            "feature_set": str(model.feature_set), "version": __version__,
            "extent": extent, "n_tracks": len(tracks), "parts": pooled_parts(scene)}


def check_scene(provenance: dict, cache: dict, scene: Scene | None) -> list[str]:
    """Warn (:class:`~bayes_casnsc.exceptions.SceneMismatchWarning`) when ``scene`` is not
    the scene of a model's ``provenance`` (:func:`model_provenance`); returns the
    differences (empty when it is, when it is one of the intersections of the pooled scene
    the model was fitted on, when either has no scene, or for model files without a
    fingerprint). Checked once per scene object: the result is kept in ``cache`` (the
    state's :class:`~.state.StateCache`)."""
    stored = (provenance or {}).get("scene")
    if scene is None or stored is None:
        return []
    hit = cache.get(id(scene))
    if hit is not None and hit[0] is scene:
        return hit[1]
    actual = scene_fingerprint(scene)
    diffs = compare_fingerprints(stored, actual)
    # a model fitted on a pooled scene is at home on each of its parts as given
    parts = [p["fingerprint"] for p in (provenance or {}).get("parts", ())
             if p.get("fingerprint")]
    if diffs and any(not compare_fingerprints(fp, actual) for fp in parts):
        diffs = []
    cache[id(scene)] = (scene, diffs)
    if diffs:
        warnings.warn(f"this model was fitted on scene {stored.get('scene_id')!r} and predicts "
                      f"on {scene.scene_id!r}, which differs: {'; '.join(diffs)}. Its "
                      "patterns and transitions describe the training scene (a transfer: "
                      "see `bayes-casnsc transfer`)", SceneMismatchWarning, stacklevel=4)
    return diffs
