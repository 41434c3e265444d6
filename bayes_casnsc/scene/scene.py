"""A scene: the static map plus the signal timeline of one recording."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .map import SceneMap
from .signals import SignalTimeline

__all__ = ["Scene"]


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything about one intersection that is not a track.

    Attributes
    ----------
    map : SceneMap
    signals : SignalTimeline
    scene_id : str
    info : mapping
        Free metadata (e.g. how a signal association was obtained).
    """

    map: SceneMap
    signals: SignalTimeline = field(default_factory=SignalTimeline.empty)
    scene_id: str = ""
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.map, SceneMap):
            raise TypeError(f"Scene.map must be a SceneMap, got {type(self.map).__name__}")
        if not isinstance(self.signals, SignalTimeline):
            raise TypeError(
                f"Scene.signals must be a SignalTimeline, got {type(self.signals).__name__}"
            )
        object.__setattr__(self, "info", dict(self.info))
        known = set(self.signals.signal_ids)
        if known:
            for cw in self.map.crosswalks.values():
                if cw.signal_id is not None and cw.signal_id not in known:
                    raise ValueError(
                        f"crosswalk {cw.id!r} names signal {cw.signal_id!r}, which the signal "
                        f"timeline lacks (it has {sorted(known)}): this map does not look like "
                        "the map of these signals")

    def to_dict(self) -> dict:
        """The JSON scene document (schema in :mod:`bayes_casnsc.data.io`)."""
        return {
            "format": "bayes_casnsc.scene/1",
            "scene_id": self.scene_id,
            "map": self.map.to_dict(),
            "signals": self.signals.to_dict(),
            "info": dict(self.info),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scene:
        if not isinstance(d, Mapping):
            raise TypeError(f"scene JSON must be an object, got {type(d).__name__}")
        fmt = d.get("format")
        if fmt != "bayes_casnsc.scene/1":
            raise ValueError(f"not a bayes_casnsc scene file: format is {fmt!r}, expected 'bayes_casnsc.scene/1'")
        if "map" not in d:
            raise ValueError("scene JSON lacks the 'map' object")
        signals = d.get("signals")
        info = d.get("info")
        info = {} if info is None else info
        if not isinstance(info, Mapping):
            raise ValueError(f"scene JSON: 'info' must be an object, got {type(info).__name__}")
        return cls(
            map=SceneMap.from_dict(d["map"]),
            signals=SignalTimeline.empty() if signals is None else SignalTimeline.from_dict(signals),
            scene_id=str(d.get("scene_id", "")),
            info=info,
        )
