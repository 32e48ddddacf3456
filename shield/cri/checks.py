"""The input checks of the project: a real, finite number; an integer (bools refused); the scene error.

Every room validates user input with these, so a bad field gets the same kind of one-line
error everywhere: the field's name and the value it was given.
"""

from __future__ import annotations

import math
from numbers import Real
from typing import Any, TypeGuard


def is_finite_number(value: Any) -> TypeGuard[float]:
    """Whether ``value`` is a real, finite number (a bool is not; numpy scalars are)."""
    if type(value) is float:  # the common case, without the ABC's isinstance (a scene's fields)
        return math.isfinite(value)
    return isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)


def finite_number(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    error: type[Exception] = ValueError,
) -> float:
    """``value`` as a float, or ``error`` naming ``name`` and the value.

    Args:
        name: The field's name, as the user wrote it (``"CRIParams.alpha"``, ``"dt"``).
        value: The value given.
        low: Smallest allowed value (None: no bound).
        high: Largest allowed value (None: no bound).
        low_open: Whether ``low`` itself is refused (``> low`` rather than ``>= low``).
        error: The exception class raised (``ValueError`` unless a room has its own).

    Raises:
        Exception: ``error`` with one line: ``"{name} must be ..., got {value!r}"``.
    """
    if not is_finite_number(value):
        raise error(f"{name} must be a finite number, got {value!r}")
    v = float(value)
    if low is not None and (v <= low if low_open else v < low):
        raise error(f"{name} must be {'>' if low_open else '>='} {low}, got {value!r}")
    if high is not None and v > high:
        raise error(f"{name} must be <= {high}, got {value!r}")
    return v


def integer_at_least(name: str, value: Any, low: int) -> int:
    """``value`` when it is an integer >= ``low`` (a bool is not), else a one-line ValueError.

    Raises:
        ValueError: ``"{name} must be an integer >= {low}, got {value!r}"``.
    """
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return value


class SceneError(ValueError):
    """A scene field is missing or holds a bad value; ``field`` names it."""

    def __init__(self, field_name: str, message: str) -> None:
        super().__init__(f"{field_name}: {message}")
        self.field = field_name
