"""Programs of the built-in feature sets, for the batched rollout: array-generic (torch
tensors or numpy arrays in, the same kind out; :mod:`bayes_casnsc.arrays`).

Position-dependent parts use per-corner tables; the signal part is constant during a rollout
(signals are read at the prediction time), so it is a table ``tr (P, C)`` per pedestrian and
corner. Each program equals the numpy feature set of :mod:`.sets` (tested).
"""

from __future__ import annotations

import numpy as np
import torch

from ..arrays import as_numpy, namespace, rows_at, take_rows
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


def _both(tab: dict, device) -> tuple[dict, dict | None]:
    """``(tab, numpy views of tab)`` (the numpy side only on a CPU device): a program takes
    its tables by its input's kind (:mod:`bayes_casnsc.arrays`; two closure variables, so
    that a torch trace of a program never reads the numpy side)."""
    if torch.device(device).type != "cpu":
        return tab, None
    return tab, {k: as_numpy(v) for k, v in tab.items()}


def _nearest(tab: dict, xy):
    """Nearest corner of each row, as in :meth:`SceneMap.nearest_corner`: ``(M,)``."""
    d2 = tab["pts_sq"][None, :] - 2.0 * xy @ tab["pts"].T  # (M, C), |xy|^2 is common
    return d2.argmin(-1)


def _generic(program):
    """Mark a program as array-generic: it takes numpy arrays as well as tensors (and
    returns the same kind), so the rollout may run it on numpy (``program.arrays``)."""
    program.arrays = True
    return program


def batch_asnsc(scene, t_now, dtype, device):
    return _generic(lambda xy, ped: (xy, None))


def batch_casnsc1(scene, t_now, dtype, device):
    tab_t, tab_n = _both(_torch_tables(scene, t_now, "casnsc1", dtype, device), device)

    def program(xy, ped):
        xp = namespace(xy)
        tab = tab_n if xp is np else tab_t
        ci = _nearest(tab, xy)
        return xp.concatenate([xy, tab["tr"][ped, ci][:, None]], -1), None

    return _generic(program)


def batch_casnsc2(scene, t_now, dtype, device):
    tab = _torch_tables(scene, t_now, "casnsc2", dtype, device)
    tab["centre"] = tab["pts"].mean(0)
    tab["R"] = torch.as_tensor(_rotation_rows(np.array([scene.map.orientation]))[0],
                               dtype=dtype, device=device)  # (2, 2)
    tab["RT"] = tab["R"].T.contiguous()
    tab_t, tab_n = _both(tab, device)

    def program(xy, ped):
        xp = namespace(xy)
        tab = tab_n if xp is np else tab_t
        ci = _nearest(tab, xy)
        X = xp.concatenate([(xy - tab["centre"]) @ tab["RT"], tab["tr"][ped, ci][:, None]], -1)
        R = tab["R"][None]
        return X, (np.broadcast_to(R, (xy.shape[0], 2, 2)) if xp is np
                   else R.expand(xy.shape[0], 2, 2))

    return _generic(program)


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
    tab_t, tab_n = _both({"W": torch.as_tensor(W.reshape(2, 4 * C), **kw),
                          "bias": torch.as_tensor(bias.reshape(P, 4 * C), **kw),
                          "rot": torch.as_tensor(tab["rot"], **kw)}, device)
    single = P == 1

    def program(xy, ped):
        tab = tab_n if isinstance(xy, np.ndarray) else tab_t
        Y = xy @ tab["W"] + (tab["bias"] if single else take_rows(tab["bias"], ped))
        Y = Y.reshape(-1, C, 4)  # (M, C, 4)
        ci = Y[:, :, 3].argmin(-1)  # (M,) nearest corner, as SceneMap's
        X = rows_at(Y, ci)[:, :3]  # (M, 3): c_l, c_r, tr
        return X, take_rows(tab["rot"], ci)

    return _generic(program)
