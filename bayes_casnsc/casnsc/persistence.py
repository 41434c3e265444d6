"""Model files: a fitted CASNSC as a torch file of tensors and plain values.

Files are read with ``torch.load(weights_only=True)``, so a crafted pickle cannot run code;
anything that is not a model file of this format is refused with a clear error. Custom
feature sets must be registered before loading a model that uses them.
"""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..behaviours import BehaviourModel
from ..dictionary.grid import GridSpec
from ..exceptions import DataError
from ..patterns.gp import GPPosterior
from ..transitions import BayesianTransitionModel, TransitionModelConfig
from .novelty import Novelty

__all__ = ["MODEL_FORMAT", "model_state", "save_model", "load_model"]

MODEL_FORMAT = "bayes_casnsc.model/1"


def _params_state(params: dict[str, Any]) -> dict[str, Any]:
    params = dict(params)
    if params["transition_config"] is not None:
        params["transition_config"] = asdict(params["transition_config"])
    params["transition_features"] = list(params["transition_features"])
    for name in ("behaviours", "behaviour_context"):
        if not isinstance(params.get(name, "auto"), str):
            params[name] = list(params[name])
    return params


def _params_from_state(params: dict[str, Any]) -> dict[str, Any]:
    params = dict(params)
    if params.get("transition_config") is not None:
        params["transition_config"] = TransitionModelConfig(**params["transition_config"])
    if "transition_features" in params:
        params["transition_features"] = tuple(params["transition_features"])
    for name in ("behaviours", "behaviour_context"):
        if isinstance(params.get(name), list):
            params[name] = tuple(params[name])
    return params


def model_state(model) -> dict[str, Any]:
    """The state dict of a fitted model (parameters and every fitted attribute)."""
    return {
        "format": MODEL_FORMAT,
        "params": _params_state(model.get_params()),
        "grid": model.grid_.to_dict(),
        "atoms": model.atoms_,
        "codes": model.codes_,
        "labels": [torch.from_numpy(np.asarray(x)) for x in model.labels_],
        "transitions": torch.from_numpy(model.transitions_),
        "ends": torch.from_numpy(model.ends_),
        "gps": {f"{i},{j}": gp.to_state() for (i, j), gp in model.gps_.items()},
        "n_train_tracks": model.n_train_tracks_,
        "fit_time_s": model.fit_time_s_,
        "temperature": float(model.temperature_),
        "std_scale": float(model.std_scale_),
        "std_scale_scores": {str(k): float(v) for k, v in model.std_scale_scores_.items()},
        "speed_std": (None if model.speed_std_ is None
                      else [float(v) for v in model.speed_std_]),
        "temperature_scores": {str(k): float(v) for k, v in model.temperature_scores_.items()},
        "transition_model": (None if model.transition_model_ is None
                             else model.transition_model_.to_state()),
        "behaviour_model": (None if model.behaviour_model_ is None
                            else model.behaviour_model_.to_state()),
        "prior_mean": model.prior_mean_,
        "provenance": model.provenance_,
        "novelty": None if model.novelty_ is None else model.novelty_.to_dict(),
        "selection_scores": model.selection_scores_,
        "rollout_speed": model.rollout_speed_,
        "speed_spread": model.speed_spread_,
        "speed_scores": model.speed_scores_,
    }


def save_model(model, path: str | os.PathLike) -> Path:
    """Write the fitted ``model`` to ``path`` (parent folders are created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(model_state(model), path)
    return path


def _read_state(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a non-model file
        raise DataError(f"{path} is not a bayes_casnsc model file "
                        f"({type(exc).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != MODEL_FORMAT:
        raise DataError(f"{path} is not a bayes_casnsc model file "
                        f"(format {MODEL_FORMAT!r} expected)")
    return state


def load_model(cls, path: str | os.PathLike):
    """Rebuild an estimator of class ``cls`` from a file written by :func:`save_model`.

    A file that lacks a part of the format, or whose GP patterns do not take the inputs of
    its feature set as registered now, is refused with
    :class:`~bayes_casnsc.exceptions.DataError`.
    """
    path = Path(path)
    state = _read_state(path)
    try:
        model = _from_state(cls, state)
    except KeyError as exc:
        raise DataError(f"{path} is not a complete bayes_casnsc model file (it lacks "
                        f"{exc.args[0]!r})") from None
    from ..features import get_feature_set

    fs = get_feature_set(model.feature_set)
    dims = {int(gp.X.shape[1]) for gp in model.gps_.values()}
    if dims and dims != {fs.dim}:
        raise DataError(f"{path}: its GP patterns take {sorted(dims)} inputs but feature set "
                        f"{fs.name!r} gives {fs.dim} ({fs.dims}); was the feature set changed "
                        "since the model was saved?")
    return model


def _from_state(cls, state: dict[str, Any]):
    model = cls(**_params_from_state(state["params"]))
    model._validate_params()
    model.grid_ = GridSpec(**state["grid"])
    model.atoms_ = state["atoms"]
    model.codes_ = state["codes"]
    model.labels_ = [x.numpy() for x in state["labels"]]
    model.transitions_ = state["transitions"].numpy()
    model.ends_ = state["ends"].numpy()
    model.gps_ = {}
    for key, st in state["gps"].items():
        i, j = (int(v) for v in key.split(","))
        model.gps_[(i, j)] = GPPosterior.from_state(st)
    model.n_train_tracks_ = state["n_train_tracks"]
    model.fit_time_s_ = state["fit_time_s"]
    model.temperature_ = float(state.get("temperature", 1.0))
    model.temperature_scores_ = {float(k): v for k, v in
                                 state.get("temperature_scores", {}).items()}
    model.std_scale_ = float(state.get("std_scale", 1.0))
    model.std_scale_scores_ = {float(k): v for k, v in state.get("std_scale_scores", {}).items()}
    sp = state.get("speed_std")  # older files: no spread (the option did not exist)
    model.speed_std_ = None if sp is None else np.asarray(sp, dtype=np.float64)
    tm = state.get("transition_model")
    model.transition_model_ = None if tm is None else BayesianTransitionModel.from_state(tm)
    bm = state.get("behaviour_model")
    model.behaviour_model_ = None if bm is None else BehaviourModel.from_state(bm)
    # files written before the "auto" choice: the default option
    model.prior_mean_ = state.get("prior_mean", model._prior_options()[0])
    model.selection_scores_ = state.get("selection_scores", {})
    # files written before rollout_speed="auto": the rule of the parameter
    model.rollout_speed_ = state.get("rollout_speed", model._speed_options()[0])
    model.speed_spread_ = state.get("speed_spread", model._spread_options()[0])
    model.speed_scores_ = state.get("speed_scores", {})
    model.provenance_ = state.get("provenance", {})  # older files: nothing to check against
    nov = state.get("novelty")
    model.novelty_ = None if nov is None else Novelty.from_dict(nov)
    return model
