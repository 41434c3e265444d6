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


def _tables(out):
    return (out / "table1.json").read_bytes(), (out / "table1.md").read_bytes()


def _manifest(out) -> dict:
    try:
        return json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):  # not there yet
        return {}


@pytest.mark.slow
def test_interrupted_reproduce_keeps_the_previous_results_and_marks_the_folder(tmp_path):
    """Ctrl-C during a ``reproduce`` into a folder that holds a complete earlier run (issue
    12, item 4): the process exits 130 with one line on stderr, ``run.json`` says
    ``interrupted`` (the folder is marked incomplete), no temporary file is left, and the
    earlier ``table1.json`` and ``table1.md`` are still there byte for byte: never a new
    JSON beside an old Markdown."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "bayes_casnsc.cli", "reproduce", "--data",
           "synthetic:n_train=30,n_test=10", "--quick", "--folds", "2", "--no-progress",
           "--out", str(out)]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    first = subprocess.run(cmd + ["--methods", "CVM", "--no-figures"], env=env,
                           capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert _manifest(out)["status"] == "complete"
    old_json, old_md = _tables(out)

    # SIGINT is ignored by a child whose parent ignores it (a background job): restore it
    proc = subprocess.Popen(cmd + ["--methods", "CVM,ASNSC"], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while not (_manifest(out).get("pid") == proc.pid
                   and _manifest(out).get("status") == "running"):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the new run never started"
            time.sleep(0.05)
        time.sleep(0.5)  # into the computation
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines() == ["bayes-casnsc: interrupted"]
    man = _manifest(out)
    assert man["pid"] == proc.pid and man["status"] == "interrupted" and man["end"]
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    assert "table1.json" not in man["files"], "interrupted too late to test the tables"
    assert _tables(out) == (old_json, old_md)  # the previous complete results, unmixed
