"""Argument checks shared by the science modules.

Every public constructor and function of ``exogait.models`` validates its inputs with these,
so that bad input fails early with a ``ValueError`` that names the argument.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def finite(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``name`` if it is not finite."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def positive(name: str, value: float) -> float:
    """A finite number > 0."""
    x = finite(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {x}")
    return x


def non_negative(name: str, value: float) -> float:
    """A finite number >= 0."""
    x = finite(name, value)
    if x < 0.0:
        raise ValueError(f"{name} must be >= 0, got {x}")
    return x


def shown(x: float) -> str:
    """``x`` in 6 significant digits, or in full where those would hide how it differs (a
    value just past a bound must not read as the bound itself)."""
    short = f"{x:.6g}"
    return short if float(short) == x else repr(float(x))


def in_range(name: str, value: float, low: float, high: float) -> float:
    """A finite number in the closed interval [low, high]."""
    x = finite(name, value)
    if not low <= x <= high:
        raise ValueError(f"{name} must be in [{shown(low)}, {shown(high)}], got {shown(x)}")
    return x


def integer_at_least(name: str, value: int, minimum: int) -> int:
    """An int (not a bool) >= minimum."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def finite_array(
    name: str, value: Sequence[float] | np.ndarray, ndim: int | None = None
) -> np.ndarray:
    """A non-empty float array with only finite entries (and ``ndim`` dimensions if given)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers") from None
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite numbers")
    return arr
