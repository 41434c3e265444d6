"""The ETH/UCY pedestrian benchmarks' text format: ``frame ped_id x y`` per line.

As distributed with Social-GAN, TrajNet++ and OpenTraj: whitespace-separated numbers (tabs
or spaces, ``780.0 1.0 8.46 3.59``), one annotation per line, world coordinates in metres.
Frame numbers are video frames; the annotations are 0.4 s apart (2.5 Hz), so by default the
time step is derived from the modal frame step between a pedestrian's consecutive
annotations, ``t = 0.4 (frame - frame_0) / step``. ``fps=F`` gives the frame rate instead,
``t = (frame - frame_0) / F``.

A pedestrian's annotations are sorted by frame; a gap of more than ``max_gap_steps`` modal
steps splits the track into pieces (``<id>_a``, ``<id>_b``, ...,
:func:`~bayes_casnsc.data.tracks.piece_ids`, as for SinD). Tracks of fewer than
``min_samples`` annotations are left out with a count in the returned ``info``. There is no
scene: the ETH/UCY files carry no map or signals, so the rows that need one (CASNSC-1/2/3,
B-CASNSC-3, the ``decision`` protocol) are skipped; CVM, ASNSC and ASNSC-CV run with the
sliding protocol and any horizons (the literature's 3.2 s observed, 4.8 s predicted:
``CASNSC(obs_s=3.2, horizon_s=4.8, dt=0.4)``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..exceptions import DataError
from .tracks import Track, TrackSet, piece_ids

__all__ = ["ANNOTATION_STEP_S", "read_ethucy"]

#: Seconds between two annotations of the ETH/UCY benchmarks (2.5 Hz).
ANNOTATION_STEP_S = 0.4


def _read_file(path: Path) -> np.ndarray:
    rows = []
    with path.open(encoding="utf-8-sig") as fh:
        for line_no, line in enumerate(fh, start=1):
            parts = line.split()
            if not parts:
                continue
            if len(parts) < 4:
                raise DataError(f"{path}:{line_no}: expected 'frame ped_id x y', got {line!r}")
            try:
                rows.append([float(v) for v in parts[:4]])
            except ValueError:
                raise DataError(
                    f"{path}:{line_no}: non-numeric value in {line.strip()!r}") from None
    if not rows:
        raise DataError(f"{path}: no annotations")
    arr = np.array(rows)
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{path}: non-finite values")
    return arr


def _pieces(frames: np.ndarray, max_gap: float) -> list[slice]:
    cut = np.flatnonzero(np.diff(frames) > max_gap) + 1
    edges = np.r_[0, cut, len(frames)]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]


def read_ethucy(path: str | os.PathLike, fps: float | None = None, max_gap_steps: float = 1.5,
                min_samples: int = 2) -> tuple[TrackSet, dict]:
    """Read an ETH/UCY annotation file, or every ``*.txt`` of a folder.

    Parameters
    ----------
    path : a file, or a folder of ``*.txt`` files (each its own scene; track ids are prefixed
        with the file's stem)
    fps : frame rate; default: the modal frame step is :data:`ANNOTATION_STEP_S`
    max_gap_steps : a gap above this many modal steps splits a track
    min_samples : shortest track kept

    Returns
    -------
    tracks : TrackSet, times in seconds from each file's first frame
    info : dict with ``dt`` (s) and ``frame_step`` (of the last file), ``n_pedestrians``,
        ``n_short`` (left out),
        ``n_split`` (tracks cut at gaps), ``files``
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.txt"))
        if not files:
            raise FileNotFoundError(f"no ETH/UCY *.txt files in {path}")
    elif path.is_file():
        files = [path]
    else:
        raise FileNotFoundError(f"ETH/UCY file or folder not found: {path}")
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise DataError(f"fps must be a positive number, got {fps!r}")
    tracks, info = [], {"n_pedestrians": 0, "n_short": 0, "n_split": 0,
                        "files": [f.name for f in files]}
    for f in files:
        steps = []
        arr = _read_file(f)
        frame0 = arr[:, 0].min()
        by_ped = {}
        for pid in np.unique(arr[:, 1]):
            rows = arr[arr[:, 1] == pid]
            rows = rows[np.argsort(rows[:, 0], kind="stable")]
            if np.any(np.diff(rows[:, 0]) == 0):
                raise DataError(f"{f}: pedestrian {pid:g} has two annotations in one frame")
            by_ped[pid] = rows
            steps.append(np.diff(rows[:, 0]))
        all_steps = np.concatenate([s for s in steps if s.size] or [np.ones(1)])
        vals, counts = np.unique(all_steps, return_counts=True)
        step = float(vals[np.argmax(counts)])
        scale = (1.0 / fps) if fps is not None else ANNOTATION_STEP_S / step
        prefix = f"{f.stem}:" if len(files) > 1 else ""
        for pid, rows in by_ped.items():
            info["n_pedestrians"] += 1
            parts = _pieces(rows[:, 0], max_gap_steps * step)
            info["n_split"] += len(parts) > 1
            for tid, sl in zip(piece_ids(f"{prefix}{pid:g}", len(parts)), parts):
                piece = rows[sl]
                if len(piece) < min_samples:
                    info["n_short"] += 1
                    continue
                tracks.append(Track(tid, (piece[:, 0] - frame0) * scale, piece[:, 2:4],
                                    scene_id=f.stem))
        info["frame_step"] = step
        info["dt"] = step * scale
    if not tracks:
        raise DataError(f"{path}: no track with at least {min_samples} annotations")
    return TrackSet(tracks), info
