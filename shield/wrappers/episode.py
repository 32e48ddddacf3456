"""``EpisodeStats``: the one accumulator of per-episode CRI, intervention and mode statistics.

The wrappers (``CRIShield``, ``CRIInfo``), the training callback (``agents.train.callbacks``) and
the study (``agents.study.evaluate``) all summarise an episode with it, so ``cri_mean``,
``intervention_rate`` and ``mode_share_<mode>`` mean the same everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from enum import Enum

#: Modes that always get a ``mode_share_<mode>`` key once any mode was recorded.
DEFAULT_MODES = ("aggressive", "neutral", "conservative")


def _mode_name(mode: object) -> str:
    return str(mode.value) if isinstance(mode, Enum) else str(mode)


class EpisodeStats:
    """Per-step values of one episode -> its summary.

    Args:
        modes: Modes that get a ``mode_share_<mode>`` key (0 if never seen) as soon as any mode
            was recorded; other modes seen are added.
    """

    def __init__(self, modes: Iterable[str] = DEFAULT_MODES) -> None:
        self.n = 0
        self.cri_sum = 0.0
        self.cri_max = 0.0
        self.cost_sum = 0.0
        self.collisions = 0.0
        self.interventions: int | None = None
        self.modes: dict[str, int] | None = None
        self._default_modes = tuple(_mode_name(m) for m in modes)

    def add(
        self,
        cri: float,
        intervened: bool | None = None,
        mode: object = None,
        *,
        cost: float | None = None,
        collision: float | None = None,
    ) -> None:
        """Record one step.

        Args:
            cri: CRI_final of the step [-].
            intervened: Whether a shield changed the action (None: no shield).
            mode: The driving mode (a str or a StrEnum; None: no mode).
            cost: The step's ``info["cost"]`` (None: not tracked).
            collision: The step's ``info["cost_collision"]`` (0 or 1; None: not tracked).
        """
        cri = float(cri)
        if not math.isfinite(cri):
            raise ValueError(f"EpisodeStats.add: cri must be finite, got {cri!r}")
        self.n += 1
        self.cri_sum += cri
        self.cri_max = max(self.cri_max, cri)
        if cost is not None:
            self.cost_sum += float(cost)
        if collision is not None:
            self.collisions += float(collision)
        if intervened is not None:
            self.interventions = (self.interventions or 0) + int(bool(intervened))
        if mode is not None:
            if self.modes is None:
                self.modes = dict.fromkeys(self._default_modes, 0)
            name = _mode_name(mode)
            self.modes[name] = self.modes.get(name, 0) + 1

    def summary(self) -> dict[str, float]:
        """``cri_mean`` and ``cri_max``; ``intervention_rate`` and ``mode_share_<mode>`` when recorded.

        Rates and shares are per step (``n`` steps; an empty episode gives zeros).
        """
        n = max(self.n, 1)
        out = {"cri_mean": self.cri_sum / n, "cri_max": self.cri_max}
        if self.interventions is not None:
            out["intervention_rate"] = self.interventions / n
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
