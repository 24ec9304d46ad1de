"""Checks of user-given numbers and values, each raising a PlanarPoseError that names the value.

Shared by the Python API of the applications (board descriptions, detector and tracker
parameters) and the command line, so that both refuse the same inputs with the same words.
Numbers from files must be real numbers of the file's syntax: a boolean or a string is not a
number, and neither is NaN or infinity.
"""

from __future__ import annotations

import math
from typing import Any

import planarpose


def _as_float(v: Any, what: str) -> float:
    if isinstance(v, (bool, str, bytes)) or v is None:
        raise planarpose.PlanarPoseError(f"{what} must be a number, got {v!r}")
    try:
        f = float(v)
    except (TypeError, ValueError, OverflowError):
        raise planarpose.PlanarPoseError(f"{what} must be a number, got {v!r}") from None
    if not math.isfinite(f):
        raise planarpose.PlanarPoseError(f"{what} must be a finite number, got {f}")
    return f


def finite(v: Any, what: str) -> float:
    """``v`` as a finite float."""
    return _as_float(v, what)


def positive_finite(v: Any, what: str) -> float:
    """``v`` as a finite float > 0."""
    f = _as_float(v, what)
    if not f > 0:
        raise planarpose.PlanarPoseError(f"{what} must be positive, got {f:g}")
    return f


def nonnegative_finite(v: Any, what: str) -> float:
    """``v`` as a finite float >= 0."""
    f = _as_float(v, what)
    if not f >= 0:
        raise planarpose.PlanarPoseError(f"{what} must be zero or positive, got {f:g}")
    return f


def integer(v: Any, what: str, low: int | None = None, high: int | None = None) -> int:
    """``v`` as an int within [low, high] (a float is accepted only when whole)."""
    if isinstance(v, bool):
        raise planarpose.PlanarPoseError(f"{what} must be an integer, got {v!r}")
    if isinstance(v, float):
        if not (math.isfinite(v) and v == int(v)):
            raise planarpose.PlanarPoseError(f"{what} must be an integer, got {v!r}")
        v = int(v)
    if not isinstance(v, int):
        try:
            v = int(v.__index__())
        except (AttributeError, TypeError):
            raise planarpose.PlanarPoseError(f"{what} must be an integer, got {v!r}") from None
    if (low is not None and v < low) or (high is not None and v > high):
        if high is None:
            raise planarpose.PlanarPoseError(f"{what} must be >= {low}, got {v}")
        if low is None:
            raise planarpose.PlanarPoseError(f"{what} must be <= {high}, got {v}")
        raise planarpose.PlanarPoseError(f"{what} must be between {low} and {high}, got {v}")
    return v


def flag(v: Any, what: str) -> bool:
    """``v`` as a bool (only true/false, or 0/1)."""
    if isinstance(v, bool):
        return v
    if isinstance(v, int) and v in (0, 1):
        return bool(v)
    raise planarpose.PlanarPoseError(f"{what} must be true or false, got {v!r}")


def text(v: Any, what: str) -> str:
    """``v`` as a non-empty string."""
    if not isinstance(v, str) or not v.strip():
        raise planarpose.PlanarPoseError(f"{what} must be a non-empty string, got {v!r}")
    return v.strip()
