"""The package's error hierarchy: one place for every error class it raises.

Every error derives from :class:`BayesCasnscError`, so ``except BayesCasnscError`` catches
what the library raises on purpose and lets programming errors through. The classes also
derive from the built-in a caller would expect (``ValueError`` for bad values and data,
``RuntimeError`` for an unfitted estimator), so ``except ValueError`` keeps working.
"""

from __future__ import annotations

__all__ = ["BayesCasnscError", "NotFittedError", "DataError", "ParameterError", "DataWarning",
           "SceneMismatchWarning"]


class BayesCasnscError(Exception):
    """Base class of the errors raised by bayes_casnsc."""


class NotFittedError(BayesCasnscError, RuntimeError):
    """An estimator (or a fitted component) was used before ``fit``."""


class DataError(BayesCasnscError, ValueError):
    """Input data (tracks, maps, signal tables, files) that cannot be used as given.

    The message names the file, track or row and the likely cause.
    """


class ParameterError(BayesCasnscError, ValueError, TypeError):
    """A parameter of the wrong type or out of its range.

    It is both a ``ValueError`` and a ``TypeError``: a wrong type and a wrong value of the
    same parameter are one kind of mistake, and callers catching either keep working.
    """


class DataWarning(UserWarning):
    """Data that could be used only in part: what was left out, how much and why."""


class SceneMismatchWarning(UserWarning):
    """A model predicts on a scene other than the one it was fitted on (another map or other
    signals): its patterns, transitions and behaviours describe the training scene."""
