"""Parameter checks shared by the estimators and the search file, and declarative constraints.

As in scikit-learn's ``_parameter_constraints``, an estimator declares what each of its
hyperparameters may be (``parameter_constraints``: name -> :class:`Integer`, :class:`Real`, :class:`Boolean`
or :class:`Options`); :func:`validate_parameters` checks a mapping of values against them. The
estimators call it when they fit, and the search file calls it on its ``[hmm]`` and ``[rca]``
tables when it is loaded, so a bad value is refused before any evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from numbers import Integral, Real as RealNumber

import numpy as np


def check_int(value, name, minimum):
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_real(value, name, low=-np.inf, high=np.inf, low_inclusive=True, high_inclusive=True):
    if isinstance(value, bool) or not isinstance(value, RealNumber) or not np.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    below = value < low if low_inclusive else value <= low
    above = value > high if high_inclusive else value >= high
    if below or above:
        if high == np.inf and low == 0 and not low_inclusive:
            raise ValueError(f"{name} must be positive, got {value!r}")
        left, right = "[" if low_inclusive else "(", "]" if high_inclusive else ")"
        raise ValueError(f"{name} must be in {left}{low}, {high}{right}, got {value!r}")
    return float(value)


def check_string(value, name):
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    return value


@contextmanager
def reported_as(error_class, where: str):
    """A ValueError of the checks above, raised again as ``error_class`` naming ``where`` (a file)."""
    try:
        yield
    except ValueError as error:
        raise error_class(f"{where}: {error}") from None


def check_choice(value, name, choices):
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def check_lengths(lengths, n_samples):
    """Samples per sequence as positive integers summing to ``n_samples``; None: one sequence."""
    if lengths is None:
        return np.array([n_samples], dtype=np.intp)
    raw = np.asarray(lengths)
    if raw.ndim != 1 or raw.size == 0:
        raise ValueError("lengths must be a non-empty 1-D sequence of integers")
    if not (np.issubdtype(raw.dtype, np.integer)
            or (np.issubdtype(raw.dtype, np.floating) and np.all(raw == np.round(raw)))):
        raise ValueError(f"lengths must be integers, got dtype {raw.dtype}")
    lengths = raw.astype(np.intp)
    if lengths.min() < 1:
        raise ValueError(f"every length must be at least 1 (a sequence needs at least one sample), got {lengths.min()}")
    if lengths.sum() != n_samples:
        raise ValueError(f"lengths sum to {lengths.sum()} but there are {n_samples} samples")
    return lengths


@dataclass(frozen=True)
class Integer:
    """An integer >= ``low`` (or None, if ``optional``)."""

    low: int
    optional: bool = False

    def check(self, value, name):
        return None if self.optional and value is None else check_int(value, name, self.low)


@dataclass(frozen=True)
class Real:
    """A finite number in the interval (or None, if ``optional``)."""

    low: float = -np.inf
    high: float = np.inf
    low_inclusive: bool = True
    high_inclusive: bool = True
    optional: bool = False

    def check(self, value, name):
        if self.optional and value is None:
            return None
        return check_real(value, name, self.low, self.high, self.low_inclusive, self.high_inclusive)


@dataclass(frozen=True)
class Boolean:
    """True or False."""

    def check(self, value, name):
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {value!r}")
        return value


@dataclass(frozen=True)
class Options:
    """One of the given values."""

    choices: tuple

    def check(self, value, name):
        return check_choice(value, name, self.choices)


def validate_parameters(constraints: Mapping, params: Mapping, prefix: str = "") -> None:
    """ValueError naming (after ``prefix``) the first of ``params`` that breaks its constraint;
    parameters without a constraint are not checked."""
    for name, value in params.items():
        if name in constraints:
            constraints[name].check(value, prefix + name)
