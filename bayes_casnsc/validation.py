"""Shared checks of parameters and inputs: each raises :class:`~.exceptions.ParameterError`.

One function per kind of check, so that the same bad value gets the same error (type and
wording) wherever it is passed.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from .exceptions import ParameterError

__all__ = ["check_number", "check_bool", "check_choice", "check_instance", "check_names"]


def check_number(name: str, value: Any, lo: float = 0.0, *, integer: bool = False,
                 strict: bool = True, hi: float | None = None) -> None:
    """Check that ``value`` is a finite number (an integer with ``integer``) above ``lo``.

    ``strict``: ``value > lo`` (else ``value >= lo``); ``hi``: an inclusive upper bound.
    Booleans are refused (``True`` is not a count).
    """
    ok_type = (isinstance(value, (int, np.integer)) if integer
               else isinstance(value, (int, float, np.integer, np.floating)))
    if isinstance(value, (bool, np.bool_)) or not ok_type:
        kind = "an integer" if integer else "a number"
        raise ParameterError(f"{name} must be {kind}, got {value!r}")
    if not np.isfinite(value) or (value <= lo if strict else value < lo):
        raise ParameterError(f"{name} must be {'>' if strict else '>='} {lo:g}, got {value!r}")
    if hi is not None and value > hi:
        raise ParameterError(f"{name} must be <= {hi:g}, got {value!r}")


def check_bool(name: str, value: Any) -> None:
    """Check that ``value`` is a bool."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be a bool, got {value!r}")


def check_choice(name: str, value: Any, choices: Iterable[Any]) -> None:
    """Check that ``value`` is one of ``choices``."""
    choices = tuple(choices)
    if value not in choices:
        raise ParameterError(f"{name} must be one of {choices}, got {value!r}")


def check_instance(name: str, value: Any, types: type | tuple[type, ...],
                   allow_none: bool = False) -> None:
    """Check that ``value`` is an instance of ``types`` (or None with ``allow_none``)."""
    if value is None and allow_none:
        return
    if not isinstance(value, types):
        names = (types.__name__ if isinstance(types, type)
                 else " or ".join(t.__name__ for t in types))
        raise ParameterError(f"{name} must be a {names}{' or None' if allow_none else ''}, "
                             f"got {type(value).__name__}")


def check_names(name: str, value: Any, allowed: Iterable[str], *, allow_empty: bool = True
                ) -> tuple[str, ...]:
    """``value`` (one name or a sequence of names) as a tuple of distinct names from
    ``allowed``, in the order given; :class:`ParameterError` otherwise."""
    allowed = tuple(allowed)
    if isinstance(value, str):
        value = (value,)
    try:
        names = tuple(value)
    except TypeError:
        raise ParameterError(f"{name} must be a name or a sequence of names from {allowed}, "
                             f"got {value!r}") from None
    if not names and not allow_empty:
        raise ParameterError(f"{name} must name at least one of {allowed}")
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise ParameterError(f"{name}: unknown {unknown[0]!r}; available: {list(allowed)}")
    if len(set(names)) != len(names):
        raise ParameterError(f"{name} repeats a name: {names}")
    return names
