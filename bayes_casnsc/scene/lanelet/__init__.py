"""Scene maps from lanelet2 OSM files (the SinD maps and similar HD maps).

:func:`load_lanelet_map` reads an OSM file with the ``lanelet2`` package (the optional
``maps`` extra) and turns its line strings into a :class:`~bayes_casnsc.scene.map.SceneMap`
that follows the conventions of :mod:`bayes_casnsc.scene.map` (and of the synthetic
intersection in :mod:`bayes_casnsc.data.synthetic`). The geometric part is plain
numpy/shapely and is exposed as :func:`scene_map_from_lines`, so it can be used (and tested)
without lanelet2. Its tolerances are the fields of :class:`LaneletConfig`.

Modules
-------
:mod:`.io`
    Reading the OSM file (projection to metres) and the loaders.
:mod:`.curbs`, :mod:`.corners`
    Chaining curbstones, their straight parts, the corner points, frames and ids.
:mod:`.crosswalks`
    Crosswalks from crosswalk lanelets, zebra pairs or stop lines; compass arms; signals.
:mod:`.zones`
    Each corner's two crosswalks and its zone on the sidewalk.
:mod:`.build`
    :func:`scene_map_from_lines`: the steps in order, and the region of interest.
:mod:`.config`
    :class:`LaneletConfig`.
"""

from .build import LaneletImport, scene_map_from_lines
from .config import LaneletConfig
from .crosswalks import crosswalk_arm_labels, with_association
from .io import import_lanelet_map, load_lanelet_map, read_lanelet_lines

__all__ = [
    "LaneletImport", "LaneletConfig", "load_lanelet_map", "import_lanelet_map",
    "read_lanelet_lines", "scene_map_from_lines", "with_association", "crosswalk_arm_labels",
]
