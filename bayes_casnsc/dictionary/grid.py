"""The ASNSC grid and the trajectory -> ``[v_x; v_y; a]`` vector encoding.

Chen, Liu & How (ICRA 2016), Sec. III-A: the world is divided into ``M x N`` cells of width
``w``. A trajectory becomes ``x = [v_x; v_y; a] in R^{3MN}``: per visited cell, the mean unit
velocity of the trajectory's moving samples in the cell, and an activeness entry ``a = alpha``
(0 elsewhere). ``alpha`` balances occupancy against direction: a visited cell contributes
``|v|^2 + alpha^2 <= 1 + alpha^2`` to ``|x|^2``.

Bounds
------
Without a scene the grid covers the tracks' bounding box plus one cell
(:func:`tracks_grid_bounds`), after :func:`check_outlier_samples` has refused any sample far
outside the data's robust extent (one mistyped coordinate such as ``x = 1e9`` would
otherwise make the grid ask for terabytes). Whatever gives the bounds, a grid of more than
:data:`MAX_GRID_CELLS` cells is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..data.tracks import Track
from ..exceptions import DataError
from ..kinematics import unit_velocity

__all__ = ["GridSpec", "encode_tracks", "grid_samples", "robust_extent", "check_outlier_samples",
           "tracks_grid_bounds", "MAX_GRID_CELLS", "OUTLIER_TRIM", "OUTLIER_MARGIN_FACTOR",
           "OUTLIER_MIN_MARGIN_M"]

#: Most cells a grid may have: a 1 km square at 2 m cells. The encoding of ``n`` tracks is a
#: dense ``(n, 3G)`` float64 matrix (600 MB for 100 tracks at this size) and the dictionary's
#: atoms are as wide; an intersection is a few hundred metres across at most.
MAX_GRID_CELLS = 250_000

#: Share of the samples left out at each end, per axis, for the robust extent
#: (:func:`robust_extent`; at least one sample each end).
OUTLIER_TRIM = 0.01

#: Samples are accepted within ``OUTLIER_MARGIN_FACTOR`` robust widths of the robust extent
#: on each axis (and at least :data:`OUTLIER_MIN_MARGIN_M`): :func:`check_outlier_samples`.
#: Measured beyond the robust extent on real and synthetic data: SinD Changchun 57.8 m (a
#: pedestrian walking 60 m up a sidewalk; 1.7 robust widths of 33.9 m), SinD Chongqing
#: 8.9 m, the synthetic intersection 7.3 m.
OUTLIER_MARGIN_FACTOR = 3.0

#: Smallest margin (metres) around the robust extent inside which samples are accepted.
OUTLIER_MIN_MARGIN_M = 100.0


@dataclass(frozen=True)
class GridSpec:
    """A regular grid: ``n_cols x n_rows`` square cells of side ``cell`` from ``(x0, y0)``.

    Cell index ``c = row * n_cols + col`` with ``col = floor((x - x0) / cell)``.
    """

    x0: float
    y0: float
    cell: float
    n_cols: int
    n_rows: int

    def __post_init__(self) -> None:
        if not (np.isfinite(self.cell) and self.cell > 0):
            raise ValueError(f"grid cell size must be positive, got {self.cell}")
        if self.n_cols < 1 or self.n_rows < 1:
            raise ValueError(f"grid needs at least one cell, got {self.n_cols} x {self.n_rows}")

    @classmethod
    def from_bounds(cls, bounds: Sequence[float], cell: float) -> GridSpec:
        """Grid covering ``(xmin, ymin, xmax, ymax)`` with cells of side ``cell`` metres."""
        xmin, ymin, xmax, ymax = (float(b) for b in bounds)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"bounds must satisfy xmin<xmax, ymin<ymax, got {tuple(bounds)}")
        if not (np.isfinite(cell) and cell > 0):
            raise ValueError(f"grid cell size must be positive, got {cell}")
        if not all(np.isfinite(b) for b in (xmin, ymin, xmax, ymax)):
            raise DataError(f"grid bounds must be finite, got {tuple(bounds)}")
        n_cols = float(np.ceil((xmax - xmin) / cell))
        n_rows = float(np.ceil((ymax - ymin) / cell))
        if n_cols * n_rows > MAX_GRID_CELLS:
            raise DataError(
                f"the grid over ({xmin:.6g}, {ymin:.6g}, {xmax:.6g}, {ymax:.6g}) at {cell:g} m "
                f"cells would have {n_cols * n_rows:.3g} cells (at most {MAX_GRID_CELLS}): the "
                f"region is {xmax - xmin:.3g} m x {ymax - ymin:.3g} m; is the scene's roi or "
                "are the tracks' coordinates in metres of one intersection, or is cell_size "
                "too small?")
        return cls(xmin, ymin, float(cell), max(int(n_cols), 1), max(int(n_rows), 1))

    @property
    def n_cells(self) -> int:
        return self.n_cols * self.n_rows

    def cell_index(self, xy: np.ndarray) -> np.ndarray:
        """Cell index of each point ``xy : (n, 2)``, ``-1`` outside the grid: ``(n,)``."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        col = np.floor((xy[:, 0] - self.x0) / self.cell).astype(np.int64)
        row = np.floor((xy[:, 1] - self.y0) / self.cell).astype(np.int64)
        inside = (col >= 0) & (col < self.n_cols) & (row >= 0) & (row < self.n_rows)
        return np.where(inside, row * self.n_cols + col, -1)

    def centers(self) -> np.ndarray:
        """Cell centres ``(n_cells, 2)`` in index order."""
        cols, rows = np.meshgrid(np.arange(self.n_cols), np.arange(self.n_rows))
        x = self.x0 + (cols.ravel() + 0.5) * self.cell
        y = self.y0 + (rows.ravel() + 0.5) * self.cell
        return np.stack([x, y], axis=1)

    def to_dict(self) -> dict:
        return {"x0": self.x0, "y0": self.y0, "cell": self.cell, "n_cols": self.n_cols,
                "n_rows": self.n_rows}


def robust_extent(xy: np.ndarray, trim: float = OUTLIER_TRIM) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis extent of the samples with the ``k = max(1, floor(trim N))`` smallest and
    largest values of each axis left out.

    Parameters
    ----------
    xy : (N, 2) positions
    trim : share left out at each end

    Returns
    -------
    lo, hi : (2,) arrays, the ``k``-th smallest and largest value of each axis (``k = 0``,
        the plain extent, when there are fewer than ``2k + 2`` samples)
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    n = xy.shape[0]
    if n == 0:
        raise DataError("no samples to take an extent of")
    k = max(1, int(np.floor(trim * n)))
    if n < 2 * k + 2:
        k = 0
    s = np.sort(xy, axis=0)
    return s[k].copy(), s[n - 1 - k].copy()


def check_outlier_samples(tracks: Sequence[Track], trim: float = OUTLIER_TRIM,
                          factor: float = OUTLIER_MARGIN_FACTOR,
                          min_margin: float = OUTLIER_MIN_MARGIN_M) -> None:
    r"""Refuse samples far outside the data's robust extent (a mistyped coordinate).

    With ``[lo, hi]`` the :func:`robust_extent` of all samples pooled, a sample is an
    outlier when on some axis it lies more than ``m = max(factor (hi - lo), min_margin)``
    outside it:

    .. math:: x < lo - m \quad\text{or}\quad x > hi + m.

    So only a small share of the samples (below ``trim``, at least one) can be refused, and
    only when it is farther from the others than three times the data's width (and
    ``min_margin`` metres). A second intersection far away with more than ``trim`` of the
    samples widens the robust extent instead.

    Raises
    ------
    DataError
        Naming the first outlier's track, its sample index (the row of that track as given,
        counting from 0), its position and the robust extent.
    """
    tracks = list(tracks)
    if not tracks:
        return
    xy = np.concatenate([np.asarray(tr.xy, dtype=np.float64).reshape(-1, 2) for tr in tracks])
    lo, hi = robust_extent(xy, trim)
    m = np.maximum(float(factor) * (hi - lo), float(min_margin))
    a, b = lo - m, hi + m
    for tr in tracks:
        p = np.asarray(tr.xy, dtype=np.float64)
        bad = np.flatnonzero(((p < a) | (p > b)).any(axis=1))
        if bad.size:
            i = int(bad[0])
            more = f" ({bad.size} samples of this track)" if bad.size > 1 else ""
            raise DataError(
                f"track {tr.track_id!r}, row {i} of its samples (t = {tr.t[i]:.6g} s): position "
                f"({p[i, 0]:.6g}, {p[i, 1]:.6g}) lies far outside the other samples' extent "
                f"x in [{lo[0]:.6g}, {hi[0]:.6g}], y in [{lo[1]:.6g}, {hi[1]:.6g}] (more than "
                f"{m.max():.3g} m beyond it){more}; a mistyped coordinate? Fix or drop that "
                "row.")


def tracks_grid_bounds(tracks: Sequence[Track], cell: float) -> tuple[float, float, float, float]:
    """Grid bounds of scene-less data: the tracks' bounding box plus one cell, after
    :func:`check_outlier_samples` (so on each axis the box is at most the robust extent plus
    ``OUTLIER_MARGIN_FACTOR`` robust widths, or ``OUTLIER_MIN_MARGIN_M``, on either side).

    Returns ``(xmin, ymin, xmax, ymax)``.
    """
    tracks = list(tracks)
    check_outlier_samples(tracks)
    xy = np.concatenate([np.asarray(tr.xy, dtype=np.float64).reshape(-1, 2) for tr in tracks])
    (xmin, ymin), (xmax, ymax) = xy.min(axis=0), xy.max(axis=0)
    c = float(cell)
    return (float(xmin) - c, float(ymin) - c, float(xmax) + c, float(ymax) + c)


def grid_samples(track: Track, grid: GridSpec, dt: float, min_speed: float,
                 frame=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the grid sees of each sample of ``track`` (``T`` samples): its unit velocity, its
    moving flag and its cell, in the world or, with ``frame`` (e.g. a
    :class:`~bayes_casnsc.dictionary.frames.CornerFrame`), with each position and velocity in
    its own frame (``frame.map(xy) -> (p (T, 2), R (T, 2, 2))``, ``u' = R u``).

    Returns
    -------
    u : (T, 2) unit velocities (zero where not moving); moving : (T,) bool;
    cells : (T,) int, ``-1`` outside the grid
    """
    u, _, moving = unit_velocity(track.xy, dt, min_speed)
    xy = track.xy
    if frame is not None:
        xy, R = frame.map(track.xy)
        u = np.einsum("nij,nj->ni", R, u)
    return u, moving, grid.cell_index(xy)


def encode_tracks(
    tracks: Sequence[Track],
    grid: GridSpec,
    dt: float,
    activeness: float = 1.0,
    min_speed: float = 0.2,
    frame=None,
) -> torch.Tensor:
    """Encode tracks as ASNSC vectors.

    Parameters
    ----------
    tracks : sequence of n Track, uniformly sampled at ``dt``
    grid : GridSpec with ``G = n_cells`` cells
    dt : float
    activeness : float
        ``alpha``, the activeness value of a visited cell.
    min_speed : float
        Samples slower than this (m/s) carry no direction and do not mark cells.
    frame : optional, the grid's frame (:func:`grid_samples`); None is the world

    Returns
    -------
    Z : (n, 3G) float64 tensor, rows ``[v_x (G), v_y (G), a (G)]``.
    """
    G = grid.n_cells
    Z = np.zeros((len(tracks), 3 * G))
    for i, tr in enumerate(tracks):
        u, moving, cells = grid_samples(tr, grid, dt, min_speed, frame)
        ok = moving & (cells >= 0)
        c = cells[ok]
        if c.size == 0:
            continue
        cnt = np.bincount(c, minlength=G).astype(np.float64)  # (G,)
        vx = np.bincount(c, weights=u[ok, 0], minlength=G)
        vy = np.bincount(c, weights=u[ok, 1], minlength=G)
        visited = cnt > 0
        Z[i, :G][visited] = vx[visited] / cnt[visited]
        Z[i, G:2 * G][visited] = vy[visited] / cnt[visited]
        Z[i, 2 * G:][visited] = activeness
    return torch.from_numpy(Z)
