"""Argument checks shared by the simulator's parameter classes and functions.

Each check returns the value converted to a plain Python type or raises
:class:`~bayes_casnsc.exceptions.ParameterError` (a ``ValueError``) naming the argument.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...exceptions import ParameterError


def _number(name: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
            hi: float | None = None) -> float:
    """``value`` as a finite float within ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ParameterError(f"{name} must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and v > hi:
        raise ParameterError(f"{name} must be <= {hi}, got {value!r}")
    return v


def _range(name: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
           hi: float | None = None) -> tuple[float, float]:
    """``value`` as a ``(low, high)`` pair of numbers with ``low <= high``, each checked by
    :func:`_number`."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a (low, high) pair, got {value!r}") from None
    a = _number(f"{name}[0]", a, lo=lo, lo_open=lo_open, hi=hi)
    b = _number(f"{name}[1]", b, lo=lo, lo_open=lo_open, hi=hi)
    if a > b:
        raise ParameterError(f"{name} must have low <= high, got {value!r}")
    return (a, b)


def _int(name: str, value: Any, lo: int) -> int:
    """``value`` as an int ``>= lo`` (bools are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be an integer >= {lo}, got {value!r}")
    if int(value) < lo:
        raise ParameterError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _instance(name: str, value: Any, cls: type) -> Any:
    """``value`` itself when it is a ``cls``, else a ParameterError."""
    if not isinstance(value, cls):
        raise ParameterError(f"{name} must be a{'n' if cls.__name__[0] in 'AEIOU' else ''} "
                             f"{cls.__name__}, got {type(value).__name__}")
    return value
