"""Run the experiment scripts with the small-size switch (``CI`` set); all slow."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

# make_readme.py is a generator of experiments/README.md with its own test
# (test_experiments_readme.py), not an experiment that takes an output folder
SCRIPTS = sorted(p for p in (Path(__file__).parents[1] / "experiments").glob("*.py")
                 if p.name != "make_readme.py")

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_experiment_script_runs(script, tmp_path):
    env = dict(os.environ, CI="1", MPLBACKEND="Agg")
    res = subprocess.run([sys.executable, str(script), str(tmp_path / "out")], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip()
