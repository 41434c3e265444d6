"""Model files: a fitted CASNSC as a torch file of tensors and plain values.

Files are read with ``torch.load(weights_only=True)``, so a crafted pickle cannot run code;
anything that is not a model file of this format is refused with a clear error. Custom
feature sets must be registered before loading a model that uses them.
"""

from __future__ import annotations

import os
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..behaviours import BehaviourModel
from ..dictionary.grid import GridSpec
from ..exceptions import DataError
from ..patterns.gp import GPPosterior
from ..transitions import BayesianTransitionModel, TransitionModelConfig
from .intent_calibration import IntentCalibration
from .novelty import Novelty
from .params import fit_plan
from .priors import BayesPrior
from .selection import SelectionResult
from .state import FittedState, RolloutRule
from .tempering import Tempering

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


#: Parameters of earlier versions, measured and removed (their default kept nothing).
REMOVED_PARAMS = ("marginalize_source", "behaviour_agreement")


def _params_from_state(params: dict[str, Any]) -> dict[str, Any]:
    params = dict(params)
    for name in REMOVED_PARAMS:
        if params.pop(name, False):
            raise DataError(f"this model was fitted with {name}=True, an option measured and "
                            "removed (it did not improve the predictions, "
                            "experiments/README.md); refit it without")
    if params.get("transition_config") is not None:
        params["transition_config"] = TransitionModelConfig(**params["transition_config"])
    if "transition_features" in params:
        params["transition_features"] = tuple(params["transition_features"])
    for name in ("behaviours", "behaviour_context"):
        if isinstance(params.get(name), list):
            params[name] = tuple(params[name])
    return params


def model_state(model) -> dict[str, Any]:
    """The state dict of a fitted model: its parameters and its one fitted value
    (:class:`~.state.FittedState`), as plain values and tensors."""
    st = model.state_
    t, sel = st.tempering, st.selection
    return {
        "format": MODEL_FORMAT,
        "params": _params_state(model.get_params()),
        "grid": st.grid.to_dict(),
        "atoms": st.atoms,
        "codes": st.codes,
        "labels": [torch.from_numpy(np.asarray(x)) for x in st.labels],
        "transitions": torch.from_numpy(st.transitions),
        "ends": torch.from_numpy(st.ends),
        "gps": {f"{i},{j}": gp.to_state() for (i, j), gp in st.gps.items()},
        "n_train_tracks": st.n_train_tracks,
        "fit_time_s": st.fit_time_s,
        "temperature": float(t.temperature),
        "std_scale": float(t.std_scale),
        "std_scale_scores": {str(k): float(v) for k, v in t.std_scale_scores.items()},
        "speed_std": None if st.speed_std is None else [float(v) for v in st.speed_std],
        "temperature_scores": {str(k): float(v) for k, v in t.temperature_scores.items()},
        "transition_model": None if st.prior.model is None else st.prior.model.to_state(),
        "behaviour_model": (None if st.behaviour_model is None
                            else st.behaviour_model.to_state()),
        "intent_calibration": (None if st.intent_calibration is None
                               else st.intent_calibration.to_state()),
        "prior_mean": st.prior_mean,
        "provenance": st.provenance,
        "novelty": None if st.novelty is None else st.novelty.to_dict(),
        "selection_scores": sel.prior_scores,
        "rollout_speed": st.rule.speed,
        "speed_spread": st.rule.spread,
        "speed_scores": sel.rule_scores,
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
    plan = fit_plan(model.get_params())
    transitions, ends = state["transitions"].numpy(), state["ends"].numpy()
    prior = plan.prior
    tm = state.get("transition_model")
    if isinstance(prior, BayesPrior):
        prior = replace(prior, model=None if tm is None else BayesianTransitionModel.from_state(tm))
    else:
        prior = replace(prior, transitions=transitions, ends=ends)
    gps = {}
    for key, st in state["gps"].items():
        i, j = (int(v) for v in key.split(","))
        gps[(i, j)] = GPPosterior.from_state(st)
    sp = state.get("speed_std")  # older files: no spread (the option did not exist)
    bm = state.get("behaviour_model")
    nov = state.get("novelty")
    # files written before the "auto" choices: the first option
    rule = RolloutRule(state.get("rollout_speed", plan.rules[0].speed),
                       state.get("speed_spread", plan.rules[0].spread))
    prior_mean = state.get("prior_mean", plan.prior_means[0])
    tempering = Tempering(
        float(state.get("temperature", 1.0)),
        {float(k): v for k, v in state.get("temperature_scores", {}).items()},
        float(state.get("std_scale", 1.0)),
        {float(k): v for k, v in state.get("std_scale_scores", {}).items()})
    model.state_ = FittedState(
        grid=GridSpec(**state["grid"]), atoms=state["atoms"], codes=state["codes"],
        labels=[x.numpy() for x in state["labels"]], transitions=transitions, ends=ends,
        gps=gps, prior=prior, prior_mean=prior_mean, rule=rule, tempering=tempering,
        speed_std=None if sp is None else np.asarray(sp, dtype=np.float64),
        behaviour_model=None if bm is None else BehaviourModel.from_state(bm),
        intent_calibration=(None if state.get("intent_calibration") is None  # older files
                            else IntentCalibration.from_state(state["intent_calibration"])),
        novelty=None if nov is None else Novelty.from_dict(nov),
        selection=SelectionResult(prior_mean, rule, tempering,
                                  prior_scores=state.get("selection_scores", {}),
                                  rule_scores=state.get("speed_scores", {})),
        provenance=state.get("provenance", {}),  # older files: nothing to check against
        n_train_tracks=state["n_train_tracks"], fit_time_s=state["fit_time_s"])
    return model
