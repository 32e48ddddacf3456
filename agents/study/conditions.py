"""The study's conditions: which policy, which shield, which CRI variant (see :mod:`agents.study.evaluate`).

A condition's definition is part of a run folder's settings fingerprint
(:mod:`agents.study.runs`): its fields are hashed as they are, so a field added here changes
every fingerprint.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from agents.study.runs import config_hash
from shield.filter.contracts import ShieldKind

if TYPE_CHECKING:
    from shield.wrappers.config import ShieldConfig

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MODELS = ROOT / "models"
DEFAULT_SHIELD_CONFIG = ROOT / "configs" / "shield.yaml"  # a run's shield config unless told
TUNED_CONFIG = "results/tune/chosen.yaml"  # written by ``cri-shield tune`` (its chosen point)


@dataclass(frozen=True)
class Condition:
    """One evaluated condition.

    Attributes:
        name: Condition name.
        policy: ``"plain"`` (the family's plain policy) or a model directory name.
        shield: None (unshielded) or the :class:`~shield.filter.contracts.ShieldKind` of the
            shield at test time (``FLOOR``: the kinematic floor alone).
        ttc_mode: CRI TTC variant for the shield.
        extended_speeds: Braking authority without CRI (the ablation).
        observation: Append the CRI features to the policy's observation.
        families: Families it applies to (None: all).
        shield_config: The condition's own shield config (a path from the repository root),
            instead of the run's; ``--tuned-config`` replaces it for ``cri_tuned``.
        replicate_of: The condition this one repeats with a policy trained with another seed
            (reported together: :mod:`agents.report.seeds`).
        train_seed: The training seed of the condition's policy.
    """

    name: str
    policy: str = "plain"
    shield: ShieldKind | None = None
    ttc_mode: str = "paper"
    extended_speeds: bool = False
    observation: bool = False
    families: tuple[str, ...] | None = None
    shield_config: str | None = None
    replicate_of: str | None = None
    train_seed: int = 0

    def applies_to(self, family: str) -> bool:
        """Whether the condition is run on ``family``."""
        return self.families is None or family in self.families

    def policy_dir(self, models: Path, family: str) -> Path:
        """The folder of the condition's policy for ``family`` under ``models``."""
        return models / (plain_policy(family) if self.policy == "plain" else self.policy)


def plain_policy(family: str) -> str:
    """The plain policy's model name of a highway-env family or of a SUMO one (``sumo_<family>``)."""
    from envs.suite import FAMILIES

    if family in FAMILIES:
        return FAMILIES[family].policy
    from agents.study.sumo import sumo_policy

    return sumo_policy(family)


_HIGHWAY = ("highway",)
CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("baseline"),
        Condition("cri_paper", shield=ShieldKind.CRI, ttc_mode="paper"),
        Condition("cri_extent", shield=ShieldKind.CRI, ttc_mode="extent"),
        Condition("cri_conflict", shield=ShieldKind.CRI, ttc_mode="conflict"),
        Condition("rule", shield=ShieldKind.RULE),
        Condition("floor", shield=ShieldKind.FLOOR),
        # the paper's mechanism alone: the modes adapt the controls; no floor, crossing rule, lane gate
        Condition("paper_modes", shield=ShieldKind.MODES),
        Condition("cri_tuned", shield=ShieldKind.CRI, ttc_mode="paper", shield_config=TUNED_CONFIG),
        Condition("authority", extended_speeds=True),
        Condition("trained_obs", policy="ppo_observation_highway", observation=True, families=_HIGHWAY),
        Condition("trained_reward", policy="ppo_reward_highway", families=_HIGHWAY),
        Condition("trained_shield", policy="ppo_shield_highway", shield=ShieldKind.CRI, families=_HIGHWAY),
        # trained_reward's config trained with two more seeds (cri-shield train --seeds 1,2)
        Condition(
            "trained_reward_s1",
            policy="ppo_reward_highway_s1",
            families=_HIGHWAY,
            replicate_of="trained_reward",
            train_seed=1,
        ),
        Condition(
            "trained_reward_s2",
            policy="ppo_reward_highway_s2",
            families=_HIGHWAY,
            replicate_of="trained_reward",
            train_seed=2,
        ),
    )
}
#: The conditions whose episodes also leave a trace (speed, CRI, modes over time).
TRACE_CONDITIONS = ("baseline", "cri_paper", "cri_extent", "cri_conflict")


def check_conditions(conditions: list[str]) -> None:
    """Raise a one-line ValueError for an empty list or an unknown condition name."""
    if not conditions:
        raise ValueError(f"no condition given; known: {', '.join(CONDITIONS)}")
    for c in conditions:
        if c not in CONDITIONS:
            raise ValueError(f"unknown condition {c!r}; known: {', '.join(CONDITIONS)}")


def condition_configs(
    conditions: list[str], tuned_config: str | Path | None
) -> dict[str, tuple[Path, ShieldConfig]]:
    """``{condition: (path, parsed config)}`` of the conditions with a shield config of their own.

    Raises:
        ValueError: Such a condition's config file is missing.
    """
    from shield.wrappers.config import load_shield_config

    out = {}
    for c in dict.fromkeys(conditions):
        own = CONDITIONS[c].shield_config
        if own is None:
            continue
        path = Path(tuned_config) if tuned_config else ROOT / own
        if not path.is_file():
            raise ValueError(
                f"condition {c}: no shield config at {path} (make one with cri-shield tune, "
                "or give --tuned-config)"
            )
        out[c] = (path, load_shield_config(path))
    return out


def condition_hash(name: str, own: dict[str, tuple[Path, ShieldConfig]]) -> str:
    """A condition's definition; with a config of its own, that config's values too."""
    cond = CONDITIONS[name]
    if name not in own:
        return config_hash(cond)
    return config_hash({**asdict(cond), "shield_config": config_hash(own[name][1])})
