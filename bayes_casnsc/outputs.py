"""Result folders: atomic writes and the ``run.json`` manifest of a command.

Every file a command writes goes to a temporary name in the same folder and is renamed when
complete (:func:`write_atomic`, ``os.replace``), so an interrupted run never leaves half a
file or a new JSON beside an old Markdown. :class:`RunFolder` checks that the output folder
is a writable directory *before* any computation, refuses a second run into a folder whose
``run.json`` says another live process is running there, and keeps ``run.json`` up to date:
the command, its arguments, the seed, the package version, start and end times, the status
(``running``, ``complete``, ``failed``, ``interrupted``) and the files written.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from .exceptions import DataError

__all__ = ["write_atomic", "RunFolder", "MANIFEST"]

#: The manifest's file name.
MANIFEST = "run.json"


def write_atomic(path: str | os.PathLike, data: str | bytes | Callable[[Path], None]) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    ``data`` is text, bytes, or a callable that writes the temporary path it is given (e.g.
    ``lambda p: fig.savefig(p, format="png")``).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        if callable(data):
            data(Path(tmp))
        elif isinstance(data, bytes):
            Path(tmp).write_bytes(data)
        else:
            Path(tmp).write_text(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a plain write would not
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, ValueError, TypeError):
        return False
    return True


class RunFolder:
    """The output folder of one command run (a context manager).

    Parameters
    ----------
    path : the folder (created when missing)
    command : str, e.g. ``"reproduce"``
    arguments : mapping of the command's arguments (JSON-serialisable values)

    On entry the folder is checked (a directory, writable, no live run in it) and
    ``run.json`` is written with status ``running``; on exit the status becomes ``complete``,
    ``failed`` (with the error) or ``interrupted``. :meth:`write` writes a file atomically and
    records it.
    """

    def __init__(self, path: str | os.PathLike, command: str, arguments: Mapping[str, Any]):
        self.path = Path(path)
        self.command = command
        self.arguments = {k: v for k, v in arguments.items() if not callable(v)}
        self.files: list[str] = []
        self._manifest: dict[str, Any] = {}

    def _check(self) -> None:
        p = self.path
        if p.exists() and not p.is_dir():
            raise DataError(f"--out {p} exists and is not a directory")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise DataError(f"--out {p}: a part of the path is a file, not a directory") from None
        except PermissionError:
            raise DataError(f"--out {p} cannot be created (permission denied)") from None
        if not os.access(p, os.W_OK | os.X_OK):
            raise DataError(f"--out {p} is not writable")
        man = p / MANIFEST
        if man.is_file():
            try:
                old = json.loads(man.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("status") == "running" and _alive(old.get("pid")) and \
                    int(old.get("pid", -1)) != os.getpid():
                raise DataError(f"--out {p}: another run (pid {old['pid']}, "
                                f"{old.get('command')}) is writing there; wait for it or "
                                "choose another folder")

    def _save(self, **changes: Any) -> None:
        from .version import __version__

        self._manifest.update(changes)
        self._manifest.update(command=self.command, arguments=self.arguments,
                              seed=self.arguments.get("seed"), version=__version__,
                              pid=os.getpid(), files=list(self.files))
        write_atomic(self.path / MANIFEST, json.dumps(self._manifest, indent=1, default=str))

    def __enter__(self) -> RunFolder:
        self._check()
        self._save(status="running", start=time.strftime("%Y-%m-%dT%H:%M:%S%z"), end=None)
        return self

    def write(self, name: str, data: str | bytes | Callable[[Path], None]) -> Path:
        """Write ``name`` in the folder atomically and record it in the manifest."""
        out = write_atomic(self.path / name, data)
        if name not in self.files:
            self.files.append(name)
        self._save()
        return out

    def __exit__(self, exc_type, exc, tb) -> bool:
        end = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        if exc_type is None:
            self._save(status="complete", end=end)
        elif issubclass(exc_type, KeyboardInterrupt):
            self._save(status="interrupted", end=end)
        else:
            self._save(status="failed", end=end, error=f"{exc_type.__name__}: {exc}")
        return False
