"""The corpus of mistaken inputs of issue 12, one small file per case.

Each case writes its file into ``tmp_path`` (nothing is shipped), passes it through the entry
point a user would call (``read_tracks_csv``, ``load_data_spec``, ``read_scene_json``,
``CASNSC.load``, ``CASNSC.fit`` or the command line) and states the outcome: the error type
and a fragment of its message, or the result. The issue's rule is that every case ends as a
clear error or a correct result, never a traceback or a silent wrong result; a case that
regresses to either fails here.
"""

from __future__ import annotations

import copy
import gzip
import json
import pickle
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from bayes_casnsc import CASNSC
from bayes_casnsc.cli import EXIT_ERROR, main
from bayes_casnsc.data.io import read_scene_json, read_tracks_csv
from bayes_casnsc.data.spec import load_data_spec
from bayes_casnsc.data.synthetic import build_scene
from bayes_casnsc.exceptions import DataError, ParameterError
from bayes_casnsc.scene import SignalTimeline

#: The fit sizes of the cases that fit a model: as small as a fit gets.
TINY_FIT = dict(n_atoms=4, gp_iters=2, dict_max_iter=5, progress=False)
HEADER = "track_id,t,x,y"


# ------------------------------------------------------------------ outcomes
@dataclass(frozen=True)
class Refused:
    """The call raises ``error`` with ``fragment`` (a regular expression) in its message."""

    error: type
    fragment: str
    #: further checks, given the case's file (what the refusal must not have done)
    also: Callable[[Path], None] | None = None


@dataclass(frozen=True)
class Gives:
    """The call returns a result for which ``check`` is true (``what`` says what it checks)."""

    what: str
    check: Callable[[Any], bool]
    also: Callable[[Path], None] | None = None


@dataclass(frozen=True)
class Exits:
    """The command line returns ``code`` and, for an error, writes one line on stderr that
    holds ``fragment`` (a regular expression) and no traceback."""

    code: int
    fragment: str = ""
    #: further checks, given the case's file (what a run wrote)
    also: Callable[[Path], None] | None = None


# ------------------------------------------------------------------ writers
def walk_rows(n_tracks: int = 6, n: int = 100, dt: float = 0.1, t_scale: float = 1.0,
              outlier: tuple[int, int] | None = None) -> list[str]:
    """CSV rows of ``n_tracks`` pedestrians walking arcs at 1.3 m/s (radius 8 m, so that a
    constant-velocity prediction is wrong by metres), sampled every ``dt`` s, times
    multiplied by ``t_scale``; ``outlier=(track, row)`` puts x = 1e9 there."""
    rows = []
    for i in range(n_tracks):
        t = np.arange(n) * dt
        ang = 1.3 * t / 8.0 + i
        xy = 8.0 * np.c_[np.cos(ang), np.sin(ang)] + [3.0 * i, 0.0]
        if outlier is not None and outlier[0] == i:
            xy[outlier[1], 0] = 1e9
        rows += [f"w{i},{float(tk) * t_scale!r},{float(x)!r},{float(y)!r}"
                 for tk, (x, y) in zip(t, xy)]
    return rows


def csv_file(name: str, rows: list[str], header: str = HEADER) -> Callable[[Path], Path]:
    def write(tmp: Path) -> Path:
        p = tmp / name
        p.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
        return p
    return write


def csv_bom(tmp: Path) -> Path:
    p = tmp / "bom.csv"
    p.write_text("\ufeff" + "\n".join([HEADER, *walk_rows()]) + "\n", encoding="utf-8")
    return p


def csv_gz(name: str) -> Callable[[Path], Path]:
    def write(tmp: Path) -> Path:
        p = tmp / name
        p.write_bytes(gzip.compress(("\n".join([HEADER, *walk_rows()]) + "\n").encode()))
        return p
    return write


def csv_truncated_gz(tmp: Path) -> Path:
    p = tmp / "cut.csv.gz"
    p.write_bytes(gzip.compress(("\n".join([HEADER, *walk_rows()]) + "\n").encode())[:500])
    return p


def scene_doc() -> dict:
    """A valid scene document: the synthetic intersection with the signals P1, P2."""
    signals = SignalTimeline({"P1": [(0.0, "red"), (30.0, "green")],
                              "P2": [(0.0, "green"), (30.0, "red")]}, t_end=60.0)
    return build_scene(signals=signals).to_dict()


def scene_file(name: str, mutate: Callable[[dict], None]) -> Callable[[Path], Path]:
    """The scene document changed by ``mutate``, and valid tracks beside it (``tracks.csv``,
    for the command line)."""
    def write(tmp: Path) -> Path:
        d = copy.deepcopy(scene_doc())
        mutate(d)
        p = tmp / name
        p.write_text(json.dumps(d))
        csv_file("tracks.csv", walk_rows())(tmp)
        return p
    return write


def curb_as_list(d: dict) -> None:
    d["map"]["curbs"][0] = d["map"]["curbs"][0]["points"]  # the points without the object


def non_numeric_point(d: dict) -> None:
    d["map"]["curbs"][0]["points"][1] = ["12.5", "north"]


def bowtie_zone(d: dict) -> None:
    z = d["map"]["corners"][0]["zone"]
    z[0], z[1] = z[1], z[0]  # two corners swapped: the outline crosses itself


def unknown_signal(d: dict) -> None:
    d["map"]["crosswalks"][0]["signal"] = "P9"


def signals_as_list(d: dict) -> None:
    d["signals"]["signals"] = [d["signals"]["signals"]["P1"]]


def nan_t_end(d: dict) -> None:
    d["signals"]["t_end"] = float("nan")  # json writes NaN, which json reads


def empty_roi(d: dict) -> None:
    x0, y0 = d["map"]["roi"][:2]
    d["map"]["roi"] = [x0, y0, x0, y0]


@pytest.fixture(scope="module")
def tiny_model_file(tmp_path_factory) -> Path:
    """A saved tiny model, fitted once for the cases that break one."""
    tmp = tmp_path_factory.mktemp("model")
    tracks = read_tracks_csv(csv_file("fit.csv", walk_rows(n_tracks=12))(tmp))
    return CASNSC(feature_set="asnsc", **TINY_FIT).fit(tracks).save(tmp / "model.pt")


def model_without(key: str) -> Callable[[Path], Path]:
    def write(tmp: Path, model_file: Path) -> Path:
        state = torch.load(model_file, weights_only=True)
        del state[key]
        p = tmp / f"no_{key}.pt"
        torch.save(state, p)
        return p
    write.needs_model = True  # called with the tiny_model_file fixture
    return write


def random_bytes(tmp: Path) -> Path:
    p = tmp / "random.pt"
    p.write_bytes(np.random.default_rng(0).bytes(4096))
    return p


def plain_pickle(tmp: Path) -> Path:
    p = tmp / "pickle.pt"
    p.write_bytes(pickle.dumps({"format": "bayes_casnsc.model/1", "gps": {}}))
    return p


class _Crafted:
    """A pickle that would create a file when unpickled (code execution)."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def crafted_pickle(tmp: Path) -> Path:
    p = tmp / "crafted.pt"
    torch.save({"format": "bayes_casnsc.model/1", "x": _Crafted(tmp / "PWNED")}, p)
    return p


def a_file(tmp: Path) -> Path:
    p = tmp / "taken"
    p.write_text("not a folder")
    return p


def no_file(tmp: Path) -> Path:
    return tmp / "unused"


# ------------------------------------------------------------------ calls
def read(path: Path) -> Any:
    return read_tracks_csv(path)


def read_ms(path: Path) -> Any:
    return read_tracks_csv(path, time_unit="ms")


def spec(path: Path) -> Any:
    return load_data_spec(f"csv:{path}")


def read_scene(path: Path) -> Any:
    return read_scene_json(path)


def load_model(path: Path) -> Any:
    return CASNSC.load(path)


def fit_tiny(path: Path) -> Any:
    return CASNSC(feature_set="asnsc", **TINY_FIT).fit(read_tracks_csv(path))


def cli(*argv: str) -> Callable[[Path], int]:
    """``main([...])`` with ``{path}`` in ``argv`` replaced by the case's file, ``{dir}`` by
    its folder and ``{out}`` by a fresh folder beside it."""
    def call(path: Path) -> int:
        return main([a.format(path=path, dir=path.parent, out=path.parent / "out")
                     for a in argv])
    return call


REPRODUCE_CSV = ("reproduce", "--data", "csv:{path}", "--protocol", "sliding", "--methods",
                 "CVM", "--folds", "2", "--no-figures", "--no-progress", "--out", "{out}")
SMALL = "synthetic:n_train=30,n_test=10"


def _dt(tracks) -> float:
    return float(np.median(np.concatenate([np.diff(tr.t) for tr in tracks])))


def cvm_on_seconds_long_windows(path: Path) -> None:
    """Before the unit could be given, CVM scored 0.00 m on windows a few ms long."""
    table = json.loads((path.parent / "out" / "table1.json").read_text())
    row = table["rows"][0]
    assert table["n_cases"] == 6 * 3  # 9.9 s tracks: windows at t = 2.5, 3.5 and 4.5 s
    assert row["method"] == "CVM" and row["ade_m"] > 0.1, row  # arcs: metres off


def same_as_plain_csv(path: Path) -> None:
    plain = read_tracks_csv(csv_file("plain.csv", walk_rows())(path.parent))
    assert all(np.array_equal(a.xy, b.xy) for a, b in zip(plain, read(path)))


def no_code_ran(path: Path) -> None:
    assert not (path.parent / "PWNED").exists()


# ------------------------------------------------------------------ the corpus
#: ``(case, writer, call, expected)``: one row per mistaken input of issue 12.
CASES = [
    # units (item 1)
    ("t_in_milliseconds", csv_file("ms.csv", walk_rows(t_scale=1000.0)), read,
     Refused(DataError, r"t looks like milliseconds: median sampling interval 100;.*"
                        r"--time-unit ms")),
    ("t_in_milliseconds_declared", csv_file("ms.csv", walk_rows(t_scale=1000.0)), read_ms,
     Gives("median dt 0.1 s, 6 tracks", lambda ts: len(ts) == 6 and np.isclose(_dt(ts), 0.1))),
    ("t_in_milliseconds_cli", csv_file("ms.csv", walk_rows(t_scale=1000.0)),
     cli(*REPRODUCE_CSV), Exits(EXIT_ERROR, r"t looks like milliseconds.*--time-unit ms")),
    ("t_in_milliseconds_cli_time_unit", csv_file("ms.csv", walk_rows(t_scale=1000.0)),
     cli(*REPRODUCE_CSV, "--time-unit", "ms"), Exits(0, also=cvm_on_seconds_long_windows)),
    # real files vary (item 5)
    ("utf8_bom_header", csv_bom, spec,
     Gives("the 6 tracks", lambda d: d.tracks.ids == [f"w{i}" for i in range(6)])),
    ("gzip_csv", csv_gz("tracks.csv.gz"), read,
     Gives("6 tracks of 100 samples", lambda ts: [len(t) for t in ts] == [100] * 6,
           also=same_as_plain_csv)),
    ("gzip_csv_named_csv", csv_gz("tracks.csv"), read,
     Refused(DataError, r"tracks\.csv: not UTF-8 text \(a compressed file should end in \.gz")),
    ("repeated_column", csv_file("twice.csv", [r + ",0.0" for r in walk_rows()],
                                 header=HEADER + ",x"), read,
     Refused(DataError, r"twice\.csv: column 'x' appears twice in the header")),
    ("row_without_its_trailing_extra_column",
     csv_file("note.csv", [r + ",ok" for r in walk_rows()[:-1]] + walk_rows()[-1:],
              header=HEADER + ",note"), read,
     Gives("6 tracks of 100 samples", lambda ts: [len(t) for t in ts] == [100] * 6)),
    ("row_without_a_value", csv_file("short.csv", walk_rows()[:20] + ["w0,2.0,1.0"]), read,
     Refused(DataError, r"short\.csv:22: 3 fields, the header has 4")),
    ("field_over_the_csv_limit", csv_file("huge.csv", walk_rows()[:5] + [
        'w0,9.0,1.0,1.0,"' + "x" * 200_000 + '"']), read,
     Refused(DataError, r"huge\.csv:7: not CSV \(field larger than field limit")),
    ("truncated_gzip", csv_truncated_gz, read,
     Refused(DataError, r"cut\.csv\.gz: not a complete gzip file")),
    ("missing_column", csv_file("nocol.csv", [r.rsplit(",", 1)[0] for r in walk_rows()],
                                header="track_id,t,x"), read,
     Refused(DataError, r"nocol\.csv: missing column\(s\) \['y'\]")),
    ("non_numeric_value", csv_file("junk.csv", walk_rows()[:3] + ["", "w0,0.3,1.5,oops"]
                                   + walk_rows()[4:]), read,
     Refused(DataError, r"junk\.csv:6: non-numeric value in row .*'oops'")),
    ("track_of_one_sample", csv_file("one.csv", walk_rows() + ["solo,0.0,1.0,1.0"]), read,
     Refused(DataError, r"one\.csv: track 'solo': needs at least 2 samples, got 1 \(line 602\)")),
    ("duplicate_timestamps", csv_file("dup.csv", walk_rows() + ["w0,0.5,9.0,9.0"]), read,
     Refused(DataError, r"dup\.csv: track 'w0' has duplicate times t = 0\.5 s on lines 7 and "
                        r"602")),
    ("nan_coordinates", csv_file("nan.csv", walk_rows()[:10] + ["w0,1.0,nan,0.0"]
                                 + walk_rows()[11:]), read,
     Refused(DataError, r"nan\.csv:12: non-finite value .*track 'w0'")),
    # large coordinates (item 6): read, then refused when fitted
    ("single_outlier_coordinate", csv_file("outlier.csv", walk_rows(outlier=(3, 12))), fit_tiny,
     Refused(DataError, r"track 'w3', row 12 of its samples \(t = 1\.2 s\): position \(1e\+09,"
                        r".*a mistyped coordinate")),
    # scene files (items 5 and 8)
    ("scene_curb_as_list", scene_file("curb.json", curb_as_list), read_scene,
     Refused(DataError, r"curb\.json: scene map JSON: curbs\[0\] must be an object with the "
                        r"fields \['id', 'points'\], got list")),
    ("scene_non_numeric_point", scene_file("point.json", non_numeric_point), read_scene,
     Refused(DataError, r"point\.json: curb 'NE_l': points must be numeric")),
    ("scene_self_intersecting_zone", scene_file("zone.json", bowtie_zone), read_scene,
     Refused(DataError, r"zone\.json: corner 'NE': its zone is not a simple polygon")),
    ("scene_unknown_signal", scene_file("signal.json", unknown_signal), read_scene,
     Refused(DataError, r"signal\.json: crosswalk 'E' names signal 'P9', which the signal "
                        r"timeline lacks")),
    ("scene_signals_as_list", scene_file("siglist.json", signals_as_list), read_scene,
     Refused(DataError, r"siglist\.json: signal timeline JSON needs a 'signals' object")),
    ("scene_nan_t_end", scene_file("tend.json", nan_t_end), read_scene,
     Refused(DataError, r"tend\.json: signal timeline JSON: t_end must be a number or null")),
    ("scene_empty_roi", scene_file("roi.json", empty_roi), read_scene,
     Refused(DataError, r"roi\.json: roi must be \(xmin, ymin, xmax, ymax\) with xmin<xmax")),
    ("scene_curb_as_list_cli", scene_file("curb.json", curb_as_list),
     cli("reproduce", "--data", "csv:{dir}/tracks.csv", "--scene", "{path}", "--out",
         "{out}"),
     Exits(EXIT_ERROR, r"curb\.json: scene map JSON: curbs\[0\] must be an object")),
    # model files (items 3 and 5)
    ("model_random_bytes", random_bytes, load_model,
     Refused(DataError, r"random\.pt is not a bayes_casnsc model file")),
    pytest.param("model_plain_pickle", plain_pickle, load_model,
                 Refused(DataError, r"pickle\.pt is not a bayes_casnsc model file"),
                 marks=pytest.mark.filterwarnings("ignore:Detected pickle protocol")),
    ("model_crafted_pickle", crafted_pickle, load_model,
     Refused(DataError, r"crafted\.pt is not a bayes_casnsc model file", also=no_code_ran)),
    ("model_missing_key", model_without("gps"), load_model,
     Refused(DataError, r"no_gps\.pt is not a complete bayes_casnsc model file \(it lacks "
                        r"'gps'\)")),
    ("model_missing_key_cli", model_without("gps"), cli("info", "{path}"),
     Exits(EXIT_ERROR, r"no_gps\.pt is not a complete bayes_casnsc model file")),
    # --out and options (items 4 and 5)
    ("out_is_a_file", a_file, cli("reproduce", "--data", SMALL, "--quick", "--out", "{path}"),
     Exits(EXIT_ERROR, r"--out .*taken exists and is not a directory")),
    ("out_under_a_file", a_file,
     cli("reproduce", "--data", SMALL, "--quick", "--out", "{path}/sub"),
     Exits(EXIT_ERROR, r"--out .*taken/sub: a part of the path is a file")),
    ("max_cases_per_fold_negative", no_file,
     cli("reproduce", "--data", SMALL, "--max-cases-per-fold", "-1", "--out", "{out}"),
     Exits(EXIT_ERROR, r"--max-cases-per-fold must be >= 1, got -1")),
]


def _name(case) -> str:
    return case.values[0] if hasattr(case, "values") else case[0]


@pytest.mark.parametrize("case, writer, call, expected", CASES, ids=[_name(c) for c in CASES])
def test_mistaken_input_gives_a_clear_error_or_a_correct_result(case, writer, call, expected,
                                                                 tmp_path, capsys, request):
    """Each mistaken input of the issue's corpus ends as its stated outcome: a refusal of
    the documented type naming the file, track or row, a one-line command-line error with
    the documented exit code, or the correct result."""
    if getattr(writer, "needs_model", False):
        path = writer(tmp_path, request.getfixturevalue("tiny_model_file"))
    else:
        path = writer(tmp_path)
    capsys.readouterr()  # what writing the case printed (a fit's messages) is not checked
    if isinstance(expected, Refused):
        with pytest.raises(expected.error, match=expected.fragment):
            call(path)
    elif isinstance(expected, Gives):
        result = call(path)
        assert expected.check(result), f"{case}: expected {expected.what}, got {result!r}"
    else:
        code = call(path)
        err = capsys.readouterr().err
        assert code == expected.code, err
        if expected.code:
            assert "Traceback" not in err and err.count("\n") == 1, err
            assert re.search(expected.fragment, err), err
    if expected.also is not None:
        expected.also(path)


def test_corpus_names_every_case_once():
    """The table's case names are its test ids: two rows of one name would hide one."""
    names = [_name(c) for c in CASES]
    assert len(names) == len(set(names))


def test_parameter_error_is_the_documented_type_of_a_bad_time_unit(tmp_path):
    """A unit other than s and ms is a wrong parameter, not bad data."""
    with pytest.raises(ParameterError, match="time_unit must be one of"):
        read_tracks_csv(csv_file("t.csv", walk_rows())(tmp_path), time_unit="h")


def test_the_valid_scene_of_the_corpus_loads(tmp_path):
    """The scene cases mutate one valid document; unmutated, it must load (else they would
    refuse it for another reason than their own)."""
    scene = read_scene_json(scene_file("ok.json", lambda d: None)(tmp_path))
    assert sorted(scene.signals.signal_ids) == ["P1", "P2"] and len(scene.map.corners) == 4


def test_the_valid_tracks_of_the_corpus_load(tmp_path):
    """Likewise for the CSV cases: the unmutated rows are plausible walking tracks."""
    tracks = read_tracks_csv(csv_file("ok.csv", walk_rows(n_tracks=12))(tmp_path))
    assert len(tracks) == 12 and np.isclose(_dt(tracks), 0.1)

