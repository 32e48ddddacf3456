"""Commented YAML configs loaded into typed, validated dataclasses (unknown keys are an error).

A shield config has up to three sections: ``cri`` (:class:`~shield.cri.params.CRIParams` fields),
``shield`` (:class:`~shield.filter.params.ShieldParams` fields) and ``reward`` (:class:`RewardParams`).
:func:`resolve_config` turns whatever a caller holds (nothing, a :class:`ShieldConfig`, a YAML
path, a mapping shaped like the YAML, plus per-section overrides) into one :class:`ShieldConfig`;
the wrappers and ``envs.factory.make_env`` accept all of these through it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from shield.cri.checks import finite_number, is_finite_number
from shield.cri.enums import StrEnum
from shield.cri.params import CRIParams
from shield.filter.params import ShieldParams

SECTIONS = ("cri", "shield", "reward")


class ConfigError(ValueError):
    """A config holds an unknown key or a bad value; the message names the source and the key."""


class RewardForm(StrEnum):
    """The form of :class:`shield.wrappers.CRIReward`'s shaping (its docstring has the formulas)."""

    PENALTY = "penalty"
    POTENTIAL = "potential"
    BONUS = "bonus"


@dataclass(frozen=True)
class RewardParams:
    """Reward shaping (see :class:`shield.wrappers.CRIReward`).

    Attributes:
        k: Shaping weight [-], finite, >= 0.
        form: A :class:`RewardForm` (a str is taken as its value: ``"penalty"``,
            ``"potential"`` or ``"bonus"``).
        gamma: Discount of the potential form, in [0, 1].
    """

    k: float = 0.5
    form: RewardForm = RewardForm.BONUS
    gamma: float = 0.99

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "form", RewardForm(self.form))
        except ValueError:
            known = ", ".join(RewardForm)
            raise ValueError(f"RewardParams.form must be one of {known}, got {self.form!r}") from None
        finite_number("RewardParams.k", self.k, low=0)
        if not (is_finite_number(self.gamma) and 0 <= self.gamma <= 1):
            raise ValueError(f"RewardParams.gamma must be in [0, 1], got {self.gamma!r}")


@dataclass(frozen=True)
class ShieldConfig:
    """All CRI settings of one run: the ``cri``, ``shield`` and ``reward`` sections."""

    cri: CRIParams = field(default_factory=CRIParams)
    shield: ShieldParams = field(default_factory=ShieldParams)
    reward: RewardParams = field(default_factory=RewardParams)

    def __post_init__(self) -> None:
        expected = {"cri": CRIParams, "shield": ShieldParams, "reward": RewardParams}
        for name, cls in expected.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ConfigError(f"ShieldConfig.{name} must be {cls.__name__}, got {type(value).__name__}")


def _check_keys(cls: type, values: Mapping[str, Any], where: str) -> None:
    """One ConfigError naming the keys of ``values`` that are not fields of ``cls``."""
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {', '.join(map(str, unknown))}; known: {', '.join(sorted(known))}"
        )


def _build(cls, values: Any, where: str):
    if values is None:
        return cls()
    if not isinstance(values, Mapping):
        raise ConfigError(f"{where}: must be a mapping, got {values!r}")
    _check_keys(cls, values, where)
    try:
        return cls(**dict(values))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def shield_config_from_dict(data: Mapping[str, Any] | None, where: str = "config") -> ShieldConfig:
    """Build a :class:`ShieldConfig` from a mapping with sections cri, shield, reward."""
    data = data or {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: must be a mapping with sections cri, shield, reward, got {data!r}")
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ConfigError(
            f"{where}: unknown section(s) {', '.join(map(str, unknown))}; known: cri, shield, reward"
        )
    return ShieldConfig(
        cri=_build(CRIParams, data.get("cri"), f"{where}: cri"),
        shield=_build(ShieldParams, data.get("shield"), f"{where}: shield"),
        reward=_build(RewardParams, data.get("reward"), f"{where}: reward"),
    )


def load_yaml(path: str | os.PathLike) -> dict[str, Any]:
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


def load_shield_config(path: str | os.PathLike) -> ShieldConfig:
    """Load a shield config file (``configs/shield.yaml``)."""
    return shield_config_from_dict(load_yaml(path), where=str(path))


def _override(current: Any, value: Any, cls: type, name: str) -> Any:
    """One section: the dataclass replaces it, a mapping changes the named fields of it."""
    if value is None:
        return current
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        _check_keys(cls, value, name)
        try:
            return replace(current, **dict(value))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{name}: {exc}") from None
    kind = "a dataclass of another type" if is_dataclass(value) else type(value).__name__
    raise ConfigError(
        f"{name}: must be {cls.__name__} or a mapping of its fields, got {kind} ({value!r:.60})"
    )


def resolve_config(
    config: ShieldConfig | str | os.PathLike | Mapping[str, Any] | None = None,
    *,
    cri_params: CRIParams | Mapping[str, Any] | None = None,
    shield_params: ShieldParams | Mapping[str, Any] | None = None,
    reward_params: RewardParams | Mapping[str, Any] | None = None,
) -> ShieldConfig:
    """One :class:`ShieldConfig` from a config and per-section overrides.

    Args:
        config: None (the defaults), a :class:`ShieldConfig`, a YAML path (``str`` or
            ``os.PathLike``), or a mapping with the YAML's structure (sections ``cri``,
            ``shield``, ``reward``; each optional).
        cri_params: Overrides the ``cri`` section: a :class:`~shield.cri.params.CRIParams` replaces
            it, a mapping changes only the fields it names (``{"ttc_mode": "extent"}``).
        shield_params: The same for the ``shield`` section (``ShieldParams`` or a mapping).
        reward_params: The same for the ``reward`` section (:class:`RewardParams` or a mapping).

    Returns:
        The validated config.

    Raises:
        ConfigError: One line naming the bad argument, section or field and its value.
    """
    if config is None:
        cfg = ShieldConfig()
    elif isinstance(config, ShieldConfig):
        cfg = config
    elif isinstance(config, str | os.PathLike):
        cfg = load_shield_config(config)
    elif isinstance(config, Mapping):
        cfg = shield_config_from_dict(config, where="config")
    else:
        raise ConfigError(
            "config: must be None, a ShieldConfig, a YAML path or a mapping with sections "
            f"cri, shield, reward, got {type(config).__name__} ({config!r:.60})"
        )
    return ShieldConfig(
        cri=_override(cfg.cri, cri_params, CRIParams, "cri_params"),
        shield=_override(cfg.shield, shield_params, ShieldParams, "shield_params"),
        reward=_override(cfg.reward, reward_params, RewardParams, "reward_params"),
    )
