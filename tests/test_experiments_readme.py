"""experiments/README.md is generated from the result JSONs by experiments/make_readme.py."""

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "experiments" / "make_readme.py"
RESULTS = REPO / "experiments" / "results"
FIGURES = REPO / "experiments" / "figures"
COMMITTED = REPO / "experiments" / "README.md"


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120)


@pytest.fixture(scope="module")
def make_readme():
    spec = importlib.util.spec_from_file_location("make_readme", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_readme_equals_regenerated(tmp_path):
    out = tmp_path / "README.md"
    res = run("--out", str(out))
    assert res.returncode == 0, res.stderr
    assert out.read_text(encoding="utf-8") == COMMITTED.read_text(encoding="utf-8"), (
        "experiments/README.md is out of date: run `python experiments/make_readme.py`")


def test_check_passes_on_committed_file():
    res = run("--check")
    assert res.returncode == 0, res.stderr


def test_generation_is_deterministic(make_readme):
    inputs = make_readme.load_inputs(RESULTS, FIGURES)
    assert make_readme.render(inputs) == make_readme.render(make_readme.load_inputs(RESULTS,
                                                                                    FIGURES))


def test_generated_file_says_so():
    first = COMMITTED.read_text(encoding="utf-8").splitlines()[0]
    assert "make_readme.py" in first and "do not edit by hand" in first


def test_check_reports_a_stale_file(tmp_path):
    stale = tmp_path / "README.md"
    stale.write_text(COMMITTED.read_text(encoding="utf-8").replace("63.9", "99.9"),
                     encoding="utf-8")
    res = run("--check", "--out", str(stale))
    assert res.returncode == 1
    assert "out of date" in res.stderr and "make_readme.py" in res.stderr


def _results_copy(tmp_path: Path) -> Path:
    d = tmp_path / "results"
    shutil.copytree(RESULTS, d)
    return d


def test_malformed_json_fails_clearly(tmp_path):
    results = _results_copy(tmp_path)
    (results / "broken.json").write_text('{"dataset": "x", "rows": [', encoding="utf-8")
    out = tmp_path / "README.md"
    res = run("--results", str(results), "--out", str(out))
    assert res.returncode != 0
    assert "broken.json" in res.stderr and "not valid JSON" in res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists()


def test_table_without_a_metric_fails_clearly(tmp_path):
    results = _results_copy(tmp_path)
    path = results / "synthetic_table1.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    next(r for r in data["rows"] if r["method"] == "ASNSC").pop("nll")
    path.write_text(json.dumps(data), encoding="utf-8")
    res = run("--results", str(results), "--out", str(tmp_path / "README.md"))
    assert res.returncode != 0
    assert "synthetic_table1.json" in res.stderr and "'nll'" in res.stderr
    assert "ASNSC" in res.stderr and "Traceback" not in res.stderr


def test_empty_results_folder_fails_clearly(tmp_path):
    res = run("--results", str(tmp_path), "--out", str(tmp_path / "README.md"))
    assert res.returncode != 0 and "no *.json" in res.stderr


def test_top_level_readme_headline_matches_results(make_readme):
    """The headline table of README.md is the synthetic Table I, as make_readme formats it."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert make_readme.headline_table(RESULTS) in readme
    assert "\npython -m pytest -q\n" in readme


def test_current_row_follows_each_change_of_the_defaults(make_readme):
    """Known answers: a row holds for the current defaults when it was measured with them, or
    when no later change reaches it; rows without a stamp predate every change."""
    first, second = (c[0] for c in make_readme.DEFAULT_CHANGES)
    cur = make_readme.current_row
    assert cur({"method": "B-CASNSC-3 CV mean", "defaults": second}, second)
    assert not cur({"method": "B-CASNSC-3 CV mean", "defaults": first}, second)
    assert cur({"method": "B-CASNSC-3 mean speed", "defaults": first}, second)
    assert cur({"method": "CVM"}, second)
    assert not cur({"method": "B-CASNSC-3 chord speed"}, second)  # the first change reaches it
    assert cur({"method": "B-CASNSC-3 chord speed", "defaults": first}, second)
    assert not cur({"method": "B-CASNSC-3 motion-only behaviours", "defaults": first}, second)
    assert cur({"method": "B-CASNSC-3 motion-only behaviours"}, first)
