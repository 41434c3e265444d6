"""Scene fingerprints: what identifies the intersection a model was fitted on.

:func:`scene_fingerprint` summarises a :class:`~bayes_casnsc.scene.scene.Scene` as a small
dict of plain values (strings, numbers, lists; storable in a model file read with
``torch.load(weights_only=True)`` and in JSON), and :func:`compare_fingerprints` lists, in
words, how two fingerprints differ: the basis of a warning when a model predicts on another
scene than its own.

Fields
------
``format``            ``"bayes_casnsc.scene_fingerprint/1"``
``scene_id``          the scene's id (information only: recordings of one intersection differ)
``bounds``            ``[xmin, ymin, xmax, ymax]`` of the map's geometry (curbs, crosswalk
                      polygons, corner points and zones), metres
``roi``               the map's region of interest (information only: SinD widens it to
                      cover each recording's tracks)
``geometry_sha256``   sha256 of the canonical geometry text (below)
``n_curbs``, ``n_crosswalks``, ``n_corners``
``signal_ids``        the signal timeline's ids, sorted
``crosswalk_signals`` ``{crosswalk id: signal id or None}``, the association

The canonical geometry text is, for the curbs, crosswalks and corners each sorted by id, the
ids and every coordinate written with :data:`DECIMALS` decimals (millimetres: no map is
drawn more finely, and the rounding absorbs float noise such as a JSON round trip or an
import's arithmetic), the corners' curb and crosswalk references and the curb orientation in
degrees (6 decimals). It leaves out the roi, the scene id and the signals, so the same map
gives the same hash whatever recording it is loaded with; a map moved by a millimetre or
more, or with a curb, crosswalk or corner changed, added or removed, gets another (a move
below a millimetre changes it only where a coordinate crosses a rounding boundary).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

import numpy as np

from .scene import Scene

__all__ = ["FINGERPRINT_FORMAT", "DECIMALS", "BOUNDS_TOLERANCE_M", "scene_fingerprint",
           "compare_fingerprints", "geometry_text"]

FINGERPRINT_FORMAT = "bayes_casnsc.scene_fingerprint/1"

#: Decimals of the coordinates in the canonical geometry text (metres: millimetres).
DECIMALS = 3

#: Map bounds closer than this (metres, on every side) are reported as equal.
BOUNDS_TOLERANCE_M = 0.01


def _num(v: float, decimals: int = DECIMALS) -> str:
    r = round(float(v), decimals) + 0.0  # -0.0 -> 0.0
    return f"{r:.{decimals}f}"


def _pts(arr) -> list[list[str]]:
    return [[_num(x), _num(y)] for x, y in np.asarray(arr, dtype=np.float64).reshape(-1, 2)]


def geometry_text(scene_map) -> str:
    """The canonical text of a map's geometry that :func:`scene_fingerprint` hashes (see the
    module docstring): compact JSON, keys and items sorted."""
    doc = {
        "curbs": [[c.id, _pts(c.points)] for c in sorted(scene_map.curbs.values(),
                                                        key=lambda c: c.id)],
        "crosswalks": [[cw.id, _pts(cw.polygon)] for cw in sorted(scene_map.crosswalks.values(),
                                                                  key=lambda c: c.id)],
        "corners": [[c.id, _pts(c.point), c.curb_l, c.curb_r,
                     None if c.zone is None else _pts(c.zone), list(c.crosswalks)]
                    for c in sorted(scene_map.corners.values(), key=lambda c: c.id)],
        "orientation_deg": _num(np.degrees(scene_map.orientation), 6),
    }
    return json.dumps(doc, sort_keys=True, separators=(",", ":"))


def _geometry_bounds(scene_map) -> list[float]:
    parts = [c.points for c in scene_map.curbs.values()]
    parts += [cw.polygon for cw in scene_map.crosswalks.values()]
    for c in scene_map.corners.values():
        parts.append(c.point[None])
        if c.zone is not None:
            parts.append(c.zone)
    if not parts:  # a map of an roi only
        return [float(v) for v in scene_map.roi]
    xy = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in parts])
    return [float(v) for v in (*xy.min(axis=0), *xy.max(axis=0))]


def scene_fingerprint(scene: Scene) -> dict[str, Any]:
    """The fingerprint of ``scene``: a dict of plain values (fields in the module docstring).

    Raises
    ------
    TypeError
        When ``scene`` is not a Scene.
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene_fingerprint needs a Scene, got {type(scene).__name__}")
    m = scene.map
    return {
        "format": FINGERPRINT_FORMAT,
        "scene_id": str(scene.scene_id),
        "bounds": _geometry_bounds(m),
        "roi": [float(v) for v in m.roi],
        "geometry_sha256": hashlib.sha256(geometry_text(m).encode("utf-8")).hexdigest(),
        "n_curbs": len(m.curbs),
        "n_crosswalks": len(m.crosswalks),
        "n_corners": len(m.corners),
        "signal_ids": sorted(str(s) for s in scene.signals.signal_ids),
        "crosswalk_signals": {cid: cw.signal_id for cid, cw in sorted(m.crosswalks.items())},
    }


def _check(fp: Any, name: str) -> Mapping[str, Any]:
    if not isinstance(fp, Mapping):
        raise TypeError(f"{name} fingerprint must be a mapping, got {type(fp).__name__}")
    if fp.get("format") != FINGERPRINT_FORMAT:
        raise ValueError(f"{name} fingerprint has format {fp.get('format')!r}, expected "
                         f"{FINGERPRINT_FORMAT!r}")
    return fp


def _fmt_bounds(b) -> str:
    return "(" + ", ".join(f"{float(v):.2f}" for v in b) + ")"


def compare_fingerprints(expected: Mapping[str, Any], actual: Mapping[str, Any],
                         names: tuple[str, str] = ("model", "scene")) -> list[str]:
    """How two scene fingerprints differ, as sentences (empty when they match).

    Compares the geometry hash (with the counts of curbs, crosswalks and corners and the
    map bounds, to say how the geometry differs), the signal ids and the crosswalk-signal
    association; ``scene_id`` and ``roi`` are not compared (see the module docstring).

    Parameters
    ----------
    expected, actual : fingerprints from :func:`scene_fingerprint` (``expected`` e.g. the
        one stored with a model, ``actual`` the scene predicted on)
    names : how the two are called in the sentences

    Returns
    -------
    list of str, e.g. ``["map geometry differs (sha256 1a2b3c4d... in the model, 5e6f7a8b...
    in the scene)", "map bounds differ by up to 812.0 m: ..."]``

    Raises
    ------
    TypeError or ValueError
        When either is not a fingerprint of this format.
    """
    a = _check(expected, names[0])
    b = _check(actual, names[1])
    na, nb = names
    out: list[str] = []
    if a["geometry_sha256"] != b["geometry_sha256"]:
        out.append(f"map geometry differs (sha256 {a['geometry_sha256'][:8]}... in the {na}, "
                   f"{b['geometry_sha256'][:8]}... in the {nb})")
        for key, what in (("n_curbs", "curbs"), ("n_crosswalks", "crosswalks"),
                          ("n_corners", "corners")):
            if a[key] != b[key]:
                out.append(f"the {na}'s map has {a[key]} {what}, the {nb}'s {b[key]}")
    ba, bb = np.asarray(a["bounds"], dtype=float), np.asarray(b["bounds"], dtype=float)
    dev = float(np.max(np.abs(ba - bb)))
    if dev > BOUNDS_TOLERANCE_M:
        out.append(f"map bounds differ by up to {dev:.1f} m: {_fmt_bounds(ba)} in the {na}, "
                   f"{_fmt_bounds(bb)} in the {nb}")
    sa, sb = set(a["signal_ids"]), set(b["signal_ids"])
    if sa != sb:
        parts = []
        if sa - sb:
            parts.append(f"{sorted(sa - sb)} only in the {na}")
        if sb - sa:
            parts.append(f"{sorted(sb - sa)} only in the {nb}")
        out.append("signal ids differ: " + ", ".join(parts))
    ca, cb = dict(a["crosswalk_signals"]), dict(b["crosswalk_signals"])
    changed = [f"{cid!r}: {ca[cid]!r} in the {na}, {cb[cid]!r} in the {nb}"
               for cid in sorted(set(ca) & set(cb)) if ca[cid] != cb[cid]]
    if changed:
        out.append("crosswalk signals differ: " + "; ".join(changed))
    return out
