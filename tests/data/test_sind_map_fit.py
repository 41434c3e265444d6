"""The fit of map and tracks of a SinD recording (issue 12, item 2): another intersection's
map is refused. Needs the SinD sample recordings (skipped without them)."""

import importlib.util
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from bayes_casnsc.data.sind import MAP_FIT_DISTANCE_M, MIN_MAP_FIT, load_recording, map_fit
from bayes_casnsc.exceptions import DataError

SIND = Path(os.environ.get("BAYES_CASNSC_SIND",
                           Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "sind"))
CHONGQING = SIND / "Chongqing" / "6_22_NR_1"
CHANGCHUN = SIND / "Changchun" / "changchun_pudong_507_009"
CHONGQING_MAP = SIND / "Chongqing" / "NR_ll2.osm"
CHANGCHUN_MAP = SIND / "Changchun" / "Changchun_Pudong.osm"
HAS_LANELET2 = importlib.util.find_spec("lanelet2") is not None
WRONG_MAP = "this map does not look like the map of this recording"


def _need(*folders):
    if not HAS_LANELET2:
        pytest.skip("lanelet2 not installed (pip install 'bayes_casnsc[maps]')")
    for folder in folders:
        if not (folder / "Ped_smoothed_tracks.csv").is_file():
            pytest.skip(f"SinD recording {folder} not found (set BAYES_CASNSC_SIND to the data "
                        "folder)")


def _renamed(src: Path, dst: Path) -> Path:
    """A copy of a recording folder under another name (no packaged association applies)."""
    dst.mkdir(parents=True)
    for f in src.iterdir():
        if f.is_file():
            shutil.copy(f, dst / f.name)
    return dst


def test_own_maps_fit():
    _need(CHONGQING, CHANGCHUN)
    for folder, expected in ((CHONGQING, 0.675), (CHANGCHUN, 0.978)):
        rec = load_recording(folder)
        assert rec.info["map_fit"] == pytest.approx(expected, abs=0.001)
        assert rec.info["map_fit"] > MIN_MAP_FIT + 0.15
        xy = np.concatenate([t.xy for t in rec.tracks])
        assert map_fit(xy, rec.scene.map, MAP_FIT_DISTANCE_M) == rec.info["map_fit"]


def test_chongqing_tracks_under_changchuns_map_are_refused(tmp_path):
    _need(CHONGQING, CHANGCHUN)
    folder = _renamed(CHONGQING, tmp_path / "city" / "renamed_recording")
    with pytest.raises(DataError, match=rf"only 29.4% of the pedestrian samples lie within 3 m "
                                        rf"of its crosswalks and corner zones \(need 50%.*"
                                        rf"{WRONG_MAP}"):
        load_recording(folder, map_path=CHANGCHUN_MAP)


def test_changchun_tracks_under_chongqings_map_are_refused(tmp_path):
    _need(CHONGQING, CHANGCHUN)
    folder = _renamed(CHANGCHUN, tmp_path / "city" / "renamed_recording")
    with pytest.raises(DataError, match=rf"only 33.5% .*{WRONG_MAP}"):
        load_recording(folder, map_path=CHONGQING_MAP)


def test_a_packaged_association_naming_crosswalks_the_map_lacks():
    _need(CHONGQING, CHANGCHUN)
    # with the fit check off, the packaged association of 6_22_NR_1 meets Changchun's map
    with pytest.raises(DataError, match=rf"packaged signal association of recording "
                                        rf"'6_22_NR_1' .*names crosswalk\(s\) .*{WRONG_MAP}"):
        load_recording(CHONGQING, map_path=CHANGCHUN_MAP, min_map_fit=0.0)
