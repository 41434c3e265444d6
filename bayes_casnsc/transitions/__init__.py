"""Transitions between motion primitives: the paper's counts and the Bayesian model (Pyro)."""

from .bayes import *  # noqa: F401,F403  (split into modules by the transitions refactor)
from .bayes import __all__ as _bayes_all
from .counts import COUNT_FLOOR, candidate_set, count_log_prior

__all__ = [*_bayes_all, "COUNT_FLOOR", "candidate_set", "count_log_prior"]
