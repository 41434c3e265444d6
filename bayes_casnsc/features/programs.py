"""Torch programs of the built-in feature sets, for the batched rollout.

Position-dependent parts use per-corner tables; the signal part is constant during a rollout
(signals are read at the prediction time), so it is a table ``tr (P, C)`` per pedestrian and
corner. Each program equals the numpy feature set of :mod:`.sets` (tested).
"""

from __future__ import annotations

import numpy as np
import torch

from ..scene.scene import Scene
from .sets import _need_corners, _rotation_rows, corner_signal_levels, traffic_light_feature

__all__ = ["batch_asnsc", "batch_casnsc1", "batch_casnsc2", "batch_casnsc3"]



def _torch_tables(scene: Scene, t_now: np.ndarray, name: str, dtype, device) -> dict:
    scene = _need_corners(scene, name)
    t = _numpy_tables(scene, t_now)
    return {k: torch.as_tensor(v, dtype=dtype, device=device) for k, v in t.items()}


def _numpy_tables(scene: Scene, t_now: np.ndarray) -> dict:
    """The tables of :func:`_torch_tables` as numpy arrays (one signal look-up for all
    pedestrians and corners)."""
    corners = scene.map.corner_list()
    P, C = t_now.shape[0], len(corners)
    levels = corner_signal_levels(scene, np.repeat(np.arange(C), P), np.tile(t_now, C))
    tr = traffic_light_feature(levels).reshape(C, P).T  # (P, C)
    pts = np.stack([c.point for c in corners])  # (C, 2)
    normals = np.stack([np.stack(c.normals) for c in corners])  # (C, 2, 2): rows n_l, n_r
    ang = np.array([np.arctan2(c.e_l[1], c.e_l[0]) for c in corners])
    rot = _rotation_rows(ang)  # (C, 2, 2)
    return {"tr": tr, "pts": pts, "normals": normals, "rot": rot,
            "pts_sq": (pts ** 2).sum(-1)}  # pts_sq (C,)


def _nearest(tab: dict, xy):
    """Nearest corner of each row, as in :meth:`SceneMap.nearest_corner`: ``(M,)``."""
    d2 = tab["pts_sq"][None, :] - 2.0 * xy @ tab["pts"].T  # (M, C), |xy|^2 is common
    return d2.argmin(-1)


def batch_asnsc(scene, t_now, dtype, device):
    return lambda xy, ped: (xy, None)


def batch_casnsc1(scene, t_now, dtype, device):
    tab = _torch_tables(scene, t_now, "casnsc1", dtype, device)

    def program(xy, ped):
        ci = _nearest(tab, xy)
        return torch.cat([xy, tab["tr"][ped, ci][:, None]], -1), None

    return program


def batch_casnsc2(scene, t_now, dtype, device):
    tab = _torch_tables(scene, t_now, "casnsc2", dtype, device)
    centre = tab["pts"].mean(0)
    R = torch.as_tensor(_rotation_rows(np.array([scene.map.orientation]))[0], dtype=dtype,
                        device=device)  # (2, 2)

    def program(xy, ped):
        ci = _nearest(tab, xy)
        X = torch.cat([(xy - centre) @ R.T, tab["tr"][ped, ci][:, None]], -1)
        return X, R.expand(xy.shape[0], 2, 2)

    return program


def batch_casnsc3(scene, t_now, dtype, device):
    tab = _numpy_tables(_need_corners(scene, "casnsc3"), t_now)
    P, C = tab["tr"].shape
    # one product gives, for every corner, [c_l, c_r, tr, |xy - p|^2 - |xy|^2]:
    # Y = xy W + bias[ped] with W (2, 4C) and bias (P, 4C)
    nrm, pts = tab["normals"], tab["pts"]  # (C, 2, 2), (C, 2)
    W = np.zeros((2, C, 4))
    W[:, :, 0], W[:, :, 1], W[:, :, 3] = nrm[:, 0].T, nrm[:, 1].T, -2.0 * pts.T
    bias = np.zeros((P, C, 4))
    bias[:, :, :2] = -(nrm @ pts[:, :, None])[:, :, 0]
    bias[:, :, 2] = tab["tr"]
    bias[:, :, 3] = tab["pts_sq"]
    kw = dict(dtype=dtype, device=device)
    W = torch.as_tensor(W.reshape(2, 4 * C), **kw)
    bias = torch.as_tensor(bias.reshape(P, 4 * C), **kw)
    rot = torch.as_tensor(tab["rot"], **kw)
    single = P == 1

    def program(xy, ped):
        Y = torch.addmm(bias if single else bias.index_select(0, ped), xy, W)
        Y = Y.view(-1, C, 4)  # (M, C, 4)
        ci = Y[:, :, 3].argmin(-1, keepdim=True)  # (M, 1) nearest corner, as SceneMap's
        X = Y.gather(1, ci[:, :, None].expand(-1, 1, 4))[:, 0, :3]  # (M, 3): c_l, c_r, tr
        return X, rot.index_select(0, ci[:, 0])

    return program
