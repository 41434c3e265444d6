"""Result folders: atomic writes and the run manifest."""

import json
import os

import pytest

from bayes_casnsc.exceptions import DataError
from bayes_casnsc.outputs import MANIFEST, RunFolder, write_atomic


def test_write_atomic_replaces_whole_files_and_leaves_no_temporary(tmp_path):
    p = tmp_path / "a.json"
    write_atomic(p, "old")
    write_atomic(p, b"new")
    assert p.read_text() == "new"

    def broken(path):
        path.write_text("half")
        raise RuntimeError("interrupted while writing")

    with pytest.raises(RuntimeError):
        write_atomic(p, broken)
    assert p.read_text() == "new"  # the previous complete file
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.json"]


def test_run_folder_manifest_records_status_and_files(tmp_path):
    out = tmp_path / "run"
    with RunFolder(out, "reproduce", {"seed": 3, "data": "synthetic"}) as run:
        assert json.loads((out / MANIFEST).read_text())["status"] == "running"
        run.write("table1.json", "{}")
    man = json.loads((out / MANIFEST).read_text())
    assert man["status"] == "complete" and man["files"] == ["table1.json"]
    assert man["seed"] == 3 and man["arguments"]["data"] == "synthetic" and man["end"]
    with pytest.raises(ValueError, match="boom"):
        with RunFolder(out, "reproduce", {}):
            raise ValueError("boom")
    man = json.loads((out / MANIFEST).read_text())
    assert man["status"] == "failed" and "boom" in man["error"]
    with pytest.raises(KeyboardInterrupt):
        with RunFolder(out, "reproduce", {}):
            raise KeyboardInterrupt
    assert json.loads((out / MANIFEST).read_text())["status"] == "interrupted"


def test_run_folder_refuses_bad_folders_and_a_live_run(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(DataError, match="is not a directory"):
        RunFolder(f, "reproduce", {}).__enter__()
    with pytest.raises(DataError, match="is a file"):
        RunFolder(f / "sub", "reproduce", {}).__enter__()
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / MANIFEST).write_text(json.dumps({"status": "running", "pid": os.getppid(),
                                             "command": "reproduce"}))
    with pytest.raises(DataError, match="another run"):
        RunFolder(busy, "reproduce", {}).__enter__()
    # a manifest left by a process that is gone does not block
    (busy / MANIFEST).write_text(json.dumps({"status": "running", "pid": 2 ** 22 + 12345}))
    with RunFolder(busy, "reproduce", {}):
        pass


def test_write_atomic_gives_the_permissions_of_a_plain_write(tmp_path):
    plain, atomic = tmp_path / "plain.txt", tmp_path / "atomic.txt"
    plain.write_text("x")
    write_atomic(atomic, "x")
    assert (atomic.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777)
