"""Re-execute the notebooks at full size and write them back with their outputs.

The notebooks are committed executed at full size, so that a reader on the web sees every
figure (as gpytorch's and Pyro's example notebooks are). The tests (``tests/test_notebooks.py``)
run them in their small-size mode, with ``CI`` in the environment (``SMOKE = "CI" in
os.environ`` in each notebook); this script runs them with ``CI`` removed from the kernel's
environment, and with ``MPLBACKEND`` removed too so that the kernel's inline backend records
the figures.

    python notebooks/execute.py                         # all of them, in order
    python notebooks/execute.py --only 03 --only 04_custom_feature_set --timeout 7200
    python notebooks/execute.py --check                 # exit 1 listing unexecuted notebooks

Each notebook runs in the ``python3`` kernel with the notebooks' folder as its working
directory (relative paths resolve as in Jupyter). An executed notebook replaces the file only
when every cell ran: it is written to a temporary file in the same folder and renamed, so a
failed or interrupted run leaves the committed notebook as it was. After a failure the other
selected notebooks still run; the exit status is then 1.

``--check`` executes nothing: it reads every notebook and lists those with a code cell that was
not executed (no execution count and no outputs; a cell that prints nothing has an execution
count but no outputs) or whose outputs hold an error. Only ``nbformat`` and ``nbclient`` (the
``dev`` extra) are needed, not the package.
"""

from __future__ import annotations

import argparse
import os
import stat
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: The kernel the notebooks run in.
KERNEL = "python3"
#: Default per-cell timeout (s) of a full-size run.
DEFAULT_TIMEOUT_S = 3600.0
#: Environment variables removed from the kernel's environment: the small-size switch of the
#: notebooks, and a backend that would keep the figures out of the outputs.
DROPPED_ENV = ("CI", "MPLBACKEND")

EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


def notebooks(folder: Path = HERE) -> list[Path]:
    """The notebooks of ``folder`` (``*.ipynb``, checkpoints excluded), sorted by name."""
    return sorted(p for p in Path(folder).glob("*.ipynb") if not p.name.startswith("."))


def select(paths: Sequence[Path], names: Sequence[str] | None) -> list[Path]:
    """The notebooks named in ``names`` (file name, stem, or the number before the first
    ``_``, e.g. ``03``), in the order of ``paths``; all of them when ``names`` is empty.

    Raises
    ------
    ValueError
        When a name matches no notebook.
    """
    if not names:
        return list(paths)

    def matches(p: Path, name: str) -> bool:
        return name in (p.name, p.stem, p.stem.split("_", 1)[0])

    unknown = [n for n in names if not any(matches(p, n) for p in paths)]
    if unknown:
        raise ValueError(f"--only {', '.join(unknown)}: no such notebook; available: "
                         f"{', '.join(p.stem for p in paths)}")
    return [p for p in paths if any(matches(p, n) for n in names)]


def kernel_env(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The kernel's environment: ``environ`` (default ``os.environ``) without
    :data:`DROPPED_ENV`."""
    environ = os.environ if environ is None else environ
    return {k: v for k, v in environ.items() if k not in DROPPED_ENV}


def write_notebook_atomic(nb, path: Path) -> None:
    """Write ``nb`` to ``path`` through a temporary file in the same folder, then rename (the
    file keeps its permissions)."""
    import nbformat

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            nbformat.write(nb, fh)
        if path.exists():
            os.chmod(tmp, stat.S_IMODE(path.stat().st_mode))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def execute_notebook(path: Path, timeout_s: float | None = DEFAULT_TIMEOUT_S,
                     kernel: str = KERNEL, environ: Mapping[str, str] | None = None) -> float:
    """Execute ``path`` in place at full size and return the wall time (s).

    Parameters
    ----------
    path : the notebook; it is replaced only when every cell ran
    timeout_s : per-cell timeout in seconds; None for none
    kernel : the kernel's name
    environ : the environment the kernel's is made from (default ``os.environ``), less
        :data:`DROPPED_ENV`

    Raises
    ------
    nbclient.exceptions.CellExecutionError, nbclient.exceptions.CellTimeoutError
        When a cell fails or runs past ``timeout_s``; the file is left as it was.
    """
    import nbclient
    import nbformat

    path = Path(path)
    t0 = time.perf_counter()
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=timeout_s, kernel_name=kernel,
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute(env=kernel_env(environ))
    write_notebook_atomic(nb, path)
    return time.perf_counter() - t0


def unexecuted_cells(nb) -> dict[str, list[int]]:
    """What is missing from an executed notebook: the code cells (numbered from 1 among the
    code cells) that were ``"not executed"`` and those with an ``"error output"``; only the
    kinds that occur are keys. Code cells without source are skipped."""
    problems: dict[str, list[int]] = {}
    code = [c for c in nb.cells if c.cell_type == "code"]
    for i, cell in enumerate(code, start=1):
        if not cell.source.strip():
            continue
        outputs = cell.get("outputs", [])
        if cell.get("execution_count") is None and not outputs:
            problems.setdefault("not executed", []).append(i)
        elif any(o.get("output_type") == "error" for o in outputs):
            problems.setdefault("error output", []).append(i)
    return problems


def check(paths: Sequence[Path]) -> dict[Path, str]:
    """The notebooks of ``paths`` that are not fully executed, each with a one-line reason
    (:func:`unexecuted_cells`; a file that cannot be read as a notebook is one too)."""
    import nbformat

    failing = {}
    for p in paths:
        try:
            nb = nbformat.read(p, as_version=4)
        except Exception as exc:  # any unreadable file is reported, not raised
            failing[p] = f"cannot be read as a notebook ({type(exc).__name__}: {exc})"
            continue
        problems = unexecuted_cells(nb)
        if problems:
            failing[p] = "; ".join(
                f"{kind}: code cell{'s' if len(cells) > 1 else ''} "
                f"{', '.join(map(str, cells))}" for kind, cells in problems.items())
    return failing


def _timeout(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected seconds >= 0 (0: none), got {text!r}")
    return value or None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="notebooks/execute.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", action="append", metavar="NAME",
                   help="run this notebook only (file name, stem or number, e.g. 03); may be "
                        "repeated (default: all)")
    p.add_argument("--timeout", type=_timeout, default=DEFAULT_TIMEOUT_S, metavar="SECONDS",
                   help=f"per-cell timeout (default {DEFAULT_TIMEOUT_S:g}; 0 for none)")
    p.add_argument("--kernel", default=KERNEL, help=f"kernel name (default {KERNEL})")
    p.add_argument("--check", action="store_true",
                   help="execute nothing; exit 1 listing the notebooks with a code cell "
                        "without outputs (not executed, or an error)")
    p.add_argument("--dir", type=Path, default=HERE,
                   help="the notebooks' folder (default: this script's)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    found = notebooks(args.dir)
    if not found:
        parser.error(f"no notebooks in {args.dir}")
    try:
        paths = select(found, args.only)
    except ValueError as exc:
        parser.error(str(exc))
    if args.check:
        failing = check(paths)
        for p, reason in failing.items():
            print(f"{p.name}: {reason}")
        if failing:
            print(f"{len(failing)} of {len(paths)} notebooks are not fully executed; run "
                  "python notebooks/execute.py", file=sys.stderr)
            return EXIT_FAILED
        print(f"all {len(paths)} notebooks have outputs for every code cell")
        return 0

    from nbclient.exceptions import CellExecutionError, CellTimeoutError

    failed = []
    t_all = time.perf_counter()
    for n, p in enumerate(paths, start=1):
        print(f"[{n}/{len(paths)}] {p.name} ...", flush=True)
        t0 = time.perf_counter()
        try:
            wall = execute_notebook(p, args.timeout, args.kernel)
        except KeyboardInterrupt:
            print(f"[{n}/{len(paths)}] {p.name}: interrupted after "
                  f"{time.perf_counter() - t0:.1f} s; the file is unchanged", file=sys.stderr)
            return EXIT_INTERRUPTED
        except (CellExecutionError, CellTimeoutError, RuntimeError, OSError) as exc:
            first = str(exc).strip().splitlines()[-1:] or [type(exc).__name__]
            print(f"[{n}/{len(paths)}] {p.name}: FAILED after {time.perf_counter() - t0:.1f} s "
                  f"({type(exc).__name__}: {first[0]}); the file is unchanged",
                  file=sys.stderr, flush=True)
            failed.append(p.name)
            continue
        print(f"[{n}/{len(paths)}] {p.name}: executed in {wall:.1f} s", flush=True)
    print(f"{len(paths) - len(failed)} of {len(paths)} notebooks executed in "
          f"{time.perf_counter() - t_all:.1f} s"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    return EXIT_FAILED if failed else 0


if __name__ == "__main__":
    sys.exit(main())
