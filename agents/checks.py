"""The one integer check of ``agents/`` (counts and sizes a user gives: ``--jobs``, ``--unit-size``, ...).

Real numbers are checked with :mod:`shield.cri.checks` (``finite_number``).
"""

from __future__ import annotations

from typing import Any


def integer_at_least(name: str, value: Any, low: int) -> int:
    """``value`` when it is an integer >= ``low`` (a bool is not), else a one-line ValueError.

    Raises:
        ValueError: ``"{name} must be an integer >= {low}, got {value!r}"``.
    """
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return value
