"""A :class:`SceneMap` from map line strings: curbs, corners, crosswalks, zones and roi.

:func:`scene_map_from_lines` runs the steps of the import in order: corners from curb chains
(:mod:`.curbs`, :mod:`.corners`), crosswalks (:mod:`.crosswalks`), each corner's crosswalks
and zone (:mod:`.zones`) and the region of interest. The part is plain numpy/shapely and
needs no lanelet2.

Region of interest
------------------
Unless ``roi`` is given: the bounding box of the crosswalks and corner zones grown by
``LaneletConfig.roi_margin`` (20 m), clipped to the curbs' bounding box: the area where the
tracks of a recording are. The SinD loader widens it to cover all its tracks.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ...exceptions import DataError
from ..map import Corner, Crosswalk, Curb, SceneMap
from .config import LaneletConfig
from .corners import _corner_curbs, _find_corners
from .crosswalks import _map_crosswalks, crosswalk_arm_labels, with_association
from .zones import _attach_corners

__all__ = ["LaneletImport", "scene_map_from_lines"]

_DEFAULT_CONFIG = LaneletConfig()


@dataclass(frozen=True)
class LaneletImport:
    """A map read from lanelet2 plus where each part came from.

    Attributes
    ----------
    map : SceneMap
    info : dict
        Provenance: ``source`` (the OSM path), ``crosswalk_source``, ``corner_curbs``
        (corner id -> the OSM curbstone ids of its chain), ``crosswalk_arms`` (crosswalk
        id -> compass arm ``N/E/S/W``), ``zone_size`` (corner id -> ``z``), ``excluded_curbs``
        (curbstones left out of corner finding), ``warnings`` (list of str).
    """

    map: SceneMap
    info: dict = field(default_factory=dict)


def _default_roi(crosswalks: Sequence[Crosswalk], corners: Sequence[Corner],
                 curbs: Sequence[Curb], margin: float) -> tuple:
    """``(xmin, ymin, xmax, ymax)``: see "Region of interest" in the module docstring."""
    geoms = [cw.polygon for cw in crosswalks] + [c.zone for c in corners if c.zone is not None]
    geoms += [c.point[None] for c in corners]
    allc = np.concatenate([c.points for c in curbs])
    cx0, cy0 = allc.min(axis=0)
    cx1, cy1 = allc.max(axis=0)
    if not geoms:
        return (cx0, cy0, cx1, cy1)
    g = np.concatenate(geoms)
    x0, y0 = g.min(axis=0) - margin
    x1, y1 = g.max(axis=0) + margin
    return (max(x0, cx0), max(y0, cy0), min(x1, cx1), min(y1, cy1))


def scene_map_from_lines(
    curbstones: Mapping[str, np.ndarray],
    zebras: Mapping[str, np.ndarray] | None = None,
    stop_lines: Mapping[str, np.ndarray] | None = None,
    crosswalk_polygons: Mapping[str, np.ndarray] | None = None,
    *,
    scene_id: str = "",
    association: Mapping[str, str] | None = None,
    roi: Sequence[float] | None = None,
    config: LaneletConfig = _DEFAULT_CONFIG,
) -> LaneletImport:
    """Build a :class:`SceneMap` from map line strings (the steps of :mod:`.build`).

    Parameters
    ----------
    curbstones : mapping id -> ``(n, 2)`` curb polylines (metres)
    zebras : mapping id -> ``(n, 2)`` crosswalk border lines, optional
    stop_lines : mapping id -> ``(n, 2)`` stop lines, optional
    crosswalk_polygons : mapping id -> ``(m, 2)`` crosswalk polygons (crosswalk lanelets)
    scene_id : str
    association : mapping crosswalk id -> signal id, optional
    roi : (xmin, ymin, xmax, ymax), optional
        Default: see "Region of interest" in the module docstring.
    config : LaneletConfig
        Tolerances and defaults of the import (crosswalk source, zone sizes, ...).

    Returns
    -------
    LaneletImport

    Raises
    ------
    DataError
        When ``curbstones`` is empty (a ``ValueError``).
    ParameterError
        On a ``config`` that is not a :class:`LaneletConfig` or a bad association.
    """
    config = LaneletConfig.with_options(config)
    zebras = dict(zebras or {})
    stop_lines = dict(stop_lines or {})
    crosswalk_polygons = dict(crosswalk_polygons or {})
    curbstones = {str(k): np.asarray(v, dtype=np.float64) for k, v in curbstones.items()}
    if not curbstones:
        raise DataError("a map needs at least one curbstone line string")
    warnings: list[str] = []

    kept, centre, excluded = _find_corners(curbstones, config, warnings)
    curbs, specs, corner_curbs = _corner_curbs(kept, centre, curbstones)
    crosswalks, source = _map_crosswalks(config, crosswalk_polygons, zebras, stop_lines,
                                         list(curbstones.values()), centre, warnings)
    corners, zone_size = _attach_corners(specs, crosswalks, config, warnings)
    if roi is None:
        roi = _default_roi(crosswalks, corners, curbs, config.roi_margin)
    smap = SceneMap(curbs=curbs, corners=corners, crosswalks=crosswalks, roi=roi,
                    scene_id=scene_id)
    if association is not None:
        smap = with_association(smap, association)
    info = {
        "crosswalk_source": source,
        "corner_curbs": corner_curbs,
        "crosswalk_arms": crosswalk_arm_labels(smap),
        "zone_size": zone_size,
        "excluded_curbs": excluded,
        "warnings": warnings,
    }
    return LaneletImport(smap, info)
