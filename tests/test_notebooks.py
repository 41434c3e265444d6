"""Execute the notebooks with the small-size switch (``CI`` set), as gpytorch and Pyro do."""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path, monkeypatch, tmp_path):
    monkeypatch.setenv("CI", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors


def _execute_script():
    """``notebooks/execute.py`` as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "execute_notebooks", Path(__file__).parents[1] / "notebooks" / "execute.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _write(path, *cells):
    nb = nbformat.v4.new_notebook(cells=list(cells))
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nbformat.write(nb, path)
    return path


def test_check_lists_the_notebooks_with_unexecuted_code_cells(tmp_path, capsys):
    ex = _execute_script()
    v4 = nbformat.v4
    _write(tmp_path / "01_done.ipynb", v4.new_markdown_cell("# done"),
           v4.new_code_cell("print('hi')", execution_count=1,
                            outputs=[v4.new_output("stream", name="stdout", text="hi\n")]),
           v4.new_code_cell("x = 1", execution_count=2),  # executed, prints nothing
           v4.new_code_cell(""))  # no source: nothing to execute
    _write(tmp_path / "02_todo.ipynb", v4.new_code_cell("import os"),
           v4.new_code_cell("print(os.sep)"))
    _write(tmp_path / "03_error.ipynb", v4.new_code_cell("1 / 0", execution_count=1, outputs=[
        v4.new_output("error", ename="ZeroDivisionError", evalue="division by zero",
                      traceback=[])]))
    assert ex.main(["--check", "--dir", str(tmp_path)]) == 1
    out = capsys.readouterr()
    assert out.out.splitlines() == ["02_todo.ipynb: not executed: code cells 1, 2",
                                    "03_error.ipynb: error output: code cell 1"]
    assert "2 of 3 notebooks are not fully executed" in out.err
    assert ex.main(["--check", "--dir", str(tmp_path), "--only", "01"]) == 0
    assert "all 1 notebooks have outputs" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        ex.main(["--check", "--dir", str(tmp_path), "--only", "09_nope"])
    assert exc.value.code == 2
    assert "--only 09_nope: no such notebook; available: 01_done" in capsys.readouterr().err


def test_the_committed_notebooks_are_executed(capsys):
    """The notebooks are committed with their full-size outputs (a reader on the web sees
    every figure): a notebook saved without them fails here."""
    assert _execute_script().main(["--check"]) == 0, capsys.readouterr().out


@pytest.mark.slow
def test_execute_writes_back_only_a_complete_run_without_the_ci_switch(tmp_path, monkeypatch,
                                                                       capsys):
    ex = _execute_script()
    v4 = nbformat.v4
    monkeypatch.setenv("CI", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    good = _write(tmp_path / "01_good.ipynb", v4.new_code_cell(
        "import os\nprint('CI' in os.environ, os.environ['MPLBACKEND'], os.getcwd())"))
    bad = _write(tmp_path / "02_bad.ipynb", v4.new_code_cell("print(1)"),
                 v4.new_code_cell("raise RuntimeError('boom')"))
    before = bad.read_bytes()
    assert ex.main(["--dir", str(tmp_path), "--timeout", "120"]) == 1
    out = capsys.readouterr()
    assert "[1/2] 01_good.ipynb: executed in" in out.out
    assert "[2/2] 02_bad.ipynb: FAILED" in out.err and "boom" in out.err
    assert bad.read_bytes() == before  # the failed run left the file as it was
    assert not list(tmp_path.glob(".*.tmp"))
    nb = nbformat.read(good, as_version=4)
    assert nb.cells[0].outputs[0]["text"].split() == [
        "False", "module://matplotlib_inline.backend_inline", str(tmp_path)]
    assert ex.main(["--check", "--dir", str(tmp_path), "--only", "01"]) == 0
