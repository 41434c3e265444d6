"""The frame the ASNSC grid lies in: the world, or each sample's nearest corner.

ASNSC learns its atoms on a grid over the scene's world coordinates, so the four corners of
one intersection (and several intersections) give different atoms for the same motion, and a
transition seen at one corner says nothing about another. In the *corner frame* every sample
is placed in the frame of its nearest corner before it is encoded or segmented:

.. math:: p' = R_c\\,(p - o_c), \\qquad u' = R_c\\,u,

with ``o_c`` the corner point and ``R_c`` the rotation whose rows are ``e_l`` and its left
normal (:func:`~bayes_casnsc.features.corner_frame`, the velocity frame of CASNSC-3). Walking
away from a corner along its ``l`` curb is then the same cells and directions at every
corner, so the atoms and the transition counts pool over corners and, in a pooled scene
(:func:`~bayes_casnsc.data.pooling.pool_scenes`), over intersections.

A track that passes from one corner's region to the next jumps in the corner frame; the jump
changes cells, not the track's samples or their order, and the segmentation's shortest-run
rule keeps it from creating one-sample atoms.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..data.tracks import Track
from ..exceptions import DataError
from ..features import corner_frame
from ..scene.scene import Scene

__all__ = ["FRAMES", "CornerFrame", "grid_frame"]

#: The frames of the dictionary's grid.
FRAMES = ("world", "corner")


class CornerFrame:
    """Each point in the frame of its nearest corner of ``scene``.

    Parameters
    ----------
    scene : Scene with corners
    """

    def __init__(self, scene: Scene):
        if scene is None or not scene.map.corners:
            name = "no scene" if scene is None else f"scene {scene.scene_id!r} has no corners"
            raise DataError(f"the corner frame places every sample in its nearest corner's "
                            f"frame, but {name}; pass a scene with corners or frame='world'")
        self.scene = scene
        self._origins = np.stack([c.point for c in scene.map.corner_list()])  # (C, 2)

    def map(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``xy : (n, 2)`` in their nearest corner's frame.

        Returns
        -------
        p : (n, 2) positions ``R_c (xy - o_c)``
        R : (n, 2, 2) rotations; a velocity ``u`` becomes ``R u``
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ci = self.scene.map.nearest_corner(xy)
        R = corner_frame(xy, self.scene)  # (n, 2, 2)
        return np.einsum("nij,nj->ni", R, xy - self._origins[ci]), R

    def tracks(self, tracks: Sequence[Track]) -> list[Track]:
        """The tracks with every position in its corner's frame (same ids, times, rows)."""
        return [tr.replace(xy=self.map(tr.xy)[0]) for tr in tracks]


def grid_frame(frame: str, scene: Scene | None) -> CornerFrame | None:
    """The map of ``frame`` (``"world"``: None, the identity; ``"corner"``: a
    :class:`CornerFrame` of ``scene``)."""
    if frame == "world":
        return None
    if frame == "corner":
        return CornerFrame(scene)
    raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
