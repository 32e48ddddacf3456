"""Per-process caches for analyses that run the study's episodes outside a study run.

The privileged and diagnostic analyses (:mod:`agents.study.intent_oracle`,
:mod:`agents.study.stops`) run single episodes in worker processes of their own. A worker loads
each family's plain policy (from :data:`agents.study.conditions.DEFAULT_MODELS`) and reads each
shield YAML once, however many episodes it runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from shield.wrappers.config import ShieldConfig

__all__ = ["plain_policy_of", "shield_config_of"]

_POLICIES: dict[str, Any] = {}  # in a worker: family -> its plain policy, loaded once
_CONFIGS: dict[str, ShieldConfig] = {}  # in a worker: YAML path -> its ShieldConfig, read once


def plain_policy_of(family: str) -> Any:
    """The family's plain (shipped) policy, loaded once per process."""
    if family not in _POLICIES:
        from agents.study.conditions import DEFAULT_MODELS, plain_policy
        from agents.train.ppo import load_policy

        _POLICIES[family] = load_policy(DEFAULT_MODELS / plain_policy(family))
    return _POLICIES[family]


def shield_config_of(path: str) -> ShieldConfig:
    """The shield config of the YAML at ``path``, read once per process."""
    if path not in _CONFIGS:
        from shield.wrappers.config import load_shield_config

        _CONFIGS[path] = load_shield_config(path)
    return _CONFIGS[path]
