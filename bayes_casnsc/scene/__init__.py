"""Scene geometry (curbs, corners, crosswalks), traffic signals and scene fingerprints."""

from .fingerprint import compare_fingerprints, scene_fingerprint
from .map import Corner, Crosswalk, Curb, SceneMap
from .scene import Scene
from .signals import SignalState, SignalTimeline

__all__ = ["Corner", "Crosswalk", "Curb", "SceneMap", "Scene", "SignalState", "SignalTimeline",
           "compare_fingerprints", "scene_fingerprint"]
