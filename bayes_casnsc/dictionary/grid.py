"""The ASNSC grid and the trajectory -> ``[v_x; v_y; a]`` vector encoding.

Chen, Liu & How (ICRA 2016), Sec. III-A: the world is divided into ``M x N`` cells of width
``w``. A trajectory becomes ``x = [v_x; v_y; a] in R^{3MN}``: per visited cell, the mean unit
velocity of the trajectory's moving samples in the cell, and an activeness entry ``a = alpha``
(0 elsewhere). ``alpha`` balances occupancy against direction: a visited cell contributes
``|v|^2 + alpha^2 <= 1 + alpha^2`` to ``|x|^2``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..data.tracks import Track
from ..kinematics import unit_velocity

__all__ = ["GridSpec", "encode_tracks"]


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
        n_cols = int(np.ceil((xmax - xmin) / cell))
        n_rows = int(np.ceil((ymax - ymin) / cell))
        return cls(xmin, ymin, float(cell), max(n_cols, 1), max(n_rows, 1))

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


def encode_tracks(
    tracks: Sequence[Track],
    grid: GridSpec,
    dt: float,
    activeness: float = 1.0,
    min_speed: float = 0.2,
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

    Returns
    -------
    Z : (n, 3G) float64 tensor, rows ``[v_x (G), v_y (G), a (G)]``.
    """
    G = grid.n_cells
    Z = np.zeros((len(tracks), 3 * G))
    for i, tr in enumerate(tracks):
        u, _, moving = unit_velocity(tr.xy, dt, min_speed)
        cells = grid.cell_index(tr.xy)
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
