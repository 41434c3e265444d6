"""Evaluation: metrics, protocols (test cases), cross-validation and result tables."""

from . import metrics
from .cross_validation import *  # noqa: F401,F403  (split into modules by the evaluation refactor)
from .cross_validation import __all__ as _cv_all

__all__ = ["metrics", *_cv_all]
