"""The estimator protocol (scikit-learn's): parameters from the constructor's signature.

``__init__`` only stores its keyword arguments; :meth:`get_params`/:meth:`set_params` read and
write exactly the constructor's parameters; ``repr`` shows those that differ from their
defaults; learned state lives in attributes ending in ``_``, set by ``fit``. So
``type(m)(**m.get_params())`` is an unfitted copy of ``m`` (a *clone*).
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from .exceptions import NotFittedError, ParameterError

__all__ = ["Estimator", "clone", "fitted_attributes"]


def _same(a: Any, b: Any) -> bool:
    try:
        eq = a == b
        return bool(np.all(eq)) if not isinstance(eq, bool) else eq
    except Exception:  # objects without a usable ==
        return a is b


class Estimator:
    """Base class: ``get_params``, ``set_params``, ``repr`` and the fitted check."""

    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [p.name for p in sig.parameters.values()
                if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]

    @classmethod
    def _param_defaults(cls) -> dict[str, Any]:
        sig = inspect.signature(cls.__init__)
        return {p.name: p.default for p in sig.parameters.values()
                if p.name != "self" and p.default is not inspect.Parameter.empty}

    def get_params(self, deep: bool = False) -> dict[str, Any]:
        """The constructor's parameters and their current values (``deep`` is accepted for
        scikit-learn compatibility; there are no nested estimators)."""
        return {k: getattr(self, k) for k in self._param_names()}

    def set_params(self, **params: Any) -> Estimator:
        """Set constructor parameters; unknown names raise :class:`ParameterError`.

        Returns ``self``. Learned state is kept: refit to use the new values.
        """
        names = set(self._param_names())
        unknown = sorted(set(params) - names)
        if unknown:
            raise ParameterError(f"{type(self).__name__} has no parameter(s) {unknown}; "
                                 f"valid: {sorted(names)}")
        for k, v in params.items():
            setattr(self, k, v)
        return self

    def non_default_params(self) -> dict[str, Any]:
        """The parameters whose value differs from the constructor's default."""
        defaults = self._param_defaults()
        return {k: v for k, v in self.get_params().items()
                if k not in defaults or not _same(v, defaults[k])}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.non_default_params().items())
        return f"{type(self).__name__}({args})"

    def fit_cost(self) -> float:
        """Relative cost of one :meth:`fit`, in model fits (``0``: nothing is learned).

        A scheduling hint, read before fitting: parallel cross-validation starts its costliest
        tasks first (longest-processing-time order), so that one long fit does not run alone
        at the end. Estimators that learn something override it.
        """
        return 0.0

    def _is_fitted(self) -> bool:
        return bool(fitted_attributes(self))

    def _check_fitted(self) -> None:
        if not self._is_fitted():
            raise NotFittedError(f"{self!r} is not fitted yet; call fit(...) first")


def fitted_attributes(obj: Any) -> dict[str, Any]:
    """The learned state of an estimator: its public attributes ending in ``_``."""
    return {k: v for k, v in vars(obj).items() if k.endswith("_") and not k.startswith("_")}


def clone(est: Estimator) -> Estimator:
    """An unfitted estimator with the same parameters."""
    return type(est)(**est.get_params())
