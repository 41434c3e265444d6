"""Reading and writing tracks (CSV) and scenes (JSON).

Track CSV format
----------------
A header row, then one row per sample::

    track_id,t,x,y[,extra columns...]

``track_id`` is a string (kept as written), ``t`` seconds (or milliseconds with
``time_unit="ms"``), ``x``/``y`` metres in the scene frame. The units are checked when the
file is read (:func:`check_track_units`): a median sampling interval or a walking speed that
no pedestrian recording has is refused with the likely cause, never guessed. A UTF-8 byte-
order mark is accepted, and ``.csv.gz`` files are read through gzip. Rows of one track need
not be contiguous; within a track they are sorted by ``t``
(times must then be strictly increasing: duplicates are an error). Optional columns:
``scene_id`` (string, one value per track), ``label`` (integer ground-truth segment id per
sample). Other extra columns are ignored on read, and so are empty lines.

Scene JSON format (``"format": "bayes_casnsc.scene/1"``)
-------------------------------------------------------
::

    {"format": "bayes_casnsc.scene/1", "scene_id": str,
     "map": {"scene_id": str, "roi": [xmin, ymin, xmax, ymax], "orientation_deg": float,
             "curbs": [{"id": str, "points": [[x, y], ...]}],
             "crosswalks": [{"id": str, "polygon": [[x, y], ...], "signal": str | null}],
             "corners": [{"id": str, "point": [x, y], "curb_l": str, "curb_r": str,
                          "zone": [[x, y], ...] | null, "crosswalks": [str, str]}]},
     "signals": {"t_end": float | null,
                 "signals": {id: {"t": [t0, t1, ...], "state": ["red"|"green"|"yellow"|"unknown", ...]}}},
     "info": {...}}

Corner frames (``e_l``, ``e_r``) are not stored: they are derived from the curbs on load.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import os
import zlib
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..exceptions import DataError
from ..scene.scene import Scene
from ..validation import check_choice
from .tracks import Track, TrackSet, as_trackset

__all__ = ["read_tracks_csv", "write_tracks_csv", "read_scene_json", "write_scene_json",
           "check_track_units", "TIME_UNITS", "DT_RANGE_S", "SPEED_RANGE"]

REQUIRED_COLUMNS = ("track_id", "t", "x", "y")
#: Time units of a track CSV's ``t`` column and their length in seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e-3}
#: Plausible median sampling interval of a pedestrian recording (s): 1 kHz to one per 5 s.
DT_RANGE_S = (1e-3, 5.0)
#: Plausible 90th percentile of the step speeds (m/s): pedestrians walk at 0.5-2 m/s.
SPEED_RANGE = (0.2, 10.0)


def check_track_units(tracks: TrackSet, source: str = "tracks") -> None:
    """Refuse tracks whose units cannot be seconds and metres, naming the likely cause.

    The median sampling interval over all tracks must lie in :data:`DT_RANGE_S`, and the 90th
    percentile of the step speeds ``|p_{k+1} - p_k| / (t_{k+1} - t_k)`` (the walking
    speed; the median would be that of pedestrians waiting) in :data:`SPEED_RANGE`.
    """
    with np.errstate(over="ignore"):  # a coordinate of 1e300 gives inf, refused below
        _check_track_units(tracks, source)


def _check_track_units(tracks: TrackSet, source: str) -> None:
    dts = np.concatenate([np.diff(tr.t) for tr in tracks if len(tr) > 1] or [np.zeros(0)])
    if dts.size == 0:
        return
    dt = float(np.median(dts))
    lo, hi = DT_RANGE_S
    if dt > hi:
        if 10.0 <= dt <= 5000.0:
            raise DataError(f"{source}: t looks like milliseconds: median sampling interval "
                            f"{dt:g}; pass time_unit='ms' (--time-unit ms)")
        raise DataError(f"{source}: median sampling interval {dt:g} s; is t in seconds?")
    if dt < lo:
        raise DataError(f"{source}: median sampling interval {dt:g} s is below {lo:g} s; is t "
                        "in seconds (not minutes or hours)?")
    steps = [np.linalg.norm(np.diff(tr.xy, axis=0), axis=1) / np.diff(tr.t)
             for tr in tracks if len(tr) > 1]
    v90 = float(np.percentile(np.concatenate(steps), 90))
    lo, hi = SPEED_RANGE
    if v90 > hi:
        raise DataError(f"{source}: pedestrians walk at {v90:.3g} m/s (90th percentile of the "
                        f"step speeds, above {hi:g}); are x, y in metres (not centimetres or "
                        "millimetres) and t in seconds?")
    if v90 < lo:
        raise DataError(f"{source}: pedestrians walk at {v90:.3g} m/s (90th percentile of the "
                        f"step speeds, below {lo:g}); are x, y in metres (not kilometres or "
                        "degrees) and t in seconds (not milliseconds)?")


def _open_text(path: Path):
    """The file as text: gzip for ``.gz``, the UTF-8 byte-order mark dropped."""
    if path.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8-sig", newline="")
    return path.open(newline="", encoding="utf-8-sig")


def read_tracks_csv(path: str | os.PathLike, time_unit: str = "s",
                    check_units: bool = True) -> TrackSet:
    """Read tracks from a CSV file (format in the module docstring).

    Parameters
    ----------
    path : the CSV (``.csv`` or ``.csv.gz``)
    time_unit : ``"s"`` (default) or ``"ms"``, the unit of the ``t`` column
    check_units : refuse implausible units (:func:`check_track_units`)

    Raises
    ------
    FileNotFoundError
        When the file is missing.
    ~bayes_casnsc.exceptions.DataError
        (a ``ValueError``) On a file that is not (gzip'd) UTF-8 CSV text, a missing or
        repeated column, a non-numeric or missing value, a non-finite value, a repeated time
        (each with its line number), a track of one sample, or implausible units.
    ~bayes_casnsc.exceptions.ParameterError
        On a ``time_unit`` other than ``"s"`` or ``"ms"``.
    """
    path = Path(path)
    check_choice("time_unit", time_unit, tuple(TIME_UNITS))
    if not path.is_file():
        raise FileNotFoundError(f"track CSV not found: {path}")
    scale = TIME_UNITS[time_unit]
    try:
        tracks = _read_rows(path, scale)
    except UnicodeDecodeError:
        raise DataError(f"{path}: not UTF-8 text (a compressed file should end in .gz)") from None
    except (gzip.BadGzipFile, EOFError, zlib.error) as exc:
        raise DataError(f"{path}: not a complete gzip file ({exc})") from None
    if check_units:
        check_track_units(tracks, str(path))
    return tracks


def _read_rows(path: Path, scale: float) -> TrackSet:
    with _open_text(path) as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader, [])
            cols = {}
            for k, name in enumerate(header):
                if name in cols and name in (*REQUIRED_COLUMNS, "label", "scene_id"):
                    raise DataError(f"{path}: column {name!r} appears twice in the header "
                                    f"{header}")
                cols.setdefault(name, k)
            missing = [c for c in REQUIRED_COLUMNS if c not in cols]
            if missing:
                raise DataError(f"{path}: missing column(s) {missing}; found {header}")
            i_tid, i_t, i_x, i_y = (cols[c] for c in REQUIRED_COLUMNS)
            i_lab, i_scene = cols.get("label"), cols.get("scene_id")
            n_used = 1 + max(i for i in (i_tid, i_t, i_x, i_y, i_lab, i_scene) if i is not None)
            rows: dict[str, list] = defaultdict(list)
            lines: dict[str, list] = defaultdict(list)
            scene_ids: dict[str, str] = {}
            for row in reader:
                if not row:
                    continue  # an empty line
                line_no = reader.line_num
                if len(row) < n_used:  # a value of a column that is read is missing
                    raise DataError(f"{path}:{line_no}: {len(row)} fields, the header has "
                                    f"{len(header)}: {row}")
                tid = row[i_tid]
                try:
                    t, x, y = float(row[i_t]) * scale, float(row[i_x]), float(row[i_y])
                    lab = int(row[i_lab]) if i_lab is not None else 0
                except ValueError:
                    raise DataError(f"{path}:{line_no}: non-numeric value in row "
                                    f"{dict(zip(header, row))}") from None
                if not (np.isfinite(t) and np.isfinite(x) and np.isfinite(y)):
                    raise DataError(f"{path}:{line_no}: non-finite value in row "
                                    f"{dict(zip(header, row))} (track {tid!r})")
                rows[tid].append((t, x, y, lab))
                lines[tid].append(line_no)
                if i_scene is not None and row[i_scene]:
                    scene_ids.setdefault(tid, row[i_scene])
        except csv.Error as exc:
            raise DataError(f"{path}:{reader.line_num}: not CSV ({exc})") from None
    if not rows:
        raise DataError(f"{path}: no data rows")
    tracks = []
    for tid, samples in rows.items():
        arr = np.array(samples, dtype=np.float64)
        order = np.argsort(arr[:, 0], kind="stable")
        arr = arr[order]
        dup = np.flatnonzero(np.diff(arr[:, 0]) == 0)
        if dup.size:
            a, b = (lines[tid][order[k]] for k in (dup[0], dup[0] + 1))
            raise DataError(f"{path}: track {tid!r} has duplicate times t = {arr[dup[0], 0]:g} "
                            f"s on lines {a} and {b}; times within a track must be distinct")
        try:
            tracks.append(Track(
                track_id=tid, t=arr[:, 0], xy=arr[:, 1:3], scene_id=scene_ids.get(tid, ""),
                labels=arr[:, 3].astype(np.int64) if i_lab is not None else None,
            ))
        except ValueError as exc:  # e.g. a track of one sample
            raise DataError(f"{path}: {exc} (line {lines[tid][0]})") from None
    return TrackSet(tracks)


def write_tracks_csv(tracks, path: str | os.PathLike) -> Path:
    """Write tracks to CSV (``track_id,t,x,y,scene_id`` and ``label`` when every track has labels)."""
    tracks = as_trackset(tracks)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with_labels = len(tracks) > 0 and all(tr.labels is not None for tr in tracks)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["track_id", "t", "x", "y", "scene_id"] + (["label"] if with_labels else []))
        for tr in tracks:
            for k in range(len(tr)):
                row = [tr.track_id, repr(float(tr.t[k])), repr(float(tr.xy[k, 0])),
                       repr(float(tr.xy[k, 1])), tr.scene_id]
                if with_labels:
                    row.append(int(tr.labels[k]))
                w.writerow(row)
    return path


def read_scene_json(path: str | os.PathLike) -> Scene:
    """Read a scene JSON file (schema in the module docstring).

    The scene is checked as it is read (:class:`~bayes_casnsc.scene.scene.Scene`,
    :class:`~bayes_casnsc.scene.map.SceneMap`): a self-intersecting zone or crosswalk, a
    crosswalk naming a signal the timeline lacks, an empty ROI are refused.

    Raises
    ------
    FileNotFoundError
        When the file is missing.
    ~bayes_casnsc.exceptions.DataError
        (a ``ValueError``) On a file that is not UTF-8 JSON or not a valid scene document,
        the message starting with the path and naming the element at fault.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scene JSON not found: {path}")
    try:
        d = json.loads(path.read_text(encoding="utf-8-sig"))
    except UnicodeDecodeError:
        raise DataError(f"{path}: not UTF-8 text; a scene file is JSON") from None
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None
    try:
        return Scene.from_dict(d)
    except (ValueError, TypeError) as exc:
        raise DataError(f"{path}: {exc}") from None


def write_scene_json(scene: Scene, path: str | os.PathLike) -> Path:
    """Write a scene to JSON."""
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a Scene, got {type(scene).__name__}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(scene.to_dict(), indent=1))
    return path
