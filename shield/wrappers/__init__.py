"""The gymnasium wrappers: the only gymnasium code in ``shield/``.

``CRIObservation`` (sector risks in the observation), ``CRIShield`` (the control-rate shield),
``CRIReward`` (reward shaping) and ``CRIInfo`` (monitoring) share one per-tick
:class:`~shield.wrappers.state.CRIState`, so a stack assesses each tick once.
"""

from shield.wrappers.config import RewardForm, RewardParams, ShieldConfig, load_shield_config
from shield.wrappers.episode import EpisodeStats
from shield.wrappers.info import CRIInfo
from shield.wrappers.observation import CRIObservation, Direction
from shield.wrappers.reward import CRIReward
from shield.wrappers.shield import CRIShield

__all__ = [
    "CRIInfo",
    "CRIObservation",
    "CRIReward",
    "CRIShield",
    "Direction",
    "EpisodeStats",
    "RewardForm",
    "RewardParams",
    "ShieldConfig",
    "load_shield_config",
]
