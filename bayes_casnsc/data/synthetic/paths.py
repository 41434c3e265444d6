"""Route centre lines: the waypoints of each leg and their smoothing into dense paths.

A route is built per leg in a canonical corner frame (see :func:`_first_leg`,
:func:`_second_leg`) as a polyline of waypoints; :func:`_rounded_path` replaces every interior
vertex by a circular fillet (no kinks) and samples the result every ``_PATH_STEP`` metres.
Lane shifts between the sidewalk lane and the crossing line are two fillets of radius
``_SHIFT_RADIUS``, ``_SHIFT_SLOPE`` along-track metres per metre of shift, ending ``_SETBACK``
before the curb.
"""

from __future__ import annotations

import math

import numpy as np

from ...exceptions import ParameterError
from .behaviour import ROUTES, SECOND_ROUTES
from .geometry import IntersectionGeometry

_SETBACK = 0.6              # a lane shift towards a crosswalk ends this far before the curb
_SHIFT_SLOPE = 2.0          # along-track metres per metre of lateral lane shift
_SHIFT_RADIUS = 2.5         # fillet radius of lane shifts
_PATH_STEP = 0.05           # spacing of the densely sampled route centre line (m)


def _rounded_path(points: list, radii: list, tmax: list) -> tuple[np.ndarray, np.ndarray]:
    """Densely sampled polyline with circular fillets at its interior vertices.

    Parameters
    ----------
    points : list of (2,) vertices (n >= 2)
    radii : list of n fillet radii (ends ignored)
    tmax : list of n caps on the fillet tangent length (ends ignored)

    Returns
    -------
    xy : (M, 2) points about ``_PATH_STEP`` apart; S : (M,) cumulative arc length.
    """
    P = np.asarray(points, dtype=np.float64)
    keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9]
    P = P[keep]
    radii = [r for r, k in zip(radii, keep) if k]
    tmax = [t for t, k in zip(tmax, keep) if k]
    seg = np.diff(P, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    tang = seg / seg_len[:, None]
    n = len(P)
    pieces = []
    cur = P[0]
    for i in range(1, n - 1):
        t_in, t_out = tang[i - 1], tang[i]
        cosang = float(np.clip(t_in @ t_out, -1.0, 1.0))
        theta = math.acos(cosang)
        if theta < 1e-4:
            continue
        avail_in = seg_len[i - 1] * (1.0 if i == 1 else 0.5)
        avail_out = seg_len[i] * (1.0 if i == n - 2 else 0.5)
        tl = min(radii[i] * math.tan(theta / 2), avail_in, avail_out, tmax[i])
        rad = tl / math.tan(theta / 2)
        a = P[i] - tl * t_in
        b = P[i] + tl * t_out
        pieces.append(_line(cur, a))
        turn = t_in[0] * t_out[1] - t_in[1] * t_out[0]
        sign = 1.0 if turn > 0 else -1.0
        nrm = sign * np.array([-t_in[1], t_in[0]])  # towards the arc centre
        c = a + rad * nrm
        a0 = math.atan2(a[1] - c[1], a[0] - c[0])
        m = max(2, int(math.ceil(rad * theta / _PATH_STEP)) + 1)
        ang = a0 + sign * np.linspace(0.0, theta, m)
        pieces.append(np.stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)], axis=1))
        cur = b
    pieces.append(_line(cur, P[-1]))
    xy = np.concatenate(pieces)
    d = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    ok = np.r_[True, d > 1e-9]
    xy = xy[ok]
    S = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    return xy, S


def _line(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Points ``(m, 2)`` from ``a`` to ``b`` (both included), at most ``_PATH_STEP`` apart."""
    m = max(2, int(math.ceil(np.linalg.norm(b - a) / _PATH_STEP)) + 1)
    f = np.linspace(0.0, 1.0, m)[:, None]
    return a[None] * (1 - f) + b[None] * f


def _shift_start(d: float, target: float, geom: IntersectionGeometry) -> float:
    """Along-track start (from the curb line) of a lane shift from lane ``d`` to ``target``.

    The shift ends ``_SETBACK`` before the curb line; when either lane lies near or beyond the
    sidewalk's outer edge the shift stays within the perpendicular arm's strip.
    """
    s, z = geom.sidewalk_width, geom.zone_size
    x1 = _SETBACK + _SHIFT_SLOPE * abs(target - d)
    x1 = min(x1, z - 0.6)
    if max(d, target) > s - 0.5:
        x1 = min(x1, s - 0.5)
    return max(x1, _SETBACK + 0.3)


def _first_leg(route: str, u0: float, d: float, m: float, d_end: float, rho: float,
               geom: IntersectionGeometry) -> tuple[list, list, list, str | None, float | None]:
    """Waypoints, radii and tangent caps of the first leg in the start corner's canonical frame.

    Canonical frame of corner ``k`` and arm ``a``: origin at the corner point, ``u`` along arm
    ``a`` (away from the corner), ``v`` along the other arm; the pedestrian approaches heading
    ``-u`` on lane ``v = d``. The road beside the approach curb is ``v < 0`` (its crosswalk has
    the centre line ``u = m``), the road ahead is ``u < 0`` (crosswalk centre line ``v = m``).

    ``walk_on`` gives the whole route. A crossing route ends at the far curb (``u = -2 W`` or
    ``v = -2 W``), where the second leg (:func:`_second_leg`) takes over. Returns also the
    axis (``"u"`` or ``"v"``) along which the route crosses a road and the lateral coordinate
    of the crossing line (``None`` for ``walk_on``).
    """
    w, r, z = geom.road_half_width, geom.corner_radius, geom.zone_size
    inf = math.inf
    z_cap = z - 0.05  # the first fillet starts inside the zone
    if route == "walk_on":
        rad = max(r - d, rho)
        pts = [(u0, d), (d, d), (d, d_end)]
        return pts, [0, rad, 0], [0, z_cap - d, 0], None, None
    if route == "cross_straight":
        pts, radii, caps = [(u0, d)], [0.0], [0.0]
        line = d
        if abs(m - d) > 0.05:
            x1 = _shift_start(d, m, geom)
            pts += [(x1, d), (_SETBACK, m)]
            radii += [_SHIFT_RADIUS, _SHIFT_RADIUS]
            caps += [z_cap - x1, inf]
            line = m
        pts.append((-2 * w, line))
        radii.append(0.0)
        caps.append(0.0)
        return pts, radii, caps, "u", line
    if route == "cross_turn":
        rad = float(np.clip(rho, 0.5, min(d, z_cap - m - 0.05)))
        pts = [(u0, d), (m, d), (m, -2 * w)]
        return pts, [0.0, rad, 0.0], [0.0, z_cap - m, 0.0], "v", m
    raise ParameterError(f"unknown route {route!r}; expected one of {ROUTES}")


def _second_leg(route: str, line: float, d: float, m: float, d_end: float, rho: float,
                geom: IntersectionGeometry, detour: bool = False) -> tuple[list, list, list]:
    """Waypoints, radii and tangent caps of the second leg in the far corner's canonical frame.

    The far corner's canonical frame is that of the far corner and its departure arm collinear
    with the first crossing: the pedestrian arrives at the far curb point ``(0, line)`` heading
    ``+u`` (the crossed road is ``u < 0``); the other road of the corner is ``v < 0`` and its
    crosswalk has the centre line ``u = m``. Every fillet starts at or after the curb point, so
    the path up to the second decision does not depend on the second route.

    ``continue`` shifts back to lane ``v = d`` and departs along ``+u``; ``turn_away`` turns
    onto lane ``u = d`` of the other arm and departs along ``+v``; ``cross_other`` turns onto
    the crosswalk ``u = m``, crosses the road ``v < 0`` and departs along ``-v`` from the next
    corner (``v = -2 W``). ``cross_other`` cuts the corner in one turn at ``(m, line)``;
    with ``detour`` it instead follows the sidewalk lanes round the corner (for sidewalks too
    narrow for the short cut).
    """
    w, r = geom.road_half_width, geom.corner_radius
    inf = math.inf
    start = (0.0, line)
    if route == "continue":
        pts, radii, caps = [start], [0.0], [0.0]
        if abs(line - d) > 0.05:
            x1 = _shift_start(d, line, geom)
            pts += [(_SETBACK, line), (x1, d)]
            radii += [_SHIFT_RADIUS, _SHIFT_RADIUS]
            caps += [inf, inf]
        pts.append((d_end, d))
        radii.append(0.0)
        caps.append(0.0)
        return pts, radii, caps
    if route == "turn_away":
        return [start, (d, line), (d, d_end)], [0.0, rho, 0.0], [0.0, d - 0.1, 0.0]
    if route == "cross_other":
        if detour:
            pts = [start, (d, line), (d, d), (m, d)]
            radii = [0.0, rho, max(r - d, rho), rho]
            caps = [0.0, d - 0.1, inf, d]
        else:
            pts, radii, caps = [start, (m, line)], [0.0, rho], [0.0, min(m - 0.1, line - 0.3)]
        if abs(m - d) > 0.05:
            x1 = _shift_start(d, m, geom)
            pts += [(m, -2 * w - _SETBACK), (d, -2 * w - x1)]
            radii += [_SHIFT_RADIUS, _SHIFT_RADIUS]
            caps += [inf, inf]
        pts.append((d, -2 * w - d_end))
        radii.append(0.0)
        caps.append(0.0)
        return pts, radii, caps
    raise ParameterError(f"unknown second route {route!r}; expected one of {SECOND_ROUTES}")
