"""Comparing transition models by PSIS-LOO (ArviZ).

Transition models of the same rows that differ by their context features (none: the smoothed
counts; the signals; signals and curbs) are compared by the leave-one-out expected log
predictive density of their training transitions (:func:`arviz.loo`, :func:`arviz.compare`).
With the default SVI the draws come from the variational approximation, whose Pareto-k
diagnostics are often poor; ``TransitionModelConfig(inference="nuts")`` gives draws of the
posterior itself.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..exceptions import DataError
from ..scene.scene import Scene
from .bayes import BayesianTransitionModel
from .config import TransitionModelConfig
from .data import TransitionData, transition_dataset

__all__ = ["COUNTS_ONLY", "DEFAULT_FEATURE_SETS", "counts_only", "compare_models",
           "compare_feature_sets"]

#: The name of the feature-free model's single (zero) feature.
COUNTS_ONLY = "none"
#: The transition models :func:`compare_feature_sets` compares by default.
DEFAULT_FEATURE_SETS: Mapping[str, tuple[str, ...]] = {
    "counts": (), "signals": ("signals",), "signals+curbs": ("signals", "curbs")}


def counts_only(data: TransitionData) -> TransitionData:
    """``data`` with one all-zero feature: the Bayesian model of the smoothed counts alone
    (the context weights multiply zero)."""
    return TransitionData(source=data.source, target=data.target,
                          phi=np.zeros((len(data), 1)), feature_names=(COUNTS_ONLY,),
                          track=data.track)


def compare_models(models: Mapping[str, BayesianTransitionModel], **kw: Any):
    """``arviz.compare`` of fitted transition models of the same rows (a pandas DataFrame,
    best first); ``kw`` go to :func:`arviz.compare`."""
    import arviz as az

    if len(models) < 2:
        raise DataError("compare at least two transition models")
    n = {name: len(m.train_rows_[1]) for name, m in models.items()}
    if len(set(n.values())) != 1:
        raise DataError(f"the models were fitted on different rows: {n}")
    return az.compare({name: m.to_inference_data() for name, m in models.items()}, **kw)


def compare_feature_sets(tracks: Sequence[Any], labels: Sequence[np.ndarray], scene: Scene,
                         support: Mapping[int, Sequence[int]],
                         feature_sets: Mapping[str, Sequence[str]] = DEFAULT_FEATURE_SETS,
                         config: TransitionModelConfig | None = None):
    """Fit one transition model per feature set on the rows of a segmentation and compare them.

    Parameters
    ----------
    tracks, labels : the segmented training tracks and their per-sample atom labels
    scene : Scene
    support : dict k -> candidates ``S_k`` (rows outside are dropped, as in B-CASNSC's fit)
    feature_sets : name -> context groups (``()``: counts only)
    config : TransitionModelConfig or None

    Returns
    -------
    (table, models) : the ``arviz.compare`` DataFrame and the fitted models by name
    """
    models = {}
    for name, groups in feature_sets.items():
        data = transition_dataset(tracks, labels, scene, features=tuple(groups) or ("signals",))
        if not groups:
            data = counts_only(data)
        models[name] = BayesianTransitionModel(config).fit(data, dict(support),
                                                           unsupported="drop")
    return compare_models(models), models
