"""Configuration of the Bayesian transition model."""

from __future__ import annotations

from dataclasses import dataclass

from ..exceptions import ParameterError
from ..validation import check_bool, check_choice, check_number

__all__ = ["TransitionModelConfig"]


@dataclass(frozen=True)
class TransitionModelConfig:
    """Configuration of :class:`BayesianTransitionModel`.

    Attributes
    ----------
    inference : ``"svi"`` or ``"nuts"``
    sigma_b : float, prior scale of ``b_kj`` around ``log(n_kj + a)``
    tau : float, prior scale of ``w`` (the HalfNormal scale of ``tau_f`` with pooling)
    pooling : bool, share a hierarchical scale ``tau_f`` per feature across all pairs
    pseudo_count : float, ``a`` (> 0)
    guide : SVI guide: ``"normal"`` (AutoNormal, mean field, the default), ``"lowrank"``
        (AutoLowRankMultivariateNormal) or ``"mvn"`` (AutoMultivariateNormal)
    svi_steps, svi_lr : int, float, ClippedAdam steps and learning rate
    svi_engine : ``"auto"`` (default: ``"torch"`` with the normal guide, else ``"pyro"``),
        ``"torch"`` (the ELBO steps after the first and the draws from the guide written in
        torch for the normal guide, :func:`~.inference.fit_svi`: the same numbers to
        rounding, without Pyro's per-step tracing) or ``"pyro"`` (``SVI.step`` and
        ``Predictive`` throughout)
    num_samples : int, posterior draws kept after SVI
    nuts_warmup, nuts_samples : int
    seed : int
    """

    inference: str = "svi"
    sigma_b: float = 1.0
    tau: float = 1.0
    pooling: bool = True
    pseudo_count: float = 0.5
    guide: str = "normal"
    svi_steps: int = 1000
    svi_lr: float = 0.03
    svi_engine: str = "auto"
    num_samples: int = 500
    nuts_warmup: int = 300
    nuts_samples: int = 400
    seed: int = 0

    def __post_init__(self) -> None:
        check_choice("inference", self.inference, ("svi", "nuts"))
        check_choice("guide", self.guide, ("normal", "lowrank", "mvn"))
        check_choice("svi_engine", self.svi_engine, ("auto", "torch", "pyro"))
        if self.svi_engine == "torch" and self.guide != "normal":
            raise ParameterError("svi_engine='torch' is written for the normal guide "
                                 f"(AutoNormal), got guide={self.guide!r}; use "
                                 "svi_engine='auto' or 'pyro'")
        for name in ("tau", "sigma_b", "pseudo_count", "svi_lr"):
            check_number(name, getattr(self, name))
        for name in ("svi_steps", "num_samples", "nuts_samples"):
            check_number(name, getattr(self, name), 1, integer=True, strict=False)
        for name in ("nuts_warmup", "seed"):
            check_number(name, getattr(self, name), 0, integer=True, strict=False)
        check_bool("pooling", self.pooling)
