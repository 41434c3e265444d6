"""Tracks, windows, file formats and the synthetic intersection."""

from .io import read_scene_json, read_tracks_csv, write_scene_json, write_tracks_csv
from .tracks import DEFAULT_DT, DEFAULT_FUTURE_S, DEFAULT_OBS_S, Track, TrackSet, Window

__all__ = [
    "DEFAULT_DT", "DEFAULT_FUTURE_S", "DEFAULT_OBS_S", "Track", "TrackSet", "Window",
    "read_scene_json", "read_tracks_csv", "write_scene_json", "write_tracks_csv",
]
