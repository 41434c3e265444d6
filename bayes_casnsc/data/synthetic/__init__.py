"""A seeded simulator of pedestrians at a four-way signalized intersection.

The simulator returns the same :class:`~bayes_casnsc.data.tracks.TrackSet` and
:class:`~bayes_casnsc.scene.scene.Scene` objects as real data, plus the ground truth that real
data lacks: a route-segment label per sample and, per track, the true choice probabilities at
the decision instant (so calibration can be checked against the truth).

Modules
-------
:mod:`.geometry`
    The intersection layout (local frame, curbs, crosswalks, corner zones) and the scene.
:mod:`.signal_plan`
    The fixed-time programme of the two pedestrian signals.
:mod:`.behaviour`
    Behaviour parameters, the two route-choice models and the per-pedestrian draws.
:mod:`.labels`
    Route-segment labels (24 segments, 56 routes).
:mod:`.paths`, :mod:`.motion`, :mod:`.waiting`
    Route centre lines; the walking clock (speed, wander); waiting for green.
:mod:`.pedestrian`
    The simulation of one pedestrian, step by step.
:mod:`.simulate`
    :func:`simulate_intersection` (one recording) and :func:`make_dataset` (a train/test split).
:mod:`.classify`
    :func:`classify_first_route`: which first route a future path takes.
:mod:`.oracle`
    :class:`RouteOracle`: the true route probabilities over the routes, the best a predictor
    of the first decision can reach.
"""

from .behaviour import (
    ROUTES,
    SECOND_ROUTES,
    Behaviour,
    choice_probabilities,
    second_choice_probabilities,
)
from .classify import classify_first_route
from .geometry import (
    ARM_NAMES,
    CORNER_IDS,
    CROSSWALK_IDS,
    DEFAULT_GEOMETRY,
    SIGNAL_IDS,
    TRANSFER_GEOMETRY,
    IntersectionGeometry,
    build_scene,
    walkable_area,
)
from .labels import N_SEGMENTS, approach_label, crossing_label, departure_label, segment_name
from .oracle import RouteOracle
from .signal_plan import SignalPlan
from .simulate import SyntheticDataset, make_dataset, simulate_intersection

__all__ = [
    "IntersectionGeometry", "SignalPlan", "Behaviour", "SyntheticDataset",
    "DEFAULT_GEOMETRY", "TRANSFER_GEOMETRY",
    "ROUTES", "SECOND_ROUTES", "CORNER_IDS", "ARM_NAMES", "CROSSWALK_IDS", "SIGNAL_IDS",
    "N_SEGMENTS",
    "simulate_intersection", "make_dataset", "choice_probabilities",
    "second_choice_probabilities", "build_scene",
    "walkable_area", "segment_name", "approach_label", "crossing_label", "departure_label",
    "classify_first_route", "RouteOracle",
]
