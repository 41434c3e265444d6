"""Small plane-geometry helpers of the lanelet import (2-D vectors and lines)."""

from __future__ import annotations

import math

import numpy as np


def _unit(v: np.ndarray) -> np.ndarray:
    """``v : (2,)`` scaled to unit length."""
    return v / np.linalg.norm(v)


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    """z component of the cross product of two ``(2,)`` vectors."""
    return float(a[0] * b[1] - a[1] * b[0])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (degrees, 0-180) between two ``(2,)`` vectors."""
    c = float(np.clip(_unit(a) @ _unit(b), -1.0, 1.0))
    return math.degrees(math.acos(c))


def _fit_line(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares line through ``pts : (n, 2)``: ``(centroid (2,), unit direction (2,))``."""
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    return c, vt[0]


def _intersect_lines(p: np.ndarray, u: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Intersection ``(2,)`` of the lines ``p + a u`` and ``q + b v``."""
    A = np.array([[u[0], -v[0]], [u[1], -v[1]]])
    a, _ = np.linalg.solve(A, q - p)
    return p + a * u
