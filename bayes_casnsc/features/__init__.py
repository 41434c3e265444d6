"""Transition features and the registry of named feature sets.

A feature set maps positions ``xy : (n, 2)``, signal-query times ``t : (n,)`` and a
:class:`~bayes_casnsc.scene.Scene` to transition features ``X : (n, d)``, the inputs of the
GP motion patterns (Habibi et al., Sec. IV). The dictionary never uses them: it is always
learned on the grid encoding.

Training features use each sample's own time. At prediction time the predictor passes the
prediction time ``t_now`` for every rollout step: the signal state is the one observed when
the prediction is made, while position-dependent features are recomputed at each new
position.

Built in (Habibi et al., Sec. IV-B):

============  ====================  ===============================================
name          features              meaning
============  ====================  ===============================================
``asnsc``     ``(x, y)``            position in the scene frame (ASNSC)
``casnsc1``   ``(x, y, tr)``        position and pedestrian traffic light
``casnsc2``   ``(x', y', tr)``      position in the curb-aligned frame (from the centre)
``casnsc3``   ``(c_l, c_r, tr)``    signed distances to the nearest corner's curbs
============  ====================  ===============================================

Traffic-light encoding
----------------------
``tr`` describes the two crosswalks of the nearest corner, in corner-relative order
(``l`` first, see :class:`~bayes_casnsc.scene.map.Corner`): with ``g = 0`` red, ``0.5``
yellow or unknown, ``1`` green, ``tr = 2 g_l + g_r - 1.5``. It is a two-bit code on one axis:
complementary phases (the paper's case, ``T2 = not T1``) map to ``+-0.5``, as a single
dimension suffices there; phases that switch together (an exclusive pedestrian phase, as in
SinD Chongqing) map to ``+-1.5``, so "all green" and "all red" stay apart. A corner with a
single crosswalk uses ``g_r = g_l``; one with none, or a crosswalk without a signal id, uses
``0.5`` (unknown). A crosswalk naming a signal that the timeline lacks is an error.

Velocity frames
---------------
``casnsc2`` and ``casnsc3`` also express the GP targets (unit velocities) in a scene-relative
frame: the curb-aligned frame for ``casnsc2``, the nearest corner's frame (``e_l`` and its
left normal) for ``casnsc3``; rollouts rotate the predicted velocity back to the world. With
world-frame velocities, position-free features could not carry a model to a rotated scene
(the paper's GPs map to world ``v_x, v_y``; measured on the synthetic transfer geometry, that
fails on straight walks). ``asnsc`` and ``casnsc1`` use world velocities.

Register your own with :func:`register_feature_set`, e.g.::

    def speed_limit_zone(xy, t, scene):
        return np.c_[xy, my_zone_value(xy)]

    register_feature_set(FeatureSet("my_set", ("x", "y", "zone"), speed_limit_zone,
                                    needs_scene=True))
    CASNSC(feature_set="my_set").fit(tracks, scene)
"""

from .programs import batch_asnsc, batch_casnsc1, batch_casnsc2, batch_casnsc3
from .registry import (
    FeatureSet,
    available_feature_sets,
    get_feature_set,
    register_feature_set,
    to_velocity_frame,
)
from .sets import (
    _casnsc1,
    _casnsc2,
    _casnsc3,
    _curb_aligned_frame,
    _position,
    corner_frame,
    corner_signal_levels,
    curb_distance_features,
    curbside_orientation_features,
    traffic_light_feature,
)

__all__ = [
    "FeatureSet", "register_feature_set", "get_feature_set", "available_feature_sets",
    "corner_signal_levels", "traffic_light_feature", "curb_distance_features",
    "curbside_orientation_features", "corner_frame", "to_velocity_frame",
]

register_feature_set(FeatureSet("asnsc", ("x", "y"), _position, needs_scene=False,
                                description="position in the scene frame (ASNSC)", method="ASNSC",
                                batch=batch_asnsc, poolable=True))
register_feature_set(FeatureSet("casnsc1", ("x", "y", "tr"), _casnsc1, needs_scene=True,
                                description="position and pedestrian traffic light (CASNSC-1)",
                                method="CASNSC-1",
                                batch=batch_casnsc1, poolable=True))
register_feature_set(FeatureSet("casnsc2", ("x'", "y'", "tr"), _casnsc2, needs_scene=True,
                                description="curbside orientation and traffic light (CASNSC-2)",
                                method="CASNSC-2",
                                frame=_curb_aligned_frame, batch=batch_casnsc2))
register_feature_set(FeatureSet("casnsc3", ("c_l", "c_r", "tr"), _casnsc3, needs_scene=True,
                                description="relative distance to curbside and traffic light "
                                            "(CASNSC-3)", method="CASNSC-3", frame=corner_frame,
                                batch=batch_casnsc3, poolable=True))
