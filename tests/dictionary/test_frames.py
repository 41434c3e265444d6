"""The corner frame of the dictionary's grid: known answers (a corner's own frame), pooling
(the same walk at two corners is one encoding), invariance (a moved scene), errors."""

import numpy as np
import pytest
import torch
from helpers import moved_scene

from bayes_casnsc import CASNSC
from bayes_casnsc.data import Track
from bayes_casnsc.dictionary.frames import CornerFrame, grid_frame
from bayes_casnsc.dictionary.grid import GridSpec, encode_tracks, grid_samples
from bayes_casnsc.dictionary.segmentation import segment_tracks
from bayes_casnsc.exceptions import DataError, ParameterError
from bayes_casnsc.scene import Scene, SceneMap


def walk_from(corner, along, start=1.0, n=60, speed=1.3, dt=0.1, tid="w"):
    """A straight walk leaving ``corner`` along unit direction ``along`` (from ``start`` m)."""
    s = start + speed * dt * np.arange(n)
    return Track(tid, dt * np.arange(n), corner.point + s[:, None] * along[None])


def test_a_corner_point_is_the_origin_and_e_l_the_x_axis(small_dataset):
    fr = CornerFrame(small_dataset.scene)
    for c in small_dataset.scene.map.corner_list():
        left = np.array([-c.e_l[1], c.e_l[0]])
        xy = np.stack([c.point + 0.5 * c.e_l, c.point + 0.5 * left])
        p, R = fr.map(xy)
        np.testing.assert_allclose(p, [[0.5, 0.0], [0.0, 0.5]], atol=1e-12)
        np.testing.assert_allclose(R[0] @ c.e_l, [1.0, 0.0], atol=1e-12)


def test_the_same_walk_at_two_corners_is_one_encoding(small_dataset):
    scene = small_dataset.scene
    a, b = scene.map.corner_list()[:2]
    ta, tb = walk_from(a, a.e_l, tid="a"), walk_from(b, b.e_l, tid="b")
    grid = GridSpec.from_bounds((-20, -20, 20, 20), 2.0)
    Z = encode_tracks([ta, tb], grid, 0.1, frame=CornerFrame(scene))
    assert Z[0].abs().sum() > 0
    torch.testing.assert_close(Z[0], Z[1], atol=1e-9, rtol=0)
    # in the world frame they are two different encodings
    wgrid = GridSpec.from_bounds(scene.map.roi, 2.0)
    W = encode_tracks([ta, tb], wgrid, 0.1)
    assert (W[0] - W[1]).abs().max() > 0.5
    # and the segmentation gives them the same labels
    atoms = Z[:1].clone()
    seg = segment_tracks([ta, tb], atoms, torch.ones(2, 1), grid, 0.1, min_length=5,
                         frame=CornerFrame(scene))
    np.testing.assert_array_equal(seg.labels[0], seg.labels[1])


def test_grid_samples_follow_a_moved_scene(small_dataset):
    scene = small_dataset.scene
    moved = moved_scene(scene, 250.0, -80.0)
    grid = GridSpec.from_bounds((-40, -40, 40, 40), 2.0)
    for tr in small_dataset.train[:5]:
        u0, m0, c0 = grid_samples(tr, grid, 0.1, 0.2, CornerFrame(scene))
        u1, m1, c1 = grid_samples(tr.replace(xy=tr.xy + [250.0, -80.0]), grid, 0.1, 0.2,
                                  CornerFrame(moved))
        np.testing.assert_allclose(u0, u1, atol=1e-9)
        np.testing.assert_array_equal(m0, m1)
        np.testing.assert_array_equal(c0, c1)


def test_a_corner_frame_fit_learns_its_grid_in_corner_coordinates(small_dataset):
    ds = small_dataset
    m = CASNSC(feature_set="casnsc3", frame="corner", n_atoms=6, dict_max_iter=20,
               gp_iters=3, max_points_per_gp=30)
    stage = m.learn_dictionary(ds.train[:40], ds.scene)
    p = np.concatenate([CornerFrame(ds.scene).map(tr.xy)[0] for tr in stage.tracks])
    g = stage.grid
    assert g.x0 <= p[:, 0].min() and g.x0 + g.n_cols * g.cell >= p[:, 0].max()
    # the canonical region is smaller than the scene's: a quarter of the intersection
    assert g.n_cols * g.cell < ds.scene.map.roi[2] - ds.scene.map.roi[0]
    assert len(stage.segmentation.labels) == len(stage.tracks)


def test_the_corner_frame_needs_corners(small_dataset):
    bare = Scene(SceneMap(roi=(0, 0, 10, 10)))
    with pytest.raises(DataError, match="corners"):
        CornerFrame(bare)
    with pytest.raises(DataError, match="no scene"):
        grid_frame("corner", None)
    assert grid_frame("world", None) is None
    with pytest.raises(ParameterError, match="frame"):
        CASNSC(frame="corner").fit(small_dataset.train[:10])
    with pytest.raises(ParameterError, match="frame"):
        CASNSC(frame="polar").fit(small_dataset.train[:10])
