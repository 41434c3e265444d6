"""Curb chains: joining curbstones end to end and finding the straight part at each end.

1. Curbs are the ``curbstone`` line strings. A curbstone that doubles back on itself (a vertex
   turning by more than ``LaneletConfig.doubles_back_deg``, 150 degrees, as two spurs at the
   ends of the Changchun map do) is kept as a curb but takes no part in corner finding
   (:func:`_doubles_back`).
2. Curbstones that meet end to end (end points within ``join_tol``, exactly two ends at the
   node) are chained into one polyline per block; a closed chain (a traffic island) gives no
   corner (:func:`_chains`).
3. Each chain is cut into a straight part at each end and the bend between them: starting at
   an end, the straight part grows inwards while the heading of the chain (resampled every
   ``resample_step`` = 0.5 m, headings over ``heading_window`` = 1 m) stays within
   ``straight_tol_deg`` (5 deg) of the heading of its last ``reference_length`` = 5 m
   (:func:`_straight_end`); its last metre (which may already curve) is given to the bend.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import shapely

from ._geometry import _angle_deg


def _doubles_back(pts: np.ndarray, max_turn_deg: float) -> bool:
    """Whether the polyline ``pts : (n, 2)`` turns by more than ``max_turn_deg`` at a vertex."""
    d = np.diff(pts, axis=0)
    d = d[np.linalg.norm(d, axis=1) > 1e-9]
    for a, b in zip(d[:-1], d[1:]):
        if _angle_deg(a, b) > max_turn_deg:
            return True
    return False


def _end_partners(curbs: Mapping[str, np.ndarray],
                  join_tol: float) -> dict[tuple[str, int], tuple[str, int]]:
    """Curb end ``(id, 0 = first / 1 = last point)`` -> the one other curb's end it meets.

    An end meets another when exactly one end of another curb lies within ``join_tol`` and
    the relation is mutual.
    """
    ids = list(curbs)
    ends = {(i, e): curbs[i][0 if e == 0 else -1] for i in ids for e in (0, 1)}
    partner: dict[tuple[str, int], tuple[str, int]] = {}
    keys = list(ends)
    for a in range(len(keys)):
        near = [b for b in range(len(keys)) if b != a and keys[b][0] != keys[a][0]
                and np.linalg.norm(ends[keys[a]] - ends[keys[b]]) <= join_tol]
        if len(near) == 1:
            partner[keys[a]] = keys[near[0]]
    # keep only mutual partnerships
    return {k: v for k, v in partner.items() if partner.get(v) == k}


def _chains(curbs: Mapping[str, np.ndarray], join_tol: float) -> list[tuple[list[str], np.ndarray, bool]]:
    """Chain curbs that meet end to end: ``[(ids, points (n, 2), closed)]``."""
    partner = _end_partners(curbs, join_tol)
    used: set[str] = set()
    out = []
    for start in curbs:
        if start in used:
            continue
        # walk back to the chain's first curb
        cur, e_in = start, 0
        seen = {start}
        closed = False
        while (cur, e_in) in partner:
            prev, pe = partner[(cur, e_in)]
            if prev in seen:
                closed = True
                break
            seen.add(prev)
            cur, e_in = prev, 1 - pe
        # now walk forward from (cur, entering end e_in)
        chain_ids, pts = [], []
        c, e = cur, e_in
        while True:
            p = curbs[c] if e == 0 else curbs[c][::-1]
            chain_ids.append(c)
            used.add(c)
            pts.append(p if not pts else p[1:])
            nxt = partner.get((c, 1 - e))
            if nxt is None or nxt[0] in used:
                closed = closed or (nxt is not None and nxt[0] == cur)
                break
            c, e = nxt
        out.append((chain_ids, np.vstack(pts), closed))
    return out


def _resample(line: shapely.LineString, step: float) -> tuple[np.ndarray, np.ndarray]:
    """``line`` resampled about every ``step`` metres: ``(s (n,) arc length, points (n, 2))``."""
    n = max(2, int(math.ceil(line.length / step)) + 1)
    s = np.linspace(0.0, line.length, n)
    pts = np.array([line.interpolate(v).coords[0] for v in s])
    return s, pts


def _straight_end(s: np.ndarray, pts: np.ndarray, tol_deg: float, heading_window: float,
                  reference_length: float) -> float:
    """Arc length at which the straight part starting at ``s = 0`` ends.

    ``s : (n,)`` and ``pts : (n, 2)`` are the resampled chain (see :func:`_resample`).
    """
    total = s[-1]
    k_ref = int(np.searchsorted(s, min(reference_length, 0.3 * total)))
    k_ref = max(k_ref, 1)
    ref = pts[k_ref] - pts[0]
    w = max(1, int(round(heading_window / max(s[1] - s[0], 1e-9))))
    k = 0
    while k + w < len(pts):
        if _angle_deg(pts[k + w] - pts[k], ref) > tol_deg:
            break
        k += 1
    return float(s[min(k + w - 1, len(s) - 1)] if k > 0 else s[min(w, len(s) - 1)])
