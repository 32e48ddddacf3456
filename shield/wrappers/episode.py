"""``EpisodeStats``: the one accumulator of per-episode CRI, intervention, mode and cost sums.

The wrappers (``CRIShield``, ``CRIInfo``), the training callback (``agents.train.callbacks``) and
the study (``agents.study``) all summarise an episode with it, so ``cri_mean``,
``intervention_rate`` and ``mode_share_<mode>`` mean the same everywhere; the innermost CRI
wrapper of a stack sums the safe-RL costs (``episode_cost``, ``episode_cost_collision``) with it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from enum import Enum
from typing import Any

from shield.cri.checks import finite_number, is_finite_number
from shield.filter.contracts import CRI_MODES, Mode


def _mode_name(mode: object) -> str:
    return str(mode.value) if isinstance(mode, Enum) else str(mode)


class EpisodeStats:
    """Per-step values of one episode -> its summary.

    Args:
        modes: Modes that get a ``mode_share_<mode>`` key (0 if never seen) as soon as any mode
            was recorded (default: the paper's three); other modes seen are added.
    """

    def __init__(self, modes: Iterable[str] = CRI_MODES) -> None:
        self.n = 0
        self.cri_sum = 0.0
        self.cri_max = 0.0
        self.cost_sum = 0.0
        self.collisions = 0.0
        self.interventions: int | None = None
        self.safety_interventions = 0
        self.modes: dict[str, int] | None = None
        self._default_modes = tuple(_mode_name(m) for m in modes)

    def add(
        self,
        cri: float,
        intervened: bool | None = None,
        mode: Mode | str | None = None,
        safety: bool = False,
    ) -> None:
        """Record one step.

        Args:
            cri: CRI_final of the step [-].
            intervened: Whether a shield changed the action (None: no shield).
            mode: The driving mode (a str or a StrEnum; None: no mode).
            safety: Whether the change was a safety intervention (a rule of
                ``shield.filter.contracts.SAFETY_CODES`` set the bound that bound); the other
                interventions shape comfort.
        """
        cri = finite_number("EpisodeStats.add: cri", cri)
        self.n += 1
        self.cri_sum += cri
        self.cri_max = max(self.cri_max, cri)
        if intervened is not None:
            self.interventions = (self.interventions or 0) + int(bool(intervened))
            self.safety_interventions += int(bool(intervened) and bool(safety))
        if mode is not None:
            if self.modes is None:
                self.modes = dict.fromkeys(self._default_modes, 0)
            name = _mode_name(mode)
            self.modes[name] = self.modes.get(name, 0) + 1

    def add_costs(self, cost: Any, collision: Any) -> None:
        """Record one step's safe-RL costs (``info["cost"]``, ``info["cost_collision"]``).

        A value that is not a finite number (an env's own key of another kind) counts as 0.
        """
        self.cost_sum += float(cost) if is_finite_number(cost) else 0.0
        self.collisions += float(collision) if is_finite_number(collision) else 0.0

    def costs(self) -> dict[str, float]:
        """``episode_cost`` and ``episode_cost_collision``: the sums of :meth:`add_costs`."""
        return {"episode_cost": self.cost_sum, "episode_cost_collision": self.collisions}

    def summary(self) -> dict[str, float]:
        """``cri_mean``, ``cri_max``; the intervention rates and ``mode_share_<mode>`` when recorded.

        ``intervention_rate`` counts every step the shield changed, of which
        ``safety_intervention_rate`` those for safety (floor, yield, lane refusal, sight) and
        ``comfort_intervention_rate`` the rest (caps, jerk bound, steering bound). Rates and
        shares are per step (``n`` steps; an empty episode gives zeros).
        """
        n = max(self.n, 1)
        out = {"cri_mean": self.cri_sum / n, "cri_max": self.cri_max}
        if self.interventions is not None:
            out["intervention_rate"] = self.interventions / n
            out["safety_intervention_rate"] = self.safety_interventions / n
            out["comfort_intervention_rate"] = (self.interventions - self.safety_interventions) / n
        if self.modes is not None:
            out.update({f"mode_share_{m}": c / n for m, c in self.modes.items()})
        return out


def mean_of(episodes: Iterable[Mapping[str, float]]) -> dict[str, float]:
    """Per key, the mean over the episodes that have the key (NaN values are skipped).

    Args:
        episodes: One mapping per episode (for example :meth:`EpisodeStats.summary` rows).

    Returns:
        ``{key: mean}`` for every key with at least one finite value.
    """
    sums: dict[str, float] = {}
    counts: dict[str, int] = {}
    for ep in episodes:
        for k, v in ep.items():
            v = float(v)
            if math.isnan(v):
                continue
            sums[k] = sums.get(k, 0.0) + v
            counts[k] = counts.get(k, 0) + 1
    return {k: sums[k] / counts[k] for k in sums}
