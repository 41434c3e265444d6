"""Several intersections as one scene: the disjoint union that a pooled fit trains on.

A model learns from one :class:`~bayes_casnsc.scene.Scene`. To train on the tracks of several
intersections, :func:`pool_scenes` lays their scenes side by side in one world frame: the
first keeps its coordinates and ids, each further one is translated along ``x`` beyond the
previous one by a gap at least as large as the largest scene's extent, and its curbs,
crosswalks, corners and signals are renamed ``"<part>/<id>"`` (``part`` is its scene id, or
its position when the ids repeat). Every sample's nearest corner is then a corner of its own
intersection (checked), so every feature that reads only the nearest corner (its curbs, its
crosswalks' signals, :attr:`~bayes_casnsc.features.FeatureSet.poolable`) takes the value it
has in its own scene, and with the corner-frame dictionary
(:mod:`~bayes_casnsc.dictionary.frames`) the atoms and transition counts are shared.

A model fitted on a pooled scene predicts on any of its parts as given (the first part's
coordinates are the pooled ones; the others' features do not depend on the translation), and
its provenance names the parts (:func:`~bayes_casnsc.casnsc.provenance.check_scene`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import DataError, ParameterError
from ..scene.fingerprint import scene_fingerprint
from ..scene.map import Corner, Crosswalk, Curb, SceneMap
from ..scene.scene import Scene
from ..scene.signals import SignalState, SignalTimeline
from .tracks import TrackSet, as_trackset

__all__ = ["PooledScenes", "pool_scenes", "as_parts", "training_data", "is_pooled", "pooled_parts", "POOLED_INFO_KEY"]

#: The key of a pooled scene's ``info`` that lists its parts.
POOLED_INFO_KEY = "pooled"


@dataclass(frozen=True, eq=False)
class PooledScenes:
    """What :func:`pool_scenes` returns.

    Attributes
    ----------
    tracks : TrackSet, every part's tracks in the pooled frame (the first part's as given;
        the others translated, their ids ``"<part>/<id>"``)
    scene : Scene, the disjoint union; ``scene.info["pooled"]`` lists the parts
    offsets : (P, 2) array, the translation of each part
    parts : tuple of str, the parts' names (their scene ids, or ``"scene<i>"``)
    """

    tracks: TrackSet
    scene: Scene
    offsets: np.ndarray
    parts: tuple[str, ...]


def is_pooled(scene: Scene | None) -> bool:
    """Whether ``scene`` is a union of several scenes made by :func:`pool_scenes`."""
    return scene is not None and len(scene.info.get(POOLED_INFO_KEY, ())) > 1


def pooled_parts(scene: Scene | None) -> list[dict]:
    """The parts of a pooled scene (``{"name", "scene_id", "offset", "n_tracks",
    "fingerprint"}``: the part's scene as given, :func:`~bayes_casnsc.scene.fingerprint.scene_fingerprint`),
    or []."""
    return [] if scene is None else list(scene.info.get(POOLED_INFO_KEY, ()))


def _extent(tracks: TrackSet, scene: Scene) -> np.ndarray:
    """``[xmin, ymin, xmax, ymax]`` of the scene's roi and its tracks' samples."""
    roi = np.asarray(scene.map.roi, dtype=np.float64)
    if len(tracks):
        xy = np.concatenate([tr.xy for tr in tracks])
        lo, hi = np.minimum(roi[:2], xy.min(0)), np.maximum(roi[2:], xy.max(0))
        return np.r_[lo, hi]
    return roi


def _moved_map(smap: SceneMap, off: np.ndarray, pre: str) -> tuple[list, list, list]:
    curbs = [Curb(pre + c.id, c.points + off) for c in smap.curbs.values()]
    crosswalks = [Crosswalk(pre + cw.id, cw.polygon + off,
                            None if cw.signal_id is None else pre + cw.signal_id)
                  for cw in smap.crosswalks.values()]
    corners = [Corner(id=pre + c.id, point=c.point + off, curb_l=pre + c.curb_l,
                      curb_r=pre + c.curb_r, e_l=c.e_l, e_r=c.e_r,
                      zone=None if c.zone is None else c.zone + off,
                      crosswalks=tuple(pre + cw for cw in c.crosswalks))
               for c in smap.corner_list()]
    return curbs, crosswalks, corners


def _pooled_signals(timelines: Sequence[SignalTimeline], prefixes: Sequence[str]
                    ) -> SignalTimeline:
    """The timelines' signals under prefixed ids; a part whose span ends before the pooled
    one's turns ``UNKNOWN`` at its own end, as its timeline would answer."""
    t_end = max(tl.t_end for tl in timelines)
    changes = {}
    for tl, pre in zip(timelines, prefixes):
        for sid in tl.signal_ids:
            rows = list(zip(tl.change_times(sid).tolist(), tl.change_states(sid).tolist()))
            if tl.t_end < t_end and tl.t_end > rows[-1][0]:
                rows.append((float(tl.t_end), int(SignalState.UNKNOWN)))
            changes[pre + sid] = rows
    return SignalTimeline(changes, t_end=t_end)


def as_parts(data: Any) -> list[tuple[Any, Scene]] | None:
    """``data`` as a list of ``(tracks, Scene)`` pairs when it is one (a list or tuple whose
    every item is a pair with a Scene second), else None."""
    if not isinstance(data, (list, tuple)) or not data:
        return None
    if all(isinstance(p, (tuple, list)) and len(p) == 2 and isinstance(p[1], Scene)
           for p in data):
        return [tuple(p) for p in data]
    return None


def training_data(tracks: Any, scene: Scene | None) -> tuple[Any, Scene | None]:
    """``(tracks, scene)`` as given, or, when ``tracks`` is a list of ``(tracks, scene)``
    pairs (and ``scene`` None), their :func:`pool_scenes` tracks and scene."""
    parts = as_parts(tracks)
    if parts is None:
        return tracks, scene
    if scene is not None:
        raise ParameterError("got (tracks, scene) pairs and a scene as well: pass the pairs "
                             "alone, with no scene")
    pooled = pool_scenes(parts)
    return pooled.tracks, pooled.scene


def pool_scenes(parts: Sequence[tuple[Any, Scene]]) -> PooledScenes:
    """Lay the scenes of several intersections side by side in one scene.

    Parameters
    ----------
    parts : sequence of ``(tracks, scene)``: each part's tracks (a TrackSet or list of
        Track, in its scene's world frame) and its Scene (with corners)

    Returns
    -------
    PooledScenes

    Raises
    ------
    DataError
        Without parts, for a part without a Scene or corners, or when a sample's nearest
        corner would be another intersection's (a track far outside its own scene).
    """
    parts = list(parts)
    if not parts:
        raise DataError("pool_scenes needs at least one (tracks, scene) pair")
    for i, part in enumerate(parts):
        if not (isinstance(part, (tuple, list)) and len(part) == 2
                and isinstance(part[1], Scene)):
            raise DataError(f"part {i} of the pooled data is not a (tracks, Scene) pair "
                            f"(got {type(part).__name__}); pass [(tracks, scene), ...]")
        if not part[1].map.corners:
            raise DataError(f"part {i} (scene {part[1].scene_id!r}) has no corners: pooling "
                            "reads each sample's nearest corner")
    tracks = [as_trackset(t) for t, _ in parts]
    scenes = [s for _, s in parts]
    ids = [s.scene_id or f"scene{i}" for i, s in enumerate(scenes)]
    names = ids if len(set(ids)) == len(ids) else [f"scene{i}" for i in range(len(ids))]
    prefixes = [""] + [n + "/" for n in names[1:]]
    ext = [_extent(t, s) for t, s in zip(tracks, scenes)]
    gap = max(float(np.hypot(e[2] - e[0], e[3] - e[1])) for e in ext)
    offsets = [np.zeros(2)]
    right = ext[0][2]
    for e in ext[1:]:
        off = np.array([right + gap - e[0], ext[0][1] - e[1]])
        offsets.append(off)
        right = e[2] + off[0]
    curbs, crosswalks, corners, pooled_tracks, first = [], [], [], [], []
    for trs, sc, off, pre in zip(tracks, scenes, offsets, prefixes):
        cu, cw, co = _moved_map(sc.map, off, pre)
        first.append(len(corners))
        curbs += cu
        crosswalks += cw
        corners += co
        pooled_tracks += [tr.replace(track_id=f"{pre}{tr.track_id}" if pre else tr.track_id,
                                     xy=tr.xy + off) for tr in trs]
    lo = np.min([e[:2] + o for e, o in zip(ext, offsets)], axis=0)
    hi = np.max([e[2:] + o for e, o in zip(ext, offsets)], axis=0)
    smap = SceneMap(curbs=curbs, corners=corners, crosswalks=crosswalks,
                    roi=(*lo, *hi), orientation=scenes[0].map.orientation,
                    scene_id="+".join(names))
    info = {POOLED_INFO_KEY: [
        {"name": n, "scene_id": s.scene_id, "offset": [float(v) for v in o],
         "n_tracks": len(t), "fingerprint": scene_fingerprint(s)}
        for n, s, o, t in zip(names, scenes, offsets, tracks)]}
    scene = Scene(smap, _pooled_signals([s.signals for s in scenes], prefixes),
                  scene_id="+".join(names), info=info)
    bounds = first + [len(corners)]
    start = 0
    for p, trs in enumerate(tracks):
        sub = pooled_tracks[start:start + len(trs)]
        start += len(trs)
        if not sub:
            continue
        ci = smap.nearest_corner(np.concatenate([tr.xy for tr in sub]))
        if ci.min() < bounds[p] or ci.max() >= bounds[p + 1]:
            raise DataError(f"part {names[p]!r}: some samples lie nearer another "
                            "intersection's corners than their own once pooled; are its "
                            "tracks in its scene's coordinates?")
    return PooledScenes(TrackSet(pooled_tracks), scene, np.stack(offsets), tuple(names))
