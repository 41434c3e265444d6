"""Reading lanelet2 OSM files (needs the ``lanelet2`` package, the optional ``maps`` extra).

Projection
----------
``lanelet2.io.load(path, LocalCartesianProjector(Origin(0, 0)))``: for the SinD maps the
projected metres coincide with the tracks' ground frame. Other maps may need another origin
(``origin=(lat, lon)``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...exceptions import DataError
from ..map import SceneMap
from .build import LaneletImport, scene_map_from_lines
from .config import LaneletConfig

__all__ = ["read_lanelet_lines", "import_lanelet_map", "load_lanelet_map"]

_INSTALL_HINT = "pip install 'bayes_casnsc[maps]'"


def read_lanelet_lines(osm_path: str | os.PathLike,
                       origin: tuple[float, float] = (0.0, 0.0)) -> dict[str, dict[str, np.ndarray]]:
    """The line strings and crosswalk lanelets of a lanelet2 OSM file, projected to metres.

    Parameters
    ----------
    osm_path : path of the ``.osm`` file
    origin : (lat, lon) of the ``LocalCartesianProjector`` (``(0, 0)`` for SinD)

    Returns
    -------
    dict with keys ``curbstone``, ``zebra``, ``stop_line`` (osm id -> ``(n, 2)`` points) and
    ``crosswalk`` (lanelet id -> ``(m, 2)`` polygon).

    Raises
    ------
    ImportError
        When lanelet2 is not installed (``pip install 'bayes_casnsc[maps]'``).
    FileNotFoundError, DataError
        When the file is missing or not a lanelet2 OSM map (``DataError`` is a ``ValueError``).
    """
    try:
        import lanelet2
        from lanelet2.projection import LocalCartesianProjector
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            f"reading lanelet2 maps needs the lanelet2 package: {_INSTALL_HINT}"
        ) from exc
    path = Path(osm_path)
    if not path.is_file():
        raise FileNotFoundError(f"lanelet2 map not found: {path}")
    projector = LocalCartesianProjector(lanelet2.io.Origin(float(origin[0]), float(origin[1])))
    try:
        lmap = lanelet2.io.load(str(path), projector)
    except RuntimeError as exc:
        raise DataError(f"{path}: not a readable lanelet2 OSM map ({exc})") from None
    out: dict[str, dict[str, np.ndarray]] = {"curbstone": {}, "zebra": {}, "stop_line": {},
                                             "crosswalk": {}}
    for ls in lmap.lineStringLayer:
        kind = ls.attributes["type"] if "type" in ls.attributes else None
        if kind in ("curbstone", "zebra", "stop_line"):
            pts = np.array([[p.x, p.y] for p in ls], dtype=np.float64)
            if len(pts) >= 2:
                out[kind][str(ls.id)] = pts
    for ll in lmap.laneletLayer:
        sub = ll.attributes["subtype"] if "subtype" in ll.attributes else None
        if sub == "crosswalk":
            left = np.array([[p.x, p.y] for p in ll.leftBound])
            right = np.array([[p.x, p.y] for p in ll.rightBound])
            out["crosswalk"][str(ll.id)] = np.vstack([left, right[::-1]])
    return out


def import_lanelet_map(osm_path: str | os.PathLike, scene_id: str | None = None,
                       association: Mapping[str, str] | None = None, *,
                       origin: tuple[float, float] = (0.0, 0.0),
                       roi: Sequence[float] | None = None,
                       config: LaneletConfig | None = None, **options: Any) -> LaneletImport:
    """Read a lanelet2 OSM map into a :class:`SceneMap`, with provenance.

    Parameters
    ----------
    osm_path : path of the ``.osm`` file
    scene_id : str, optional (default: the file's stem)
    association : mapping crosswalk id -> signal id, optional
        Sets each crosswalk's ``signal_id`` (unknown crosswalk ids are an error).
    origin : (lat, lon) of the projection origin
    roi : (xmin, ymin, xmax, ymax), optional
        Passed to :func:`scene_map_from_lines`.
    config : LaneletConfig, optional
        Tolerances of the import (default ``LaneletConfig()``).
    **options
        Fields of :class:`LaneletConfig` to override in ``config`` (``sidewalk_width``,
        ``zone_margin``, ``straight_tol_deg``, ``crosswalk_source``, ``crosswalk_offset``,
        ``crosswalk_width``, ``roi_margin``, ...).

    Returns
    -------
    LaneletImport

    Raises
    ------
    DataError
        When the map has no curbstones (and see :func:`read_lanelet_lines`).
    ParameterError
        On an option that is not a field of :class:`LaneletConfig`, or a bad value.
    """
    cfg = LaneletConfig.with_options(config, **options)
    lines = read_lanelet_lines(osm_path, origin)
    if not lines["curbstone"]:
        raise DataError(
            f"{osm_path}: the map has no 'curbstone' line strings; corners and curb "
            "distances need curbs"
        )
    sid = Path(osm_path).stem if scene_id is None else str(scene_id)
    imp = scene_map_from_lines(
        lines["curbstone"], zebras=lines["zebra"], stop_lines=lines["stop_line"],
        crosswalk_polygons=lines["crosswalk"], scene_id=sid, association=association, roi=roi,
        config=cfg,
    )
    imp.info["source"] = str(osm_path)
    return imp


def load_lanelet_map(osm_path: str | os.PathLike, scene_id: str | None = None,
                     association: Mapping[str, str] | None = None, **options: Any) -> SceneMap:
    """Read a lanelet2 OSM map into a :class:`SceneMap` (see :func:`import_lanelet_map`).

    Parameters
    ----------
    osm_path : path of the ``.osm`` file
    scene_id : str, optional (default: the file's stem)
    association : mapping crosswalk id -> signal id, optional
    **options : ``origin``, ``roi``, ``config`` and :class:`LaneletConfig` field overrides,
        see :func:`import_lanelet_map`

    Raises
    ------
    ImportError
        When lanelet2 is missing: ``pip install 'bayes_casnsc[maps]'``.
    FileNotFoundError
        When the file does not exist.
    DataError
        When the file is not a lanelet2 map or has no curbstones (a ``ValueError``).
    """
    return import_lanelet_map(osm_path, scene_id, association, **options).map
