"""Commented YAML configs loaded into typed, validated dataclasses (unknown keys are an error).

A shield config has up to three sections: ``cri`` (:class:`~shield.params.CRIParams` fields),
``shield`` (:class:`~shield.modes.ShieldParams` fields) and ``reward`` (:class:`RewardParams`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from .modes import ShieldParams
from .params import CRIParams


class ConfigError(ValueError):
    """A config file holds an unknown key or a bad value; the message names the file and key."""


@dataclass(frozen=True)
class RewardParams:
    """Reward shaping (see :class:`shield.wrappers.CRIReward`)."""

    k: float = 0.5
    form: str = "bonus"
    gamma: float = 0.99

    def __post_init__(self) -> None:
        if self.form not in ("penalty", "potential", "bonus"):
            raise ValueError(f"RewardParams.form must be penalty, potential or bonus, got {self.form!r}")
        if not (isinstance(self.k, int | float) and math.isfinite(self.k) and self.k >= 0):
            raise ValueError(f"RewardParams.k must be a finite number >= 0, got {self.k!r}")
        if not (isinstance(self.gamma, int | float) and 0 <= self.gamma <= 1):
            raise ValueError(f"RewardParams.gamma must be in [0, 1], got {self.gamma!r}")


@dataclass(frozen=True)
class ShieldConfig:
    """All CRI settings of one run."""

    cri: CRIParams = field(default_factory=CRIParams)
    shield: ShieldParams = field(default_factory=ShieldParams)
    reward: RewardParams = field(default_factory=RewardParams)


def _build(cls, values: Any, where: str):
    if values is None:
        return cls()
    if not isinstance(values, dict):
        raise ConfigError(f"{where}: must be a mapping, got {values!r}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def shield_config_from_dict(data: dict[str, Any] | None, where: str = "config") -> ShieldConfig:
    """Build a :class:`ShieldConfig` from a mapping with sections cri, shield, reward."""
    data = data or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: must be a mapping")
    unknown = sorted(set(data) - {"cri", "shield", "reward"})
    if unknown:
        raise ConfigError(f"{where}: unknown section(s) {', '.join(unknown)}; known: cri, shield, reward")
    return ShieldConfig(
        cri=_build(CRIParams, data.get("cri"), f"{where}: cri"),
        shield=_build(ShieldParams, data.get("shield"), f"{where}: shield"),
        reward=_build(RewardParams, data.get("reward"), f"{where}: reward"),
    )


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: invalid YAML ({exc})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: must hold a mapping at the top level")
    return data


def load_shield_config(path: str | Path) -> ShieldConfig:
    """Load a shield config file (``configs/shield.yaml``)."""
    return shield_config_from_dict(load_yaml(path), where=str(path))
