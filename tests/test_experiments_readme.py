"""experiments/README.md is generated from the result JSONs by experiments/make_readme.py,
its prose from the templates in experiments/templates/."""

import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "experiments" / "make_readme.py"
RESULTS = REPO / "experiments" / "results"
FIGURES = REPO / "experiments" / "figures"
TEMPLATES = REPO / "experiments" / "templates"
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
    text = COMMITTED.read_text(encoding="utf-8")
    assert "| 61.3 [" in text  # B-CASNSC-3's synthetic accuracy in Table I
    stale.write_text(text.replace("| 61.3 [", "| 99.9 [", 1), encoding="utf-8")
    res = run("--check", "--out", str(stale))
    assert res.returncode == 1
    assert "out of date" in res.stderr and "make_readme.py" in res.stderr


def _results_copy(tmp_path: Path) -> Path:
    d = tmp_path / "results"
    shutil.copytree(RESULTS, d)
    return d


def test_readme_is_concise():
    assert len(COMMITTED.read_bytes()) < 40_000


def test_a_value_a_sentence_needs_fails_check_naming_it(tmp_path):
    """Known answer: without the paired differences of B-CASNSC-3 on Chongqing (which the
    results contract does not require), the sentence quoting its turning-window difference
    cannot be written; --check fails and names the value, as does a plain generation."""
    results = _results_copy(tmp_path)
    path = results / "sind_6_22_NR_1_sliding.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    next(r for r in data["rows"] if r["method"] == "B-CASNSC-3").pop("paired")
    path.write_text(json.dumps(data), encoding="utf-8")
    for args in (("--check", "--out", str(COMMITTED)), ("--out", str(tmp_path / "R.md"))):
        res = run("--results", str(results), *args)
        assert res.returncode == 2, res.stderr
        assert "missing" in res.stderr and "sind_6_22_NR_1_sliding.json" in res.stderr
        assert "B-CASNSC-3 › paired" in res.stderr and ".md.j2:" in res.stderr
        assert "Traceback" not in res.stderr
    assert not (tmp_path / "R.md").exists()


def test_a_missing_note_fails_naming_it(tmp_path):
    figures = tmp_path / "figures"
    shutil.copytree(FIGURES, figures)
    (figures / "sharpness.json").unlink()
    res = run("--figures", str(figures), "--check")
    assert res.returncode == 2 and "figures/sharpness.json (missing)" in res.stderr


def test_a_row_of_other_defaults_is_no_value_of_the_text(make_readme):
    """A row measured before today's defaults is not in the context: a sentence quoting it
    fails instead of printing it."""
    inputs = make_readme.load_inputs(RESULTS, FIGURES)
    t = make_readme.context(inputs)["T"]["abl_cq"]
    assert t["B-CASNSC-3"]["nll"] > 0
    with pytest.raises(make_readme.MissingValue, match="B-CASNSC-3 CV mean"):
        t["B-CASNSC-3 CV mean"]


def test_no_row_measured_with_other_defaults_is_shown(make_readme):
    """Every row that current_rows drops (or every row of a file it drops whole) is absent
    from the page's tables, and the page says nothing is stale."""
    text = COMMITTED.read_text(encoding="utf-8")
    inputs = make_readme.load_inputs(RESULTS, FIGURES)
    shown = set(re.findall(r"^\| ([^|]+?) \|", text, flags=re.M))
    dropped = set()
    for name, data in inputs["tables"].items():
        kept = {r["method"] for r in make_readme.current_rows(name, data)["rows"]}
        dropped |= {r["method"] for r in data["rows"]} - kept
    assert "B-CASNSC-3 CV mean" in dropped and "B-CASNSC-3 +turns" in dropped
    assert "B-CASNSC-3 -prior-mean" in shown  # current on the synthetic folds only
    # a method dropped everywhere is in no table; one current somewhere shows there only
    everywhere = {m for m in dropped if all(
        m not in {r["method"] for r in make_readme.current_rows(n, d)["rows"]}
        for n, d in inputs["tables"].items())}
    assert not everywhere & shown
    for phrase in ("not rerun since", "measured with the previous default",
                   "written before the estimator default"):
        assert phrase not in text


def test_the_earlier_files_rows_that_are_shown_equal_todays(make_readme):
    """The rows shown from files written before today's defaults are the paper's models,
    which no change reaches: their scores in the calibration run equal today's Table I."""
    cal = json.loads((RESULTS / "synthetic_calibration_table1.json").read_text("utf-8"))
    now = json.loads((RESULTS / "synthetic_table1.json").read_text("utf-8"))
    for method in make_readme.EARLIER["synthetic_calibration.json"]:
        a, b = (next(r for r in t["rows"] if r["method"] == method) for t in (cal, now))
        for key in ("accuracy_pct", "fde_m", "nll", "brier", "ece"):
            assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-12)


def _prose(template: str) -> str:
    """A template's prose: without Jinja expressions, tags and comments, code spans, links'
    targets and citations."""
    text = re.sub(r"\{\{.*?\}\}|\{%.*?%\}|\{#.*?#\}", " ", template, flags=re.S)
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"\]\([^)]*\)", "]", text)
    return re.sub(r"et al\.,?( [A-Z]+)? \d{4}", " ", text)


def test_no_number_in_the_prose_is_a_literal():
    """Every number a sentence states comes from the context: the templates' prose holds no
    digit outside names such as CASNSC-3 (known answer: the check finds a planted one)."""
    number = re.compile(r"(?<![\w\-/.])\d+(?:\.\d+)?(?![\w\-/])")
    assert number.findall(_prose("CASNSC-3 and `x=0.95` got {{ a|n(1) }}% but 63.9% once"))\
        == ["63.9"]
    templates = sorted(TEMPLATES.glob("*.md.j2"))
    assert len(templates) >= 8
    for path in templates:
        found = number.findall(_prose(path.read_text(encoding="utf-8")))
        assert not found, f"{path.name}: literal numbers {found}"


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
