"""The ETH/UCY text format reader (small files written by the tests)."""

import numpy as np
import pytest

from bayes_casnsc.data.ethucy import read_ethucy
from bayes_casnsc.data.spec import load_data_spec
from bayes_casnsc.exceptions import DataError


def _write(path, peds, step=10, start=780):
    lines = []
    for pid, (n, x0, gap_at) in peds.items():
        for k in range(n):
            f = start + step * (k + (5 if gap_at is not None and k >= gap_at else 0))
            lines.append(f"{float(f)}\t{float(pid)}\t{x0 + 0.52 * k:.3f}\t{1.0 + 0.01 * k:.3f}")
    path.write_text("\n".join(sorted(lines, key=lambda s: float(s.split()[0]))) + "\n")


def test_frames_become_seconds_from_the_modal_step(tmp_path):
    p = tmp_path / "eth.txt"
    _write(p, {1: (20, 0.0, None), 2: (12, 5.0, 6), 3: (1, 9.0, None)})
    tracks, info = read_ethucy(p)
    assert info["frame_step"] == 10 and info["dt"] == pytest.approx(0.4)
    assert info["n_pedestrians"] == 3 and info["n_short"] == 1 and info["n_split"] == 1
    assert sorted(tracks.ids) == ["1", "2_a", "2_b"]
    tr = tracks.by_id("1")
    np.testing.assert_allclose(np.diff(tr.t), 0.4)
    np.testing.assert_allclose(np.diff(tr.xy[:, 0]) / np.diff(tr.t), 1.3)  # 0.52 m per 0.4 s
    # fps= overrides the 2.5 Hz rule
    tr25 = read_ethucy(p, fps=25.0)[0].by_id("1")
    np.testing.assert_allclose(np.diff(tr25.t), 0.4)
    tr10 = read_ethucy(p, fps=10.0)[0].by_id("1")
    np.testing.assert_allclose(np.diff(tr10.t), 1.0)
    # a folder of files, and the data spec
    _write(tmp_path / "hotel.txt", {7: (15, 0.0, None)}, step=6)
    both, info2 = read_ethucy(tmp_path)
    assert {"eth:1", "hotel:7"} <= set(both.ids)
    np.testing.assert_allclose(np.diff(both.by_id("hotel:7").t), 0.4)  # its own frame step
    data = load_data_spec(f"ethucy:{p}")
    assert data.scene is None and data.name == "ethucy:eth.txt" and len(data.tracks) == 3
    assert len(load_data_spec(f"ethucy:{p},fps=25").tracks) == 3


def test_bad_files_are_refused_with_the_line(tmp_path):
    p = tmp_path / "bad.txt"
    p.write_text("780 1 8.4\n")
    with pytest.raises(DataError, match="bad.txt:1: expected 'frame ped_id x y'"):
        read_ethucy(p)
    p.write_text("780 1 8.4 x\n")
    with pytest.raises(DataError, match="non-numeric"):
        read_ethucy(p)
    p.write_text("780 1 8.4 1\n780 1 8.5 1\n")
    with pytest.raises(DataError, match="two annotations in one frame"):
        read_ethucy(p)
    with pytest.raises(FileNotFoundError):
        read_ethucy(tmp_path / "missing.txt")
    with pytest.raises(ValueError, match="fps must be a number"):
        load_data_spec(f"ethucy:{p},fps=fast")
