"""Scene geometry (curbs, corners, crosswalks) and traffic signals."""

from .map import Corner, Crosswalk, Curb, SceneMap
from .scene import Scene
from .signals import SignalState, SignalTimeline

__all__ = ["Corner", "Crosswalk", "Curb", "SceneMap", "Scene", "SignalState", "SignalTimeline"]
