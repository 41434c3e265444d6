"""The CASNSC estimator's parameters: their checks and what their ``"auto"`` values mean.

:func:`fit_plan` resolves the parameters into a :class:`FitPlan`: the transition prior
component (:mod:`.priors`) and, from it, the prior means, rollout rules and behaviours that
``fit`` chooses among or uses; :func:`check_params` refuses a bad value, and a parameter set
away from its default where it has no effect (one the chosen component does not own, one
read only by the behaviours without behaviours, ``held_out_folds`` where nothing is held
out), naming it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..behaviours.labels import LABEL_RULES, check_behaviours
from ..dictionary.frames import FRAMES
from ..exceptions import ParameterError
from ..features import get_feature_set
from ..kinematics import ROLLOUT_SPEEDS
from ..transitions import TransitionModelConfig, context_feature_names
from ..validation import check_bool, check_choice, check_instance, check_number
from .predictor import check_merge_level
from .priors import idle_parameters, make_prior
from .rollout import SPEED_SPREADS
from .state import RolloutRule

__all__ = ["FitPlan", "fit_plan", "check_params", "behaviour_context", "PRIOR_MEANS",
           "BEHAVIOUR_CONTEXT", "BEHAVIOURS_ONLY"]

#: The GP patterns' prior means (``"auto"``: the transition prior's options).
PRIOR_MEANS = ("auto", "zero", "constant_velocity")
#: The context groups of the behaviour categorical when the feature set reads the scene.
BEHAVIOUR_CONTEXT = ("signals", "curbs")
#: The named values of ``behaviour_context`` (the same choice: ``"select"`` names it).
BEHAVIOUR_CONTEXT_CHOICES = ("auto", "select")
#: Parameters read only by the behaviour categorical: idle without behaviours, and not read
#: by the inner models (which fit none).
BEHAVIOURS_ONLY = ("behaviour_context", "behaviour_labels", "calibrate_intent")


def _is_auto(value: Any) -> bool:
    return isinstance(value, str) and value == "auto"


@dataclass(frozen=True)
class FitPlan:
    """What the parameters ask ``fit`` to do.

    Attributes
    ----------
    prior : the unfitted transition prior component (:func:`~.priors.make_prior`)
    prior_means : tuple of str, the prior means chosen among (the default first)
    rules : tuple of RolloutRule, the rollout rules chosen among (the default first)
    behaviours : tuple of str, the behaviour categories
    """

    prior: Any
    prior_means: tuple[str, ...]
    rules: tuple[RolloutRule, ...]
    behaviours: tuple[str, ...]

    @property
    def holds_out(self) -> bool:
        """Whether ``fit`` needs held-out inner models: something to choose, a tempering to
        fit or behaviour windows to label."""
        return (len(self.prior_means) > 1 or len(self.rules) > 1 or bool(self.behaviours)
                or self.prior.tempered)


def fit_plan(params: Mapping[str, Any]) -> FitPlan:
    """The :class:`FitPlan` of the estimator parameters ``params`` (``get_params()``)."""
    prior = make_prior(params)
    means = prior.prior_means if _is_auto(params["prior_mean"]) else (params["prior_mean"],)
    speeds = (prior.rollout_speeds if _is_auto(params["rollout_speed"])
              else (params["rollout_speed"],))
    spreads = (prior.speed_spreads if _is_auto(params["speed_spread"])
               else (params["speed_spread"],))
    behaviours = (prior.behaviours if _is_auto(params["behaviours"])
                  else check_behaviours(params["behaviours"]))
    return FitPlan(prior, tuple(means), tuple(RolloutRule(a, b) for a in speeds for b in spreads),
                   tuple(behaviours))


def behaviour_context(value: Any, needs_scene: bool) -> tuple[str, ...]:
    """The context groups of the behaviour categorical: ``"auto"`` and ``"select"`` offer
    :data:`BEHAVIOUR_CONTEXT` for feature sets that read the scene (``needs_scene``) and the
    observed motion only (``()``) for the others; a tuple is read always."""
    if isinstance(value, str):
        return BEHAVIOUR_CONTEXT if needs_scene else ()
    return tuple(value)


def check_params(est) -> None:
    """Refuse a bad parameter value of the estimator ``est``, or one set where it has no
    effect (:class:`~bayes_casnsc.exceptions.ParameterError` naming it)."""
    p = est.get_params()
    get_feature_set(p["feature_set"])
    if not _is_auto(p["n_atoms"]):
        check_number("n_atoms", p["n_atoms"], 0, integer=True)
    check_number("lam", p["lam"], 0, strict=False)
    for name in ("cell_size", "activeness", "dt", "obs_s", "horizon_s"):
        check_number(name, p[name])
    check_number("min_segment", p["min_segment"], 0, integer=True)
    check_number("max_points_per_gp", p["max_points_per_gp"], 1, integer=True)
    check_number("gp_iters", p["gp_iters"], 0, integer=True, strict=False)
    check_number("dict_max_iter", p["dict_max_iter"], 0, integer=True)
    check_number("init_pieces", p["init_pieces"], 0, integer=True)
    check_number("min_speed", p["min_speed"], 0, strict=False)
    check_number("seed", p["seed"], -1, integer=True, strict=True)
    check_number("held_out_folds", p["held_out_folds"], 1, integer=True, strict=False)
    check_merge_level(p["merge_duplicates"])
    for name in ("count_prior", "temper", "progress", "calibrate_intent"):
        check_bool(name, p[name])
    check_choice("transition_model", p["transition_model"], ("counts", "bayes"))
    check_choice("prior_mean", p["prior_mean"], PRIOR_MEANS)
    check_choice("rollout_speed", p["rollout_speed"], (*ROLLOUT_SPEEDS, "auto"))
    check_choice("speed_spread", p["speed_spread"], (*SPEED_SPREADS, "auto"))
    check_choice("behaviour_labels", p["behaviour_labels"], LABEL_RULES)
    check_choice("frame", p["frame"], FRAMES)
    if not _is_auto(p["behaviours"]):
        check_behaviours(p["behaviours"])
    context_feature_names(p["transition_features"])  # raises on unknown groups
    bc = p["behaviour_context"]
    if not (isinstance(bc, str) and bc in BEHAVIOUR_CONTEXT_CHOICES):
        if isinstance(bc, str):
            raise ParameterError(f"behaviour_context must be 'auto', 'select' or a tuple "
                                 f"of context groups, got {bc!r}")
        if tuple(bc):  # () is the motion only
            context_feature_names(tuple(bc))
    check_instance("transition_config", p["transition_config"], TransitionModelConfig,
                   allow_none=True)
    plan = fit_plan(p)
    idle = idle_parameters(plan.prior)
    if plan.behaviours:  # the behaviour categorical reads transition_config too
        idle = tuple(q for q in idle if q != "transition_config")
    else:
        idle += BEHAVIOURS_ONLY
    if not plan.holds_out:
        idle += ("held_out_folds",)  # nothing is held out
    wasted = sorted(set(idle) & set(est.non_default_params()))
    if wasted:
        raise ParameterError(
            f"{wasted} ha{'s' if len(wasted) == 1 else 've'} no effect with "
            f"transition_model={p['transition_model']!r}, behaviours={p['behaviours']!r}"
            f"{'' if p['temper'] else ', temper=False'}; leave "
            f"{'it' if len(wasted) == 1 else 'them'} at the default")


def check_fit_scene(params: Mapping[str, Any], plan: FitPlan, scene: Any) -> None:
    """Refuse a scene (or its absence) that the parameters cannot be fitted with."""
    from ..data.pooling import is_pooled
    from ..scene.scene import Scene

    fs = get_feature_set(params["feature_set"])
    check_instance("scene", scene, Scene, allow_none=True)
    if is_pooled(scene) and not fs.poolable:
        raise ParameterError(
            f"feature set {fs.name!r} reads the whole map (not only each point's nearest "
            f"corner), so it cannot be fitted on the pooled scene {scene.scene_id!r} of "
            "several intersections; use a poolable set such as 'casnsc3'")
    if fs.needs_scene and scene is None:
        raise ParameterError(f"feature set {fs.name!r} needs a scene; pass fit(tracks, scene)")
    if params["frame"] == "corner" and (scene is None or not scene.map.corners):
        raise ParameterError("frame='corner' places every sample in its nearest corner's "
                             "frame: pass fit(tracks, scene) with a scene that has corners, "
                             "or frame='world'")
    if plan.prior.needs_scene and scene is None:
        raise ParameterError(f"transition_model={params['transition_model']!r} needs a scene "
                             "(its context features read the signals and the corners)")
    bc = params["behaviour_context"]
    if plan.behaviours and behaviour_context(bc, fs.needs_scene) and scene is None:
        raise ParameterError(f"behaviour_context={bc!r} reads the scene; "
                             "pass fit(tracks, scene) or behaviour_context=()")
