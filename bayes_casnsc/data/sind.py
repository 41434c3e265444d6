"""SinD recordings: pedestrian tracks, traffic lights and the city's lanelet2 map.

SinD (Xu et al., "SIND: A Drone Dataset at Signalized Intersection in China", ITSC 2022)
records each intersection in folders such as ``Chongqing/6_22_NR_1/`` with the city's
lanelet2 map (``*.osm``) in the parent folder. :func:`load_recording` reads one folder into a
:class:`SindRecording`: pedestrian :class:`~bayes_casnsc.data.tracks.TrackSet`, and a
:class:`~bayes_casnsc.scene.scene.Scene` with the map (:mod:`bayes_casnsc.scene.lanelet`) and
the :class:`~bayes_casnsc.scene.signals.SignalTimeline` of the lights.

Tracks (``Ped_smoothed_tracks.csv``)
------------------------------------
Columns ``track_id, frame_id, timestamp_ms, agent_type, x, y`` (others ignored); only rows with
``agent_type == "pedestrian"`` are kept. ``t = timestamp_ms / 1000`` seconds (SinD's 10 Hz is
29.97 / 3 fps, so ``dt = 0.1001 s``; the predictor resamples to its own ``dt``), ``x, y``
metres in the map frame.

* Exact repeated rows (same track, frame and values) are dropped; two different rows for one
  frame of one track are an error.
* Gaps (missing ``frame_id`` values): a gap of at most ``max_gap_frames`` missing frames
  (default 5, 0.5 s) is filled by linear interpolation of ``t``, ``x``, ``y``; at a longer
  gap the track is split into ``<id>_a``, ``<id>_b``, ... (pieces with fewer than
  ``min_samples`` samples are dropped). The two sample recordings have no gaps and no
  repeated rows: 40 (Chongqing) and 49 (Changchun) tracks, as in the raw files.

Traffic lights (``TrafficLight_*.csv`` or ``Traffic_Lights.csv``)
----------------------------------------------------------------
One row per change: ``RawFrameID, timestamp(ms)``, then one column per light with ``0`` red,
``1`` green, ``3`` yellow (any other value is an error naming the file, column and value).
Rows may repeat (exact repeats are dropped) and timestamps may be negative (the state before
the first frame). Signal ids: ``Vehicle Traffic light k`` -> ``Vk``, ``Pedestrian Traffic
light k`` -> ``Pk``, other columns keep their (stripped) header. Before a light's first row
and after the last track sample its state is ``UNKNOWN`` (Changchun's first row is at 27.9 s).

Signal association
------------------
Which light governs which crosswalk is metadata, kept in the package as
``bayes_casnsc/data/sind_meta/<recording folder>.json``::

    {"recording": str, "map": str, "association": {crosswalk_id: signal_id},
     "method": str, "evidence": {...}, "crosswalk_arms": {crosswalk_id: "N"|"E"|"S"|"W"}}

:func:`load_recording` uses that file by default (``association_source = "file:<path>"``); a
user ``association=`` (a mapping: ``"user"``; or the path of such a JSON file or of a plain
``{crosswalk_id: signal_id}`` JSON object: ``"file:<path>"``) overrides it; a recording without
a file gets the association inferred by :func:`infer_signal_association` (``"inferred"``,
with a warning).

Map checks
----------
:func:`load_recording` refuses a map that is not the recording's own, with
:class:`~bayes_casnsc.exceptions.DataError`: first when fewer than ``min_inside_fraction``
(90 %) of the samples lie in the curbs' bounding box grown by 5 m (a wrong projection
origin), then when fewer than :data:`MIN_MAP_FIT` of them lie within
:data:`MAP_FIT_DISTANCE_M` of the map's crosswalks and corner zones (:func:`map_fit`; another
intersection's map in a similar frame), and when the packaged association names crosswalks
that the map lacks.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import warnings
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import BayesCasnscError, DataError, DataWarning
from ..scene.map import SceneMap
from ..scene.scene import Scene
from ..scene.signals import SignalState, SignalTimeline
from .tracks import Track, TrackSet, as_trackset, piece_ids

__all__ = [
    "SindRecording", "load_recording", "read_pedestrian_tracks", "read_traffic_lights",
    "find_traffic_light_file", "find_map_file", "infer_signal_association",
    "crosswalk_entries", "stored_association_path", "read_association",
    "association_document", "map_fit", "TRACKS_FILE", "MAP_FIT_DISTANCE_M", "MIN_MAP_FIT",
]

TRACKS_FILE = "Ped_smoothed_tracks.csv"
_TRACK_COLUMNS = ("track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y")
_LIGHT_CODES = {0: SignalState.RED, 1: SignalState.GREEN, 3: SignalState.YELLOW}
_LIGHT_NAME = re.compile(r"^\s*(vehicle|pedestrian)\s*traffic\s*light\s*(\d+)\s*$", re.I)

#: A pedestrian sample fits the map when it lies within this many metres of the map's
#: walkable geometry (its crosswalk polygons and corner zones): :func:`map_fit`.
MAP_FIT_DISTANCE_M = 3.0

#: Least share of a recording's pedestrian samples that must fit its map
#: (:data:`MAP_FIT_DISTANCE_M`). Measured on the two SinD sample recordings: 67.5 %
#: (Chongqing, whose exclusive pedestrian phase has diagonal crossings through the middle of
#: the intersection) and 97.8 % (Changchun) on their own maps; 29.4 % (Chongqing's tracks) and
#: 33.5 % (Changchun's) on each other's map, although both pass the bounding-box check. One
#: half lies midway, 17 points from either side.
MIN_MAP_FIT = 0.5

_WRONG_MAP = "this map does not look like the map of this recording"


@dataclass(frozen=True, eq=False)
class SindRecording:
    """One SinD recording.

    Attributes
    ----------
    tracks : TrackSet
        Pedestrian tracks, ``t`` seconds (``timestamp_ms / 1000``), ``xy`` metres.
    scene : Scene
        The map (with each crosswalk's signal id from ``association``) and the lights.
    name : str
        The recording folder's name (also the scene id and the tracks' ``scene_id``).
    association : dict
        ``{crosswalk_id: signal_id}``.
    association_source : str
        ``"file:<path>"``, ``"user"`` or ``"inferred"``.
    info : dict
        Counts and provenance: files read, raw and kept track counts, splits, interpolated
        samples, dropped repeated rows, signal columns and change counts, the map import's
        info, the fraction of samples inside the map, the association evidence (when inferred).
    """

    tracks: TrackSet
    scene: Scene
    name: str
    association: dict = field(default_factory=dict)
    association_source: str = "inferred"
    info: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------- tracks
def _float(value: str, path: Path, line: int, column: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{path}:{line}: column {column!r} has non-numeric value {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{path}:{line}: column {column!r} has non-finite value {value!r}")
    return v


def read_pedestrian_tracks(path: str | os.PathLike, scene_id: str = "", max_gap_frames: int = 5,
                           min_samples: int = 2) -> tuple[TrackSet, dict]:
    """Read a SinD ``Ped_smoothed_tracks.csv`` (see the module docstring for the rules).

    Parameters
    ----------
    path : the CSV file
    scene_id : stored in every track
    max_gap_frames : longest run of missing frames that is interpolated; longer gaps split
    min_samples : pieces shorter than this are dropped

    Returns
    -------
    tracks : TrackSet, ``t`` in seconds, ``xy`` in metres; track ``info`` has ``raw_id`` and
        ``frames : (T,)`` (interpolated frames included)
    info : dict of counts (``n_raw_tracks``, ``n_tracks``, ``n_split_tracks``,
        ``n_interpolated_samples``, ``n_duplicate_rows``, ``n_dropped_pieces``,
        ``n_other_agent_rows``, ``agent_types``)

    Raises
    ------
    FileNotFoundError
        When the file is missing.
    ValueError
        On missing columns, non-numeric values, conflicting rows for one frame, timestamps
        that do not increase with the frame, or a file without pedestrians.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"SinD pedestrian track file not found: {path}")
    if isinstance(max_gap_frames, bool) or not isinstance(max_gap_frames, int) or max_gap_frames < 0:
        raise ValueError(f"max_gap_frames must be an integer >= 0, got {max_gap_frames!r}")
    rows: dict[str, dict[int, tuple[float, float, float]]] = defaultdict(dict)
    agent_types: dict[str, int] = defaultdict(int)
    n_dup = 0
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        cols = [c.strip() for c in (reader.fieldnames or [])]
        missing = [c for c in _TRACK_COLUMNS if c not in cols]
        if missing:
            raise ValueError(f"{path}: missing column(s) {missing}; found {cols}")
        reader.fieldnames = cols
        for line, row in enumerate(reader, start=2):
            kind = (row["agent_type"] or "").strip()
            agent_types[kind] += 1
            if kind.lower() != "pedestrian":
                continue
            tid = row["track_id"].strip()
            f = _float(row["frame_id"], path, line, "frame_id")
            if f != int(f):
                raise ValueError(f"{path}:{line}: frame_id must be an integer, got {row['frame_id']!r}")
            f = int(f)
            val = (_float(row["timestamp_ms"], path, line, "timestamp_ms") / 1000.0,
                   _float(row["x"], path, line, "x"), _float(row["y"], path, line, "y"))
            prev = rows[tid].get(f)
            if prev is not None:
                if prev == val:
                    n_dup += 1
                    continue
                raise ValueError(
                    f"{path}:{line}: track {tid!r} has two different rows for frame {f}: "
                    f"(t, x, y) = {prev} and {val}"
                )
            rows[tid][f] = val
    if not rows:
        raise ValueError(
            f"{path}: no pedestrian rows (agent_type values found: {dict(agent_types) or 'none'})")
    tracks, n_split, n_interp, n_dropped = [], 0, 0, 0
    for tid in sorted(rows, key=_natural_key):
        frames = np.array(sorted(rows[tid]), dtype=np.int64)
        vals = np.array([rows[tid][f] for f in frames])  # (T, 3): t, x, y
        if np.any(np.diff(vals[:, 0]) <= 0):
            k = int(np.flatnonzero(np.diff(vals[:, 0]) <= 0)[0])
            raise ValueError(
                f"{path}: track {tid!r}: timestamp_ms does not increase with frame_id "
                f"(frame {frames[k]} at {vals[k, 0] * 1000:.1f} ms, frame {frames[k + 1]} at "
                f"{vals[k + 1, 0] * 1000:.1f} ms)"
            )
        gaps = np.diff(frames) - 1
        cuts = np.flatnonzero(gaps > max_gap_frames) + 1
        pieces = np.split(np.arange(len(frames)), cuts)
        if len(pieces) > 1:
            n_split += 1
        ids = piece_ids(tid, len(pieces))
        for pid, idx in zip(ids, pieces):
            fr, v = frames[idx], vals[idx]
            full = np.arange(fr[0], fr[-1] + 1)
            if len(full) != len(fr):
                n_interp += len(full) - len(fr)
                v = np.stack([np.interp(full, fr, v[:, j]) for j in range(3)], axis=1)
                fr = full
            if len(fr) < max(2, int(min_samples)):
                n_dropped += 1
                continue
            tracks.append(Track(pid, v[:, 0], v[:, 1:], scene_id=scene_id,
                                info={"raw_id": tid, "frames": fr}))
    info = {
        "n_raw_tracks": len(rows), "n_tracks": len(tracks), "n_split_tracks": n_split,
        "n_interpolated_samples": n_interp, "n_duplicate_rows": n_dup,
        "n_dropped_pieces": n_dropped,
        "n_other_agent_rows": int(sum(n for k, n in agent_types.items() if k.lower() != "pedestrian")),
        "agent_types": dict(agent_types), "max_gap_frames": max_gap_frames,
    }
    if not tracks:
        raise ValueError(f"{path}: no pedestrian track has {min_samples} or more samples")
    return TrackSet(tracks), info


def _natural_key(text: str) -> tuple:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", text))


# ---------------------------------------------------------------------------- lights
def _signal_id(column: str) -> str:
    m = _LIGHT_NAME.match(column)
    if m:
        return f"{m.group(1)[0].upper()}{int(m.group(2))}"
    return column.strip()


def read_traffic_lights(path: str | os.PathLike, t_end: float = float("inf")) -> tuple[SignalTimeline, dict]:
    """Read a SinD traffic-light CSV (see the module docstring).

    Parameters
    ----------
    path : the CSV file
    t_end : end of the known span (seconds), e.g. the recording's last sample

    Returns
    -------
    timeline : SignalTimeline with ids ``V1, ..., P1, ...``
    info : dict (``file``, ``signal_columns`` id -> header, ``n_rows``, ``n_duplicate_rows``,
        ``n_changes`` id -> number of state changes after the first row)

    Raises
    ------
    FileNotFoundError
        When the file is missing.
    ValueError
        On missing columns, a value other than 0, 1 or 3 (naming file, column and value), or
        two different rows at the same time.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"SinD traffic-light file not found: {path}")
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}: empty traffic-light file") from None
        body = [(line, row) for line, row in enumerate(reader, start=2) if any(c.strip() for c in row)]
    if "timestamp(ms)" not in header:
        raise ValueError(f"{path}: missing column 'timestamp(ms)'; found {header}")
    t_col = header.index("timestamp(ms)")
    light_cols = [k for k, h in enumerate(header) if h not in ("RawFrameID", "timestamp(ms)")]
    if not light_cols:
        raise ValueError(f"{path}: no traffic-light columns besides RawFrameID and timestamp(ms)")
    ids = [_signal_id(header[k]) for k in light_cols]
    if len(set(ids)) != len(ids):
        raise ValueError(f"{path}: light columns {[header[k] for k in light_cols]} give repeated ids {ids}")
    derived = _derived_times(body, header, t_col, path)
    seen: set[tuple[str, ...]] = set()
    n_dup = 0
    changes: dict[str, list[tuple[float, int]]] = {s: [] for s in ids}
    by_time: dict[float, tuple[int, tuple]] = {}
    for line, row in body:
        key = tuple(c.strip() for c in row)
        if key in seen:
            n_dup += 1
            continue
        seen.add(key)
        if len(row) != len(header):
            raise ValueError(f"{path}:{line}: {len(row)} fields, the header has {len(header)}")
        t = (derived[line] if line in derived
             else _float(row[t_col], path, line, "timestamp(ms)") / 1000.0)
        states = []
        for k in light_cols:
            raw = row[k].strip()
            try:
                code = float(raw)
            except ValueError:
                code = math.nan
            if not (math.isfinite(code) and code == int(code) and int(code) in _LIGHT_CODES):
                raise ValueError(
                    f"{path}:{line}: column {header[k]!r} has unexpected light value {raw!r}; "
                    "expected 0 (red), 1 (green) or 3 (yellow)"
                )
            states.append(int(_LIGHT_CODES[int(code)]))
        if t in by_time and by_time[t][1] != tuple(states):
            raise ValueError(
                f"{path}: rows {by_time[t][0]} and {line} give different light states at the same "
                f"time {t * 1000:.3f} ms"
            )
        by_time[t] = (line, tuple(states))
        for sid, s in zip(ids, states):
            changes[sid].append((t, s))
    if not by_time:
        raise ValueError(f"{path}: no traffic-light rows")
    timeline = SignalTimeline(changes, t_end=t_end)
    info = {
        "file": str(path),
        "signal_columns": {sid: header[k] for sid, k in zip(ids, light_cols)},
        "n_rows": len(body), "n_duplicate_rows": n_dup,
        "n_changes": {sid: len(timeline.change_times(sid)) - 1 for sid in ids},
        "first_row_s": min(by_time),
        "n_derived_times": len(derived),
    }
    return timeline, info


def _derived_times(body: list, header: list[str], t_col: int, path: Path) -> dict[int, float]:
    """Times (s) of the rows whose ``timestamp(ms)`` is empty but whose ``RawFrameID`` is
    given, from the frame clock of the other rows (``t = a + b frame``, the medians of the
    rows with both), with a :class:`~bayes_casnsc.exceptions.DataWarning` that counts them;
    ``{line: t}``."""
    if "RawFrameID" not in header:
        return {}
    f_col = header.index("RawFrameID")
    both, missing = [], []
    for line, row in body:
        if len(row) != len(header):
            continue  # reported by the main loop
        ts, fs = row[t_col].strip(), row[f_col].strip()
        try:
            frame = float(fs)
        except ValueError:
            continue
        if ts:
            try:
                both.append((frame, float(ts) / 1000.0))
            except ValueError:
                continue
        else:
            missing.append((line, frame))
    if not missing:
        return {}
    pts = np.array(sorted(set(both)))
    if len(pts) < 2 or np.ptp(pts[:, 0]) <= 0:
        raise ValueError(f"{path}: {len(missing)} row(s) have no timestamp(ms) and too few rows "
                         "have both a timestamp and a RawFrameID to derive it")
    d = np.diff(pts, axis=0)
    rate = float(np.median(d[d[:, 0] > 0, 1] / d[d[:, 0] > 0, 0]))  # s per frame
    a = float(np.median(pts[:, 1] - rate * pts[:, 0]))
    warnings.warn(f"{path}: {len(missing)} row(s) without timestamp(ms) (first at line "
                  f"{missing[0][0]}): times derived from RawFrameID at {1000 * rate:.3f} ms per "
                  "frame", DataWarning, stacklevel=3)
    return {line: a + rate * frame for line, frame in missing}


# ---------------------------------------------------------------------------- files
def find_traffic_light_file(folder: str | os.PathLike) -> Path:
    """The traffic-light CSV of a recording folder (``*traffic*light*.csv``, any case).

    Raises ``FileNotFoundError`` when there is none, ``ValueError`` when there are several.
    """
    folder = Path(folder)
    found = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() == ".csv"
                   and re.search(r"traffic_?lights?", p.name, re.I))
    if not found:
        raise FileNotFoundError(
            f"{folder}: no traffic-light CSV (TrafficLight_*.csv or Traffic_Lights.csv)")
    if len(found) > 1:
        raise ValueError(f"{folder}: several traffic-light CSVs {[p.name for p in found]}; "
                         "pass lights_file=")
    return found[0]


def find_map_file(folder: str | os.PathLike) -> Path:
    """The single ``*.osm`` lanelet2 map in ``folder`` (a recording's parent folder).

    Raises ``FileNotFoundError`` when there is none, ``ValueError`` when there are several.
    """
    folder = Path(folder)
    found = sorted(folder.glob("*.osm"))
    if not found:
        raise FileNotFoundError(
            f"no lanelet2 map (*.osm) in {folder} (the recording's parent folder); pass map_path=")
    if len(found) > 1:
        raise ValueError(f"several maps in {folder}: {[p.name for p in found]}; pass map_path=")
    return found[0]


# ---------------------------------------------------------------------------- association
def crosswalk_entries(tracks: Any, scene_map: SceneMap, min_cross_fraction: float = 0.5,
                      sidewalk_tol: float = 2.0, advance_m: float = 1.0,
                      merge_gap_s: float = 1.0) -> dict[str, list[tuple[Any, float]]]:
    """The moments pedestrians step onto each crosswalk from a sidewalk to cross it.

    For each crosswalk on its own (crosswalk polygons may overlap at the corners), a track's
    runs of samples inside the polygon (runs separated by less than ``merge_gap_s`` merged) are
    *crossings* when the pedestrian gets at least ``min_cross_fraction`` of the crosswalk's
    length (its long side, across the road) away from where the run starts, along that
    direction, and *start from a sidewalk* when the run's first sample lies within
    ``sidewalk_tol`` metres of a corner zone (the zones cover the sidewalk at both ends of
    every crosswalk). The entry moment is the first sample at which the pedestrian has
    advanced ``advance_m`` metres into the crossing: for someone who waits at the curb
    (inside the polygon or not) it is when they start to walk; for a track that starts on the
    curb it is not the track's first sample.

    Returns
    -------
    dict crosswalk id -> list of ``(track_id, t)``, for every crosswalk of the map
    """
    import shapely

    zones = [c.zone_shape for c in scene_map.corner_list() if c.zone_shape is not None]
    if not zones:
        raise ValueError(f"scene map {scene_map.scene_id!r} has no corner zones")
    sidewalk = shapely.union_all(zones).buffer(sidewalk_tol)
    out: dict[str, list[tuple[Any, float]]] = {c: [] for c in scene_map.crosswalks}
    axes = {cid: cw.crossing_axis()[1:] for cid, cw in scene_map.crosswalks.items()}
    for tr in as_trackset(tracks):
        for cid, cw in scene_map.crosswalks.items():
            inside = shapely.contains_xy(cw.shape, tr.xy[:, 0], tr.xy[:, 1])  # (T,)
            idx = np.flatnonzero(inside)
            if idx.size == 0:
                continue
            breaks = np.flatnonzero(np.diff(tr.t[idx]) > merge_gap_s + 1e-9) + 1
            axis, length = axes[cid]
            for run in np.split(idx, breaks):
                a, b = int(run[0]), int(run[-1]) + 1
                proj = (tr.xy[a:b] - tr.xy[a]) @ axis  # (n,)
                prog = proj if proj[np.argmax(np.abs(proj))] >= 0 else -proj
                if prog.max() < min_cross_fraction * length:
                    continue
                if not shapely.contains_xy(sidewalk, *tr.xy[a]):
                    continue
                k = int(np.flatnonzero(prog >= advance_m)[0])
                out[cid].append((tr.track_id, float(tr.t[a + k])))
    return out


def infer_signal_association(
    tracks: Any, scene_map: SceneMap, timeline: SignalTimeline,
    candidates: Sequence[str] | None = None, **entry_options: Any,
) -> tuple[dict[str, str], dict]:
    """Which light governs each crosswalk, from when pedestrians start crossing.

    Procedure: (1) the entries of :func:`crosswalk_entries` (moments pedestrians step onto a
    crosswalk from a sidewalk); (2) for every candidate light, the fraction of a crosswalk's
    entries (among those where the light's state is known) at which it is green; (3) the
    light with the highest fraction governs the crosswalk. Ties (lights that switch together,
    as SinD Chongqing's four pedestrian lights) go to the light assigned least often so far,
    then to the first in the timeline's order, visiting crosswalks in id order; so tied lights
    are spread over the crosswalks and the result is deterministic. A crosswalk without
    entries gets no light, except when all candidates share one timeline (every choice is then
    equally right, and all crosswalks are treated as tied).

    Parameters
    ----------
    tracks : TrackSet
    scene_map : SceneMap with crosswalks and corner zones
    timeline : SignalTimeline
    candidates : light ids to consider; default the pedestrian lights (``P<k>``) when the
        timeline has any, else all lights
    **entry_options : passed to :func:`crosswalk_entries`

    Returns
    -------
    association : dict crosswalk id -> signal id
    evidence : dict with ``candidates`` and, per crosswalk id, ``n_entries``,
        ``green_fraction`` (light -> fraction), ``n_known`` (light -> entries with a known
        state), ``chosen`` and ``tied`` (the lights sharing the best fraction)
    """
    if not isinstance(scene_map, SceneMap):
        raise TypeError(f"scene_map must be a SceneMap, got {type(scene_map).__name__}")
    if not isinstance(timeline, SignalTimeline):
        raise TypeError(f"timeline must be a SignalTimeline, got {type(timeline).__name__}")
    if candidates is None:
        peds = [s for s in timeline.signal_ids if re.fullmatch(r"P\d+", s)]
        candidates = peds or timeline.signal_ids
    candidates = [str(c) for c in candidates]
    unknown = [c for c in candidates if c not in timeline]
    if unknown or not candidates:
        raise ValueError(f"candidate lights {unknown or candidates} are not in the timeline "
                         f"(known: {timeline.signal_ids})")
    entries = crosswalk_entries(tracks, scene_map, **entry_options)
    ref = candidates[0]
    identical = all(
        np.array_equal(timeline.change_times(s), timeline.change_times(ref))
        and np.array_equal(timeline.change_states(s), timeline.change_states(ref))
        for s in candidates)
    used = {c: 0 for c in candidates}
    association: dict[str, str] = {}
    evidence: dict[str, Any] = {"candidates": candidates, "identical_candidates": identical,
                                "entry_options": dict(entry_options), "crosswalks": {}}
    for cw_id in sorted(entries):
        ts = np.array([t for _, t in entries[cw_id]])
        frac, known = {}, {}
        for sid in candidates:
            st = timeline.states([sid], ts)[:, 0] if ts.size else np.zeros(0, dtype=int)
            ok = st != int(SignalState.UNKNOWN)
            known[sid] = int(ok.sum())
            frac[sid] = float(np.mean(st[ok] == int(SignalState.GREEN))) if ok.any() else None
        scored = {s: f for s, f in frac.items() if f is not None}
        ev = {"n_entries": int(ts.size), "green_fraction": frac, "n_known": known,
              "chosen": None, "tied": []}
        if scored or identical:
            best = max(scored.values()) if scored else None
            tied = [s for s in candidates
                    if best is None or (s in scored and abs(scored[s] - best) <= 1e-9)]
            chosen = min(tied, key=lambda s: (used[s], candidates.index(s)))
            used[chosen] += 1
            association[cw_id] = chosen
            ev["chosen"], ev["tied"] = chosen, tied if len(tied) > 1 else []
        evidence["crosswalks"][cw_id] = ev
    return association, evidence


def stored_association_path(recording: str) -> Path | None:
    """The packaged association file of a recording (by folder name), or None."""
    ref = resources.files("bayes_casnsc.data").joinpath("sind_meta", f"{recording}.json")
    return Path(str(ref)) if ref.is_file() else None


def read_association(path: str | os.PathLike) -> dict[str, str]:
    """``{crosswalk_id: signal_id}`` from a JSON file: an association document (with an
    ``"association"`` object) or a plain object.

    Raises ``FileNotFoundError`` or ``ValueError`` (not JSON, or not a mapping of strings).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"signal association file not found: {path}")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    assoc = doc.get("association", doc) if isinstance(doc, dict) else doc
    return _check_association(assoc, str(path))


def _check_association(assoc: Any, where: str) -> dict[str, str]:
    if not isinstance(assoc, Mapping):
        raise ValueError(f"{where}: the association must be an object crosswalk id -> signal id, "
                         f"got {type(assoc).__name__}")
    bad = {k: v for k, v in assoc.items() if not isinstance(v, str)}
    if bad:
        raise ValueError(f"{where}: signal ids must be strings, got {bad}")
    return {str(k): v for k, v in assoc.items()}


def association_document(recording: SindRecording, method: str, evidence: Mapping | None = None) -> dict:
    """The JSON document stored in ``sind_meta/<name>.json`` for a recording."""
    from ..scene.lanelet import crosswalk_arm_labels

    return {
        "recording": recording.name,
        "map": Path(recording.info.get("map_file", "")).name,
        "association": dict(sorted(recording.association.items())),
        "crosswalk_arms": crosswalk_arm_labels(recording.scene.map),
        "method": method,
        "evidence": dict(evidence or recording.info.get("association_evidence", {})),
    }


# ---------------------------------------------------------------------------- recording
def map_fit(xy: np.ndarray, scene_map: SceneMap,
            distance: float = MAP_FIT_DISTANCE_M) -> float | None:
    """Share of the samples ``xy : (N, 2)`` within ``distance`` metres of the map's walkable
    geometry, the union of its crosswalk polygons and corner zones (shapely).

    Returns None when the map has neither crosswalks nor corner zones (nothing to fit).
    """
    import shapely

    parts = [cw.shape for cw in scene_map.crosswalks.values()]
    parts += [c.zone_shape for c in scene_map.corner_list() if c.zone_shape is not None]
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if not parts or xy.shape[0] == 0:
        return None
    walkable = shapely.union_all(parts)
    d = shapely.distance(walkable, shapely.points(xy))
    return float(np.mean(d <= float(distance)))


def _rebuilt(smap: SceneMap, roi: Sequence[float]) -> SceneMap:
    return SceneMap(curbs=list(smap.curbs.values()), corners=smap.corner_list(),
                    crosswalks=list(smap.crosswalks.values()), roi=roi,
                    orientation=smap.orientation, scene_id=smap.scene_id)


def load_recording(
    path: str | os.PathLike, map_path: str | os.PathLike | None = None,
    association: Mapping[str, str] | str | os.PathLike | None = None, *,
    lights_file: str | os.PathLike | None = None, max_gap_frames: int = 5,
    min_inside_fraction: float = 0.9, map_margin: float = 5.0,
    min_map_fit: float = MIN_MAP_FIT, map_fit_distance: float = MAP_FIT_DISTANCE_M,
    **map_options: Any,
) -> SindRecording:
    """Load one SinD recording folder.

    Parameters
    ----------
    path : the recording folder (holding ``Ped_smoothed_tracks.csv`` and the light CSV)
    map_path : the lanelet2 map; default the single ``*.osm`` in the parent folder
    association : mapping ``{crosswalk_id: signal_id}`` or the path of a JSON file, optional
        (default: the packaged ``sind_meta/<folder name>.json``, else inferred with a warning)
    lights_file : the light CSV, when the folder has several
    max_gap_frames : see :func:`read_pedestrian_tracks`
    min_inside_fraction : at least this fraction of the track samples must lie within the
        map's curb bounding box grown by ``map_margin`` metres, or the map (or its projection)
        is taken to be wrong
    min_map_fit, map_fit_distance : at least ``min_map_fit`` of the samples must lie within
        ``map_fit_distance`` metres of the map's crosswalks and corner zones (:func:`map_fit`,
        :data:`MIN_MAP_FIT`, :data:`MAP_FIT_DISTANCE_M`), or the map is taken to be another
        intersection's; ``min_map_fit=0`` skips the check
    **map_options : passed to :func:`bayes_casnsc.scene.lanelet.import_lanelet_map`

    Returns
    -------
    SindRecording; its map's roi is the map's default roi widened to cover every track sample
    (plus 1 m), so the grid covers all tracks.

    Raises
    ------
    FileNotFoundError
        Missing folder, track file, light file or map.
    ValueError
        Bad file contents (see :func:`read_pedestrian_tracks`, :func:`read_traffic_lights`),
        tracks outside the map or not fitting it, an association naming unknown crosswalks or
        lights (:class:`~bayes_casnsc.exceptions.DataError` for the map checks).
    ImportError
        When lanelet2 is missing (``pip install 'bayes_casnsc[maps]'``).
    """
    from ..scene.lanelet import import_lanelet_map, with_association

    folder = Path(path)
    if not folder.is_dir():
        raise FileNotFoundError(f"SinD recording folder not found: {folder}")
    name = folder.resolve().name
    tracks, track_info = read_pedestrian_tracks(folder / TRACKS_FILE, scene_id=name,
                                                max_gap_frames=max_gap_frames)
    light_path = Path(lights_file) if lights_file is not None else find_traffic_light_file(folder)
    xy = np.concatenate([tr.xy for tr in tracks])  # (N, 2)
    t_end = max(float(tr.t[-1]) for tr in tracks) + 0.1
    timeline, light_info = read_traffic_lights(light_path, t_end=t_end)
    map_file = Path(map_path) if map_path is not None else find_map_file(folder.resolve().parent)
    imp = import_lanelet_map(map_file, scene_id=name, **map_options)
    smap = imp.map

    allc = np.concatenate([c.points for c in smap.curbs.values()])
    lo, hi = allc.min(axis=0) - map_margin, allc.max(axis=0) + map_margin
    inside = float(np.mean(np.all((xy >= lo) & (xy <= hi), axis=1)))
    if inside < min_inside_fraction:
        raise DataError(
            f"tracks of {folder} do not lie on map {map_file}: only {100 * inside:.1f}% of the "
            f"samples are within the map's curb bounding box ({lo[0]:.1f}, {lo[1]:.1f}, "
            f"{hi[0]:.1f}, {hi[1]:.1f}) grown by {map_margin} m (need "
            f"{100 * min_inside_fraction:.0f}%); wrong map, or a projection origin that does "
            "not match the tracks' frame?"
        )
    fit = map_fit(xy, smap, map_fit_distance)
    if fit is not None and fit < min_map_fit:
        raise DataError(
            f"tracks of {folder} do not fit map {map_file}: only {100 * fit:.1f}% of the "
            f"pedestrian samples lie within {map_fit_distance:g} m of its crosswalks and "
            f"corner zones (need {100 * min_map_fit:.0f}%; the SinD sample recordings give "
            f"67.5% and 97.8% on their own maps, 29-34% on each other's): {_WRONG_MAP}. Pass "
            "the recording's own map (map_path=), or min_map_fit=0 to skip this check."
        )
    x0, y0, x1, y1 = smap.roi
    tx0, ty0 = xy.min(axis=0) - 1.0
    tx1, ty1 = xy.max(axis=0) + 1.0
    smap = _rebuilt(smap, (min(x0, tx0), min(y0, ty0), max(x1, tx1), max(y1, ty1)))

    evidence = None
    if association is None:
        stored = stored_association_path(name)
        if stored is not None:
            assoc, source = read_association(stored), f"file:{stored}"
        else:
            assoc, evidence = infer_signal_association(tracks, smap, timeline)
            source = "inferred"
            warnings.warn(
                f"no stored signal association for recording {name!r}; inferred it from the "
                f"tracks (which light is green when pedestrians step onto each crosswalk): "
                f"{assoc}. Pass association= to set it.", stacklevel=2)
    elif isinstance(association, (str, os.PathLike)):
        assoc, source = read_association(association), f"file:{association}"
    else:
        assoc, source = _check_association(association, "association"), "user"
    missing_sig = sorted({s for s in assoc.values() if s not in timeline})
    if missing_sig:
        raise ValueError(
            f"association ({source}) names light(s) {missing_sig} that {light_path.name} lacks "
            f"(known: {timeline.signal_ids})"
        )
    try:
        smap = with_association(smap, assoc)  # ValueError for unknown crosswalks
    except BayesCasnscError as exc:
        if association is not None or evidence is not None:
            raise
        raise DataError(f"the packaged signal association of recording {name!r} ({source}) "
                        f"does not match map {map_file}: {exc}; {_WRONG_MAP}") from None
    info = {
        "folder": str(folder), "tracks_file": str(folder / TRACKS_FILE),
        "map_file": str(map_file), "lights_file": str(light_path),
        **track_info, "lights": light_info, "map": imp.info,
        "fraction_inside_map": inside, "map_fit": fit, "map_fit_distance_m": map_fit_distance,
        "unassociated_crosswalks": sorted(set(smap.crosswalks) - set(assoc)),
    }
    if evidence is not None:
        info["association_evidence"] = evidence
    scene = Scene(map=smap, signals=timeline, scene_id=name,
                  info={"source": "sind", "recording": name, "map_file": map_file.name,
                        "association_source": source})
    return SindRecording(tracks=tracks, scene=scene, name=name, association=dict(assoc),
                         association_source=source, info=info)
