"""Per-episode metrics of the paper (Bench2Drive's definitions where they apply).

* CpR: collisions per route (highway-env ends an episode at the first collision: 0 or 1).
* CpK: collisions per kilometre driven (per episode; the report also gives the pooled ratio).
* RT: route timeout: the episode ran out of time before completing its route, without a crash.
* SP: score penalty = 0.6 ** (collisions with vehicles) * 0.65 ** (collisions with static objects).
* CS: composed score = 100 * route completion * SP.
* MAJ, SAJ, MJ: mean, standard deviation and maximum of the absolute jerk [m/s^3] of the ego,
  from its speed recorded after every simulation step (a = diff(v) / dt, jerk = diff(a) / dt).

:class:`Objective`: the three a tuning study optimises and a trained variant is reported by
(CpR down, CS up, MAJ down), written once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np

from shield.cri.enums import StrEnum

PENALTY_VEHICLE = 0.6
PENALTY_STATIC = 0.65
#: Each row metric's name in tables.
LABELS = {
    "cpr": "CpR",
    "cpk": "CpK",
    "cs": "CS",
    "sp": "SP",
    "rt": "RT",
    "maj": "MAJ",
    "saj": "SAJ",
    "mj": "MJ",
    "distance_m": "dist [m]",
    "mean_speed": "speed [m/s]",
    "intervention_rate": "interv.",
    "safety_intervention_rate": "safety interv.",
}


class Objective(StrEnum):
    """The study's headline metrics, in their order: collisions per route, composed score, jerk."""

    CPR = "cpr"
    CS = "cs"
    MAJ = "maj"

    @property
    def direction(self) -> Literal["minimize", "maximize"]:
        """``"minimize"`` or ``"maximize"`` (Optuna's words)."""
        return "maximize" if self is Objective.CS else "minimize"

    @property
    def label(self) -> str:
        """The paper's name (``CpR``, ``CS``, ``MAJ``)."""
        return LABELS[self.value]

    @property
    def decimals(self) -> int:
        """Decimals a table shows it with."""
        return 2 if self is Objective.CS else 3


#: The objectives' column names, in order.
OBJECTIVE_KEYS: tuple[str, ...] = tuple(o.value for o in Objective)


def objectives_text(values: Sequence[float]) -> str:
    """``CpR 0.100, CS 71.25, MAJ 0.512``: the objectives' values (in their order) in words."""
    return ", ".join(f"{o.label} {v:.{o.decimals}f}" for o, v in zip(Objective, values))


def jerk_stats(speeds: Sequence[float], dt: float) -> tuple[float, float, float]:
    """(MAJ, SAJ, MJ) [m/s^3] from speeds [m/s] sampled every ``dt`` [s]; zeros if too short."""
    v = np.asarray(speeds, dtype=float)
    if v.size < 3:
        return 0.0, 0.0, 0.0
    jerk = np.abs(np.diff(v, n=2)) / dt**2
    return float(jerk.mean()), float(jerk.std()), float(jerk.max())


def path_length(positions: Sequence[tuple[float, float]]) -> float:
    """Distance driven [m]: the summed length of the recorded position steps."""
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def score_penalty(vehicle_collisions: int, static_collisions: int) -> float:
    """SP = 0.6 ** vehicle collisions * 0.65 ** static collisions."""
    return PENALTY_VEHICLE**vehicle_collisions * PENALTY_STATIC**static_collisions


def episode_metrics(
    *,
    speeds: Sequence[float],
    positions: Sequence[tuple[float, float]],
    dt: float,
    vehicle_collisions: int,
    static_collisions: int,
    completion: float,
    truncated: bool,
) -> dict[str, float]:
    """All metrics of one episode.

    Args:
        speeds: Ego speed after every simulation step [m/s].
        positions: Ego position after every simulation step [m].
        dt: Simulation step [s].
        vehicle_collisions: Collisions with vehicles.
        static_collisions: Collisions with static objects.
        completion: Route completion in [0, 1].
        truncated: Whether the episode ran out of time.
    """
    if not 0.0 <= completion <= 1.0 or math.isnan(completion):
        raise ValueError(f"route completion must be in [0, 1], got {completion!r}")
    dist = path_length(positions)
    coll = vehicle_collisions + static_collisions
    sp = score_penalty(vehicle_collisions, static_collisions)
    maj, saj, mj = jerk_stats(speeds, dt)
    duration = max((len(speeds) - 1) * dt, dt)
    return {
        "collisions": float(coll),
        "collision": float(coll > 0),
        "cpr": float(coll),
        "cpk": coll / max(dist / 1000.0, 1e-3),
        "distance_m": dist,
        "completion": float(completion),
        "sp": sp,
        "cs": 100.0 * completion * sp,
        "rt": float(bool(truncated) and coll == 0 and completion < 0.999),
        "maj": maj,
        "saj": saj,
        "mj": mj,
        "mean_speed": float(np.mean(speeds)) if len(speeds) else 0.0,
        "duration_s": duration,
    }
