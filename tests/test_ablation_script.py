"""``experiments/ablation.py --rows``: merging new rows into a result file (no fits)."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[1] / "experiments" / "ablation.py"


@pytest.fixture(scope="module")
def ablation():
    spec = importlib.util.spec_from_file_location("ablation", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("ablation", mod)
    spec.loader.exec_module(mod)
    return mod


def _table(rows, n_cases=3):
    return {"dataset": "d", "protocol": "sliding", "n_cases": n_cases, "folds": 5, "seed": 0,
            "rows": [{"method": m, "accuracy_pct": v} for m, v in rows]}


def test_new_rows_replace_old_ones_and_are_stamped(ablation, tmp_path):
    path = tmp_path / "t.json"
    path.write_text(json.dumps(_table([("CVM", 1.0), ("A", 2.0), ("Gone", 3.0), ("B", 4.0)])))
    merged = ablation._merged(_table([("CVM", 1.0), ("B", 5.0), ("C", 6.0)]), path,
                              ["CVM", "A", "C", "B"])
    rows = {r["method"]: r for r in merged["rows"]}
    assert [r["method"] for r in merged["rows"]] == ["CVM", "A", "C", "B"]  # "Gone" dropped
    assert rows["B"]["accuracy_pct"] == 5.0 and rows["A"]["accuracy_pct"] == 2.0
    assert rows["B"]["defaults"] == rows["C"]["defaults"] == ablation.DEFAULTS
    assert "defaults" not in rows["A"]  # kept as measured, not restamped


def test_rows_of_other_cases_are_refused(ablation, tmp_path):
    path = tmp_path / "t.json"
    path.write_text(json.dumps(_table([("CVM", 1.0)], n_cases=4)))
    with pytest.raises(SystemExit, match="n_cases"):
        ablation._merged(_table([("CVM", 1.0)]), path, ["CVM"])
