"""``StrEnum``: the one base of the project's string-valued enums (modes, rule codes, kinds, ...)."""

from __future__ import annotations

from enum import Enum


class StrEnum(str, Enum):  # noqa: UP042 - enum.StrEnum is 3.11+, the project supports 3.10
    """A str-valued Enum whose ``str()`` is its value (``enum.StrEnum`` from Python 3.11)."""

    def __str__(self) -> str:
        return str(self.value)
