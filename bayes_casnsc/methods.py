"""The methods of the comparison table and their light ("quick") fit sizes.

The rows are constant velocity (``CVM``), on simulated data the route oracle (``Oracle``),
the training data's intent class frequencies beside constant velocity's path (``Base rates``,
:class:`~bayes_casnsc.baselines.BaseRates`), CASNSC with each table feature set (row names from
the feature-set registry: :attr:`~bayes_casnsc.features.FeatureSet.method_name`), ``ASNSC-CV``
(ASNSC with the constant-velocity prior mean and the keep-going behaviour: needs no map) and
B-CASNSC-3, the project's model (CASNSC-3 features, the Bayesian transition model, the
constant-velocity prior mean, keep-going and waiting as categories).

:data:`QUICK` holds the CASNSC parameters of a quick run (``--quick``): a smaller dictionary,
fewer GP optimiser steps and fewer inducing points per GP pattern than the estimator's
defaults. :data:`QUICK_ARD` is the lighter set of the ARD relevance report, which fits
every feature set on the same tracks.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

from .validation import check_bool, check_number

__all__ = ["QUICK", "QUICK_ARD", "quick_transitions", "TABLE_FEATURE_SETS", "BAYES_PREFIX",
           "standard_methods"]

#: CASNSC parameters of a quick run (read-only).
QUICK: Mapping[str, int] = MappingProxyType(
    dict(gp_iters=20, max_points_per_gp=100, dict_max_iter=60, n_atoms=16))


def quick_transitions():
    """The Pyro models' inference settings of a quick run (the rows that fit one: the
    transition model and the behaviour categorical): 300 SVI steps and 200 posterior draws
    instead of 1000 and 500."""
    from .transitions import TransitionModelConfig

    return TransitionModelConfig(svi_steps=300, num_samples=200)


#: CASNSC parameters of a quick ARD relevance report (four fits on the same tracks).
QUICK_ARD: Mapping[str, int] = MappingProxyType(
    dict(n_atoms=8, gp_iters=10, max_points_per_gp=60, dict_max_iter=30))

#: Feature sets with a CASNSC row in the table, in row order.
TABLE_FEATURE_SETS = ("asnsc", "casnsc1", "casnsc2", "casnsc3")

#: Row-name prefix of CASNSC with the Bayesian transition model ("B-CASNSC-3").
BAYES_PREFIX = "B-"


def standard_methods(quick: bool = False, seed: int = 0, scene_available: bool = True,
                     progress: bool = False, obs_s: float | None = None,
                     horizon_s: float | None = None, oracle_tracks: Any = None,
                     pooled: bool = False
                     ) -> tuple[dict[str, Callable[[], Any]], list[str]]:
    """Factories of the table's methods by row name, and the rows skipped (with why).

    Parameters
    ----------
    quick : fit with :data:`QUICK` (and the Pyro models with :func:`quick_transitions`)
        instead of the estimator's defaults
    seed : seed of every CASNSC fit
    scene_available : without a scene, the rows whose feature set needs one are skipped
    progress : progress bars during the fits
    obs_s, horizon_s : observation and prediction horizons of every row (seconds; default
        the estimators' 2.5 s and 5 s)
    oracle_tracks : simulated tracks with the simulator's truth (``info["choice_probs"]``),
        or None: an ``Oracle`` row after ``CVM``
        (:class:`~bayes_casnsc.data.synthetic.RouteOracle`, the simulator's route
        probabilities over its routes: the best any predictor can reach there; it predicts
        the first decision only, so the decision protocol)
    pooled : the rows are fitted on several intersections pooled
        (:func:`~bayes_casnsc.data.pooling.pool_scenes`): the rows whose feature set reads the
        whole map (:attr:`~bayes_casnsc.features.FeatureSet.poolable`) are skipped

    Returns
    -------
    methods : dict row name -> zero-argument factory of an unfitted estimator
    skipped : one line per skipped row
    """
    from .baselines import BaseRates, ConstantVelocity
    from .casnsc import CASNSC
    from .features import get_feature_set

    check_bool("quick", quick)
    check_number("seed", seed, 0, integer=True, strict=False)
    check_bool("scene_available", scene_available)
    check_bool("progress", progress)
    check_bool("pooled", pooled)
    kw: dict[str, Any] = dict(seed=seed, progress=progress)
    if quick:
        kw.update(QUICK)
    horizons = {k: float(v) for k, v in (("obs_s", obs_s), ("horizon_s", horizon_s))
                if v is not None}
    for k, v in horizons.items():
        check_number(k, v)
    kw.update(horizons)
    pyro_kw = {"transition_config": quick_transitions()} if quick else {}
    cvm_kw = {"horizon_s": horizons["horizon_s"]} if "horizon_s" in horizons else {}
    methods: dict[str, Callable[[], Any]] = {"CVM": lambda: ConstantVelocity(**cvm_kw)}
    if oracle_tracks is not None:
        from .data.synthetic import RouteOracle

        methods["Oracle"] = lambda: RouteOracle(tracks=oracle_tracks, **cvm_kw)
    methods["Base rates"] = lambda: BaseRates(**cvm_kw, **{k: v for k, v in horizons.items()
                                                           if k == "obs_s"})
    skipped = []
    bayes_row = None
    for fs_name in TABLE_FEATURE_SETS:
        try:
            fs = get_feature_set(fs_name)
        except ValueError:
            continue  # feature set not registered in this installation
        if fs.needs_scene and not scene_available:
            skipped.append(f"{fs.method_name}: feature set {fs_name!r} needs a scene "
                           "(map and signals)")
            continue
        if pooled and not fs.poolable:
            skipped.append(f"{fs.method_name}: feature set {fs_name!r} reads the whole map, "
                           "so it cannot be fitted on several intersections pooled")
            continue
        methods[fs.method_name] = (lambda name=fs_name: CASNSC(feature_set=name, **kw))
        if fs_name == "asnsc":
            def make_cv():
                return CASNSC(feature_set="asnsc", prior_mean="constant_velocity",
                              behaviours=("keep",), **kw, **pyro_kw)
            methods[make_cv().method] = make_cv  # "ASNSC-CV"
        if fs_name == "casnsc3":
            bayes_row = BAYES_PREFIX + fs.method_name
    if bayes_row is not None:
        methods[bayes_row] = lambda: CASNSC(feature_set="casnsc3", transition_model="bayes",
                                            **kw, **pyro_kw)
    return methods, skipped
