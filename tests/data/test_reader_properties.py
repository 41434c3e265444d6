"""Property tests of the two file readers (issue 12): whatever the file, the reader either
returns data that survive a write and a second read unchanged, or raises its documented
error (:class:`DataError`, naming the file; :class:`ParameterError` for a bad argument).
No other exception may escape: a ``KeyError``, ``AttributeError`` or ``csv.Error`` from a
user's file is a traceback on the command line."""

from __future__ import annotations

import copy
import gzip
import json
import math
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from bayes_casnsc.data.io import (
    read_scene_json,
    read_tracks_csv,
    write_scene_json,
    write_tracks_csv,
)
from bayes_casnsc.exceptions import DataError, ParameterError

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


def fresh_dir(tmp_path: Path, name: str) -> Path:
    """A new empty folder per example (``tmp_path`` is shared by all examples of a test)."""
    k = 0
    while (tmp_path / f"{name}{k}").exists():
        k += 1
    d = tmp_path / f"{name}{k}"
    d.mkdir()
    return d


def same_tracks(a, b) -> bool:
    return a.ids == b.ids and all(
        np.array_equal(x.t, y.t) and np.array_equal(x.xy, y.xy) and x.scene_id == y.scene_id
        and ((x.labels is None and y.labels is None)
             or (x.labels is not None and y.labels is not None
                 and np.array_equal(x.labels, y.labels)))
        for x, y in zip(a, b))


def read_or_refuse_tracks(path: Path, **kw):
    """The tracks, or None when refused with the documented error (which names the file)."""
    try:
        tracks = read_tracks_csv(path, **kw)
    except ParameterError:
        event("refused: ParameterError")
        return None
    except DataError as exc:
        assert str(path) in str(exc), exc
        event(f"refused: {_kind(exc, path)}")
        return None
    event("loaded")
    return tracks


def _kind(exc: Exception, path: Path) -> str:
    """The message without the path, numbers and quoted values (for the statistics)."""
    import re

    text = str(exc).replace(str(path), "")
    return re.sub(r"'[^']*'|\d+(\.\d+)?(e[+-]?\d+)?|\[.*|\{.*", "_", text)[:60]


def assert_tracks_round_trip(tracks, d: Path) -> None:
    back = read_tracks_csv(write_tracks_csv(tracks, d / "back.csv"))
    assert same_tracks(tracks, back)


# ------------------------------------------------------------------ CSV documents
TRACK_IDS = st.one_of(st.sampled_from(["A", "p 1", "x,y", 'q"q', "ü", "7", "-1", ""]),
                      st.text(min_size=1, max_size=6))
JUNK = st.sampled_from(["", " ", "abc", "nan", "inf", "-inf", "1e400", "0x10", "1,5", "--1",
                        "None", "null", "TRUE", "\x00"])


@st.composite
def walking_tracks(draw):
    """``{track_id: (t, x, y)}``: a few pedestrians walking at 0.5-2 m/s, sampled every
    0.04-0.5 s (plausible units)."""
    n_tracks = draw(st.integers(1, 5))
    ids = draw(st.lists(TRACK_IDS, min_size=n_tracks, max_size=n_tracks, unique=True))
    out = {}
    for tid in ids:
        n = draw(st.integers(3, 30))
        dt = draw(st.sampled_from([0.04, 0.1, 0.2, 0.5]))
        speed = draw(st.floats(0.5, 2.0))
        heading = draw(st.floats(-math.pi, math.pi))
        x0, y0 = draw(st.floats(-1e5, 1e5)), draw(st.floats(-1e5, 1e5))
        t0 = draw(st.floats(0, 1e4))
        k = np.arange(n)
        out[tid] = (t0 + k * dt, x0 + speed * dt * k * math.cos(heading),
                    y0 + speed * dt * k * math.sin(heading))
    return out


@st.composite
def csv_documents(draw, junk: bool):
    """CSV text of :func:`walking_tracks`: columns in any order, extra columns, labels and
    scene ids, empty lines, rows out of order; with ``junk`` also columns missing or renamed,
    junk values, short and long rows."""
    tracks = draw(walking_tracks())
    cols = ["track_id", "t", "x", "y"]
    extras = draw(st.lists(st.sampled_from(["speed", "label", "scene_id", "note", ""]),
                           unique=True, max_size=3))
    cols += extras
    cols = draw(st.permutations(cols))
    header = list(cols)
    if junk and draw(st.integers(0, 7)) == 0:
        k = draw(st.integers(0, len(header) - 1))
        header[k] = draw(st.sampled_from(["X", "time", " t", "track", header[k] + "_"]))
    if junk and draw(st.integers(0, 7)) == 0:
        del header[draw(st.integers(0, len(header) - 1))]
    rows = []
    for tid, (t, x, y) in tracks.items():
        for k in range(len(t)):
            values = {"track_id": tid, "t": repr(float(t[k])), "x": repr(float(x[k])),
                      "y": repr(float(y[k])), "speed": "1.3", "label": str(k % 3),
                      "scene_id": "s1", "note": "ok", "": ""}
            rows.append([values[c] for c in cols])
    if draw(st.booleans()):
        rows = draw(st.permutations(rows))
    n_edits = draw(st.integers(0, 2)) if junk else 0
    for _ in range(n_edits):
        r = draw(st.integers(0, len(rows) - 1))
        kind = draw(st.sampled_from(["value", "short", "long", "drop"]))
        if kind == "value":
            rows[r] = list(rows[r])
            if rows[r]:
                rows[r][draw(st.integers(0, len(rows[r]) - 1))] = draw(JUNK)
        elif kind == "short":
            rows[r] = rows[r][:draw(st.integers(0, len(cols) - 1))]
        elif kind == "long":
            rows[r] = list(rows[r]) + ["9"]
        elif len(rows) > 1:
            del rows[r]
    lines = [_csv_line(header)] + [_csv_line(r) for r in rows]
    for _ in range(draw(st.integers(0, 2))):
        lines.insert(draw(st.integers(1, len(lines))), "")
    return "\n".join(lines) + "\n", tracks


def _csv_line(values) -> str:
    out = []
    for v in values:
        v = str(v)
        out.append('"' + v.replace('"', '""') + '"' if any(c in v for c in ',"\n\r') else v)
    return ",".join(out)


def write_document(d: Path, text: str, gz: bool, bom: bool) -> Path:
    data = (("\ufeff" if bom else "") + text).encode("utf-8")
    p = d / ("tracks.csv.gz" if gz else "tracks.csv")
    p.write_bytes(gzip.compress(data) if gz else data)
    return p


@SETTINGS
@given(doc=csv_documents(junk=False), gz=st.booleans(), bom=st.booleans())
def test_plausible_csv_loads_as_written_and_round_trips(tmp_path, doc, gz, bom):
    """A well-formed file of plausible tracks (any column order, extra columns, empty lines,
    rows out of order, BOM, gzip) gives exactly its tracks, which write and read back
    unchanged."""
    text, tracks = doc
    d = fresh_dir(tmp_path, "csv")
    got = read_tracks_csv(write_document(d, text, gz, bom))
    assert sorted(got.ids) == sorted(tracks)  # in the order of their first row
    for tr in got:
        t, x, y = tracks[tr.track_id]
        np.testing.assert_array_equal(tr.t, t)
        np.testing.assert_array_equal(tr.xy, np.c_[x, y])
    assert_tracks_round_trip(got, d)


@SETTINGS
@given(doc=csv_documents(junk=True), gz=st.booleans(), bom=st.booleans(),
       time_unit=st.sampled_from(["s", "s", "ms", "h"]))
def test_any_csv_loads_and_round_trips_or_is_refused_with_the_documented_error(
        tmp_path, doc, gz, bom, time_unit):
    """Columns missing or renamed, junk values, short and long rows, a wrong time unit:
    either tracks that round-trip, or DataError naming the file (ParameterError for the
    unit); nothing else escapes."""
    text, _ = doc
    d = fresh_dir(tmp_path, "csv")
    got = read_or_refuse_tracks(write_document(d, text, gz, bom), time_unit=time_unit)
    if got is not None:
        assert_tracks_round_trip(got, d)


@SETTINGS
@given(data=st.binary(max_size=300), gz=st.booleans())
def test_arbitrary_bytes_are_tracks_or_refused(tmp_path, data, gz):
    """Bytes that are not a CSV at all (binary, truncated gzip, other encodings) are
    refused with DataError, never a decoding or gzip error of their own."""
    d = fresh_dir(tmp_path, "bin")
    p = d / ("x.csv.gz" if gz else "x.csv")
    p.write_bytes(data)
    got = read_or_refuse_tracks(p)
    if got is not None:
        assert_tracks_round_trip(got, d)


# ------------------------------------------------------------------ scene documents
SIGNAL_STATES = ["red", "green", "yellow", "unknown"]
coords = st.floats(-500, 500, allow_nan=False)


@st.composite
def scene_documents(draw):
    """A valid scene document from small random polygons: corners with two curbs meeting at
    30-150 degrees and a zone in their block, free curbs, rectangular crosswalks (some named
    by a corner, some governed by a signal) and a signal timeline."""
    signals = {}
    for k in range(draw(st.integers(0, 3))):
        n = draw(st.integers(1, 4))
        times = sorted(draw(st.lists(st.floats(0, 1e4), min_size=n, max_size=n, unique=True)))
        signals[f"P{k}"] = {"t": times, "state": draw(st.lists(
            st.sampled_from(SIGNAL_STATES), min_size=n, max_size=n))}
    crosswalks = []
    for k in range(draw(st.integers(0, 3))):
        x0, y0 = draw(coords), draw(coords)
        w, h = draw(st.floats(1, 10)), draw(st.floats(1, 10))
        crosswalks.append({"id": f"C{k}", "polygon": [[x0, y0], [x0 + w, y0], [x0 + w, y0 + h],
                                                        [x0, y0 + h]],
                           "signal": draw(st.sampled_from([None, *signals]))})
    curbs, corners = [], []
    for k in range(draw(st.integers(0, 3))):
        p = np.array([draw(coords), draw(coords)])
        a = draw(st.floats(-math.pi, math.pi))
        b = a + math.radians(draw(st.floats(30, 150)))
        e_l, e_r = np.array([math.cos(a), math.sin(a)]), np.array([math.cos(b), math.sin(b)])
        length = draw(st.floats(10, 30))
        curbs += [{"id": f"K{k}l", "points": [p.tolist(), (p + length * e_l).tolist()]},
                  {"id": f"K{k}r", "points": [p.tolist(), (p + length * e_r).tolist()]}]
        s0, s1 = draw(st.floats(0.5, 2)), draw(st.floats(3, 6))
        zone = [p + s0 * e_l + s0 * e_r, p + s1 * e_l + s0 * e_r, p + s1 * e_l + s1 * e_r,
                p + s0 * e_l + s1 * e_r]
        names = draw(st.lists(st.sampled_from([c["id"] for c in crosswalks]), unique=True,
                              max_size=2)) if crosswalks else []
        corners.append({"id": f"K{k}", "point": p.tolist(), "curb_l": f"K{k}l",
                        "curb_r": f"K{k}r",
                        "zone": draw(st.sampled_from([None, [z.tolist() for z in zone]])),
                        "crosswalks": names})
    for k in range(draw(st.integers(0, 2))):
        n = draw(st.integers(2, 5))
        curbs.append({"id": f"F{k}", "points": [[draw(coords), draw(coords)]
                                                for _ in range(n)]})
    m = {"scene_id": "s", "curbs": curbs, "crosswalks": crosswalks, "corners": corners}
    if not corners or draw(st.booleans()):  # free curbs alone may span no area
        m["roi"] = [-600.0, -600.0, 600.0, 600.0]
    if draw(st.booleans()):
        m["orientation_deg"] = draw(st.floats(-45, 44.9))
    doc = {"format": "bayes_casnsc.scene/1", "scene_id": "s", "map": m,
           "signals": {"t_end": draw(st.sampled_from([None, 2e4])), "signals": signals},
           "info": draw(st.sampled_from([{}, {"source": "test"}]))}
    return doc


def _paths(node, prefix=()):
    """Every path (a tuple of keys and indices) into a JSON document."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            yield from _paths(v, (*prefix, k))


WRONG_VALUES = st.sampled_from([None, "abc", "", 12, -1.5, True, [], {}, [1], [[1, 2]],
                                {"id": "x"}, float("nan"), float("inf")])


@st.composite
def mutated_scene_documents(draw):
    """A valid document with one to three mutations: a key deleted, a value of the wrong
    type, a number given as a string, a list element repeated or dropped."""
    doc = copy.deepcopy(draw(scene_documents()))
    for _ in range(draw(st.integers(1, 3))):
        depth = draw(st.sampled_from([2, 3, 4, 6]))  # most paths lead to a coordinate
        paths = [p for p in _paths(doc) if 0 < len(p) <= depth]
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        key, value = path[-1], parent[path[-1]]
        kind = draw(st.sampled_from(["delete", "wrong", "string", "repeat"]))
        if kind == "delete":
            del parent[key]
        elif kind == "string" and isinstance(value, (int, float)) and not isinstance(value,
                                                                                       bool):
            parent[key] = repr(value)
        elif kind == "repeat" and isinstance(value, list) and value:
            value.append(copy.deepcopy(value[0]))
        else:
            parent[key] = copy.deepcopy(draw(WRONG_VALUES))  # not the shared constant
    return doc


def _close(a, b) -> bool:
    """Equal JSON documents, floats to 1e-9 (the orientation goes through radians)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_close, a, b))
    if isinstance(a, float) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9) or (math.isnan(a) and
                                                                   math.isnan(b))
    return a == b


def read_scene_or_refuse(path: Path):
    try:
        scene = read_scene_json(path)
    except DataError as exc:
        assert str(exc).startswith(f"{path}: "), exc
        event(f"refused: {_kind(exc, path)}")
        return None
    event("loaded")
    return scene


def assert_scene_round_trips(scene, d: Path) -> None:
    back = read_scene_json(write_scene_json(scene, d / "back.json"))
    assert _close(scene.to_dict(), back.to_dict())


@SETTINGS
@given(doc=scene_documents())
def test_valid_scene_loads_and_round_trips(tmp_path, doc):
    """Every generated valid document loads (so the mutations below start from valid scenes)
    with its elements, and writes and reads back to the same document."""
    d = fresh_dir(tmp_path, "scene")
    p = d / "scene.json"
    p.write_text(json.dumps(doc))
    scene = read_scene_json(p)
    assert sorted(scene.map.corners) == sorted(c["id"] for c in doc["map"]["corners"])
    assert sorted(scene.signals.signal_ids) == sorted(doc["signals"]["signals"])
    assert_scene_round_trips(scene, d)


@SETTINGS
@given(doc=mutated_scene_documents())
def test_mutated_scene_loads_and_round_trips_or_is_refused_with_the_documented_error(
        tmp_path, doc):
    """Missing keys, wrong types, strings for numbers, repeated elements: the scene either
    loads and round-trips or is refused with DataError whose message starts with the
    file; nothing else escapes."""
    d = fresh_dir(tmp_path, "scene")
    p = d / "scene.json"
    p.write_text(json.dumps(doc))
    scene = read_scene_or_refuse(p)
    if scene is not None:
        assert_scene_round_trips(scene, d)


JSON_VALUES = st.recursive(st.none() | st.booleans() | st.floats() | st.text(max_size=5),
                           lambda c: st.lists(c, max_size=4)
                           | st.dictionaries(st.text(max_size=5), c, max_size=4), max_leaves=12)
MAP_KEYS = st.sampled_from(["scene_id", "roi", "orientation_deg", "curbs", "crosswalks",
                            "corners"])


@SETTINGS
@given(text=st.one_of(
    st.text(max_size=200), JSON_VALUES.map(json.dumps),
    st.fixed_dictionaries({"format": st.just("bayes_casnsc.scene/1"),
                           "map": st.dictionaries(MAP_KEYS, JSON_VALUES),
                           "signals": JSON_VALUES}).map(json.dumps)))
def test_arbitrary_json_or_text_is_a_scene_or_refused(tmp_path, text):
    """Any text, or any JSON value, is refused with DataError naming the file (or is a
    scene, which then round-trips)."""
    d = fresh_dir(tmp_path, "json")
    p = d / "scene.json"
    p.write_text(text, encoding="utf-8", errors="surrogatepass")  # surrogates: not UTF-8
    scene = read_scene_or_refuse(p)
    if scene is not None:
        assert_scene_round_trips(scene, d)
