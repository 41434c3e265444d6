"""The simulator loop: one recording of many pedestrians, and the train/test dataset.

:func:`simulate_intersection` draws the signal phase and the spawn frames from the seed,
simulates every pedestrian with its own child generator (:func:`.pedestrian._simulate_one`),
and returns the tracks with the scene (map and signal timeline). :func:`make_dataset` splits
one such recording into train and test tracks.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import shapely

from ...exceptions import ParameterError
from ...scene.scene import Scene
from ...scene.signals import SignalState, SignalTimeline
from ..tracks import Track, TrackSet
from ._checks import _instance, _int, _number
from .behaviour import Behaviour
from .geometry import DEFAULT_GEOMETRY, SIGNAL_IDS, IntersectionGeometry, build_scene, walkable_area
from .motion import _smooth_kernel, _unit_kernel
from .pedestrian import _Context, _simulate_one
from .signal_plan import SignalPlan

__all__ = ["simulate_intersection", "SyntheticDataset", "make_dataset"]


def _check_distances(geometry: IntersectionGeometry, behaviour: Behaviour) -> None:
    """The spawn and end distances must fit the geometry's arms and zones."""
    z = geometry.zone_size
    lo, hi = behaviour.start_distance
    if lo < z + 3.0 or hi > geometry.arm_length:
        raise ParameterError(
            f"behaviour.start_distance {behaviour.start_distance} must lie within "
            f"[{z + 3.0:.2f}, {geometry.arm_length}] for this geometry (zone size + 3 m, arm length)")
    if behaviour.end_distance[0] < z or behaviour.end_distance[1] > geometry.arm_length:
        raise ParameterError(
            f"behaviour.end_distance {behaviour.end_distance} must lie within "
            f"[{z:.2f}, {geometry.arm_length}] for this geometry (zone size, arm length)")


def _track_time_bound(geometry: IntersectionGeometry, plan: SignalPlan, b: Behaviour) -> float:
    """A generous bound (s) of one track's duration, for the length of the signal programme."""
    z = geometry.zone_size
    s_bound = b.start_distance[1] + b.end_distance[1] + 4 * geometry.road_half_width + 6 * z + \
        2 * geometry.sidewalk_width + 10.0
    return s_bound / (0.75 * b.speed_range[0]) + 2 * (plan.cycle_s + b.reaction_delay_s[1]) \
        + 10.0


def _make_context(geometry: IntersectionGeometry, b: Behaviour, dt: float,
                  sig: dict) -> _Context:
    """Noise kernels and the walkable-area check shared by all pedestrians."""
    margin = 2.5 * b.wander_std + 0.1
    check = walkable_area(geometry, frame="local", arm_length=geometry.arm_length + 2.0)
    check = check.buffer(-margin)
    shapely.prepare(check)
    return _Context(
        geom=geometry, beh=b, dt=dt, sig=sig,
        k_speed=_unit_kernel(dt, b.speed_tau_s),
        k_wander=_smooth_kernel(dt, b.wander_tau_s),
        k_jitter=_unit_kernel(dt, 1.0), check=check,
    )


def _scene_info(seed: int, n_tracks: int, dt: float, duration_s: float, phase: float,
                geometry: IntersectionGeometry, plan: SignalPlan, b: Behaviour) -> dict:
    """``Scene.info`` of a simulated recording: the generator's arguments."""
    return {
        "generator": "bayes_casnsc.data.synthetic",
        "seed": seed,
        "n_tracks": n_tracks,
        "dt": dt,
        "duration_s": duration_s,
        "signal_phase_s": phase,
        "geometry": {k: (list(v) if isinstance(v, tuple) else v)
                     for k, v in asdict(geometry).items()},
        "signal_plan": {"cycle_s": plan.cycle_s, "green_s": plan.green_s,
                        "yellow_s": plan.yellow_s, "p2_shift_s": plan.shift},
        "behaviour": {k: (list(v) if isinstance(v, tuple) else v)
                      for k, v in asdict(b).items()},
    }


def _timeline(sig: dict, t_end: float) -> SignalTimeline:
    """The signal state changes up to ``t_end`` as a :class:`SignalTimeline`."""
    return SignalTimeline(
        {sid: [(float(tt), SignalState(int(st)).name.lower())
               for tt, st in zip(*sig[sid]) if tt <= t_end]
         for sid in SIGNAL_IDS},
        t_end=t_end,
    )


def simulate_intersection(
    n_tracks: int,
    seed: int = 0,
    geometry: IntersectionGeometry = DEFAULT_GEOMETRY,
    plan: SignalPlan | None = None,
    behaviour: Behaviour | None = None,
    dt: float = 0.1,
    duration_s: float | None = None,
    scene_id: str = "synthetic",
) -> tuple[TrackSet, Scene]:
    """Simulate one recording of pedestrians at the signalized intersection.

    Parameters
    ----------
    n_tracks : int
        Number of pedestrians (>= 1).
    seed : int
        Seed (>= 0) of ``numpy.random.default_rng``; the output is a pure function of the seed
        and the parameters.
    geometry : IntersectionGeometry
    plan : SignalPlan, optional
        Default ``SignalPlan()``; its phase is drawn from the seed unless ``plan.phase_s``.
    behaviour : Behaviour, optional
        Default ``Behaviour()``.
    dt : float
        Sampling step in seconds (0.1: 10 Hz). Times are multiples of ``dt`` (a global frame
        grid), so tracks that overlap in time share sample times.
    duration_s : float, optional
        Length of the window in which pedestrians spawn (default ``8 * n_tracks`` s, so several
        pedestrians are present at any time).
    scene_id : str
        Set on the scene and on every track.

    Returns
    -------
    tracks : TrackSet
        ``n_tracks`` tracks with ids ``syn0000, syn0001, ...`` in order of spawn time; each has
        ``t : (T,)``, ``xy : (T, 2)`` (world frame), ``labels : (T,)`` (see
        :mod:`bayes_casnsc.data.synthetic.labels`) and ``info``. First decision: ``route``,
        ``start_corner``, ``start_arm``, ``decision_time``, ``choice_probs``,
        ``signal_states`` and ``crosswalks`` (``ahead`` / ``turn``), ``crosswalk`` (the one
        crossed first, ``None`` for ``walk_on``), ``waited_s`` and ``crossed_on_red`` (first
        crossing). Second decision (all ``None`` for ``walk_on``): ``second_route``,
        ``second_corner`` (the far corner), ``second_decision_time``,
        ``second_choice_probs``, ``second_signal_state`` and ``second_crosswalk`` (the far
        corner's other crosswalk, the one ``cross_other`` takes), ``second_waited_s`` and
        ``second_crossed_on_red`` (second crossing; 0 / ``False`` without one).
        ``end_corner`` and ``end_arm`` give the final departure segment (where the track
        ends) and ``speed`` the preferred speed.
    scene : Scene
        The map and the signal timeline covering ``[0, t_end]``, ``t_end`` the end of the last
        track.

    Raises
    ------
    ParameterError
        On invalid arguments (a ``ValueError``; the message names the value).
    """
    n_tracks = _int("n_tracks", n_tracks, 1)
    seed = _int("seed", seed, 0)
    _instance("geometry", geometry, IntersectionGeometry)
    plan = _instance("plan", SignalPlan() if plan is None else plan, SignalPlan)
    b = _instance("behaviour", Behaviour() if behaviour is None else behaviour, Behaviour)
    dt = _number("dt", dt, lo=0.0, lo_open=True, hi=1.0)
    duration_s = _number("duration_s", 8.0 * n_tracks if duration_s is None else duration_s,
                         lo=0.0, lo_open=True)
    if not isinstance(scene_id, str):
        raise ParameterError(f"scene_id must be a string, got {scene_id!r}")
    _check_distances(geometry, b)

    ss_global, ss_tracks = np.random.SeedSequence(seed).spawn(2)
    rng = np.random.default_rng(ss_global)
    phase = float(rng.uniform(0.0, plan.cycle_s)) if plan.phase_s is None else float(plan.phase_s)
    n_frames = max(1, int(math.floor(duration_s / dt)))
    frames = np.sort(rng.integers(0, n_frames, size=n_tracks))
    sig = plan.changes(phase, frames[-1] * dt + _track_time_bound(geometry, plan, b))
    ctx = _make_context(geometry, b, dt, sig)
    sims = [
        _simulate_one(np.random.default_rng(child), int(f), ctx)
        for child, f in zip(ss_tracks.spawn(n_tracks), frames)
    ]

    t_end = max(float(r["t"][-1]) for r in sims)
    info = _scene_info(seed, n_tracks, dt, duration_s, phase, geometry, plan, b)
    scene = build_scene(geometry, _timeline(sig, t_end), scene_id=scene_id, info=info)
    digits = max(4, len(str(n_tracks - 1)))
    tracks = TrackSet(
        Track(track_id=f"syn{i:0{digits}d}", t=r["t"], xy=r["xy"], scene_id=scene_id,
              labels=r["labels"], info=r["info"])
        for i, r in enumerate(sims)
    )
    return tracks, scene


@dataclass(frozen=True)
class SyntheticDataset:
    """Train/test split of one simulated recording.

    Attributes
    ----------
    train, test : TrackSet
        Disjoint sets of tracks (in id order).
    scene : Scene
    geometry : IntersectionGeometry
    """

    train: TrackSet
    test: TrackSet
    scene: Scene
    geometry: IntersectionGeometry


def make_dataset(seed: int = 0, n_train: int = 218, n_test: int = 55,
                 geometry: IntersectionGeometry = DEFAULT_GEOMETRY,
                 **kwargs: Any) -> SyntheticDataset:
    """Simulate ``n_train + n_test`` pedestrians in one recording and split them.

    The split is a seeded random permutation (independent of the simulation's own draws), so
    train and test tracks share the scene and interleave in time. 218 training trajectories
    match the paper.

    Parameters
    ----------
    seed : int
    n_train : int
        >= 1.
    n_test : int
        >= 0.
    geometry : IntersectionGeometry
    **kwargs
        Passed to :func:`simulate_intersection` (``plan``, ``behaviour``, ``dt``,
        ``duration_s``, ``scene_id``).

    Returns
    -------
    SyntheticDataset
    """
    n_train = _int("n_train", n_train, 1)
    n_test = _int("n_test", n_test, 0)
    seed = _int("seed", seed, 0)
    bad = set(kwargs) - {"plan", "behaviour", "dt", "duration_s", "scene_id"}
    if bad:
        raise ParameterError(f"unknown argument(s) for simulate_intersection: {sorted(bad)}")
    tracks, scene = simulate_intersection(n_train + n_test, seed=seed, geometry=geometry,
                                          **kwargs)
    perm = np.random.default_rng([seed, 0x5EED]).permutation(len(tracks))
    ids = tracks.ids
    train_idx, test_idx = np.sort(perm[:n_train]), np.sort(perm[n_train:])
    return SyntheticDataset(
        train=tracks.subset(ids[i] for i in train_idx),
        test=tracks.subset(ids[i] for i in test_idx),
        scene=scene,
        geometry=geometry,
    )
