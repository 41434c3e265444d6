"""The tolerances and defaults of the lanelet2 map import, gathered in one frozen dataclass."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace
from typing import Any

from ...exceptions import ParameterError

__all__ = ["LaneletConfig", "CROSSWALK_SOURCES"]

CROSSWALK_SOURCES = ("auto", "lanelets", "zebras", "stop_lines")
_SIGNED = ("zone_margin", "crosswalk_offset", "roi_margin")  # any finite value; others > 0


@dataclass(frozen=True)
class LaneletConfig:
    """How :func:`~bayes_casnsc.scene.lanelet.scene_map_from_lines` turns map lines into a map.

    Attributes
    ----------
    crosswalk_source : {"auto", "lanelets", "zebras", "stop_lines"}
        Where crosswalks come from; ``auto`` takes the first source that gives any.
    join_tol : float
        End-point distance (m) under which curbstones are chained.
    straight_tol_deg : float
        Heading tolerance (degrees) of a curb chain's straight part.
    max_bend : float
        The corner point lies at most this far (m) from its curb chain.
    sidewalk_width : float
        Assumed sidewalk width (m); the corner zone's side is at least
        ``sidewalk_width + 0.5``.
    zone_margin : float
        The zone reaches this far (m) past the far edge of each of its crosswalks.
    max_zone : float
        Largest zone side (m).
    crosswalk_offset, crosswalk_width : float
        Band (m) beyond each stop line that becomes a crosswalk (``stop_lines`` source): from
        ``crosswalk_offset`` to ``crosswalk_offset + crosswalk_width`` beyond the line.
    max_crosswalk_distance : float
        A corner's crosswalks lie at most this far (m) from its corner point.
    roi_margin : float
        Growth (m) of the default region of interest around the crosswalks and zones.
    doubles_back_deg : float
        A curbstone with a vertex turning by more than this (degrees) doubles back on itself
        and takes no part in corner finding.
    resample_step : float
        Resampling step (m) of curb chains when looking for their straight parts.
    heading_window : float
        Length (m) over which a chain's local heading is measured.
    reference_length : float
        The reference heading of a straight part is taken over its last this many metres.
    min_corner_angle_deg : float
        The two straight parts of a corner meet at an angle within
        ``[min_corner_angle_deg, 180 - min_corner_angle_deg]`` (degrees).
    zebra_max_angle_deg : float
        Two zebra lines pair into a crosswalk when their directions differ by less than this
        (degrees) ...
    zebra_min_gap, zebra_max_gap : float
        ... they lie this many metres apart ...
    zebra_min_overlap : float
        ... and overlap by at least this many metres along their direction.
    """

    crosswalk_source: str = "auto"
    join_tol: float = 0.5
    straight_tol_deg: float = 5.0
    max_bend: float = 30.0
    sidewalk_width: float = 4.0
    zone_margin: float = 0.8
    max_zone: float = 15.0
    crosswalk_offset: float = 1.0
    crosswalk_width: float = 6.0
    max_crosswalk_distance: float = 20.0
    roi_margin: float = 20.0
    doubles_back_deg: float = 150.0
    resample_step: float = 0.5
    heading_window: float = 1.0
    reference_length: float = 5.0
    min_corner_angle_deg: float = 45.0
    zebra_max_angle_deg: float = 15.0
    zebra_min_gap: float = 1.0
    zebra_max_gap: float = 12.0
    zebra_min_overlap: float = 1.0

    def __post_init__(self) -> None:
        if self.crosswalk_source not in CROSSWALK_SOURCES:
            raise ParameterError(
                f"crosswalk_source must be one of {CROSSWALK_SOURCES}, "
                f"got {self.crosswalk_source!r}")
        for f in fields(self):
            if f.name == "crosswalk_source":
                continue
            v = getattr(self, f.name)
            ok = isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)
            if f.name in _SIGNED:
                if not ok:
                    raise ParameterError(f"{f.name} must be a finite number, got {v!r}")
            elif not (ok and v > 0):
                raise ParameterError(f"{f.name} must be a positive number, got {v!r}")
        if self.zebra_min_gap > self.zebra_max_gap:
            raise ParameterError(
                f"zebra_min_gap must be <= zebra_max_gap, got {self.zebra_min_gap} > "
                f"{self.zebra_max_gap}")
        if not self.min_corner_angle_deg < 90.0:
            raise ParameterError(
                f"min_corner_angle_deg must be < 90, got {self.min_corner_angle_deg!r}")

    @classmethod
    def with_options(cls, config: LaneletConfig | None = None, **options: Any) -> LaneletConfig:
        """``config`` (default ``LaneletConfig()``) with the fields named in ``options`` replaced.

        Raises
        ------
        ParameterError
            On a name that is not a field (also a ``TypeError``) or a bad value.
        """
        base = cls() if config is None else config
        if not isinstance(base, cls):
            raise ParameterError(f"config must be a {cls.__name__}, got {type(base).__name__}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise ParameterError(
                f"unknown map option(s) {unknown}; expected fields of {cls.__name__}: "
                f"{sorted(names)}")
        return replace(base, **options) if options else base
