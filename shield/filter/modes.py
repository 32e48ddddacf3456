"""Driving modes M(r*, theta*): the paper's mode selection from the sector risks, with memory.

The paper selects one of three driving styles (aggressive, neutral, conservative) from the
aggregated and directional CRI in every control cycle. Its thresholds are the project's
(:class:`~shield.filter.params.ShieldParams`):

Directions. With n sectors, *front* are the sectors whose centre is within ``front_angle`` of
straight ahead (sectors 7, 0, 1 for eight), *rear* within ``front_angle`` of straight behind
(3, 4, 5), *positive side* the sectors with sin(centre) > 0 (1, 2, 3: the right in highway-env),
*negative side* those with sin(centre) < 0 (5, 6, 7: the left in highway-env).

Mode with memory. Each tick keeps a sector memory ``mem = max(R_now, decay ** dt * mem_before)``
(``decay`` per second, ``dt`` the tick's period), so risk lingers after a hazard has passed (the
paper's case study: the ego resumes conservatively). The mode is ``conservative`` if the
remembered front risk is at least ``conservative_front`` or the remembered CRI_final at least
``conservative_cri``; else ``neutral`` if they reach ``neutral_front`` / ``neutral_cri``; else
``aggressive``. Hysteresis: once conservative, the mode stays conservative until both fall below
the neutral thresholds.

What each mode does to the controls is the envelope's business (:mod:`shield.filter.rules`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shield.cri.assess import Assessment
from shield.filter.contracts import Mode
from shield.filter.params import ShieldParams

__all__ = ["Directions", "ModeSelector"]


@dataclass(frozen=True)
class Directions:
    """Which sectors are front, rear and on each side, for n sectors."""

    front: np.ndarray
    rear: np.ndarray
    positive: np.ndarray  # sin(centre) > 0: the right in highway-env
    negative: np.ndarray  # sin(centre) < 0: the left in highway-env

    @classmethod
    def for_sectors(cls, n: int, front_angle_deg: float) -> Directions:
        """Direction masks for n sectors centred on k * 360 / n degrees."""
        c = 2.0 * np.pi * np.arange(n) / n
        cosang = np.cos(c)
        lim = math.cos(math.radians(front_angle_deg)) - 1e-9
        return cls(
            front=cosang >= lim,
            rear=cosang <= -lim,
            positive=np.sin(c) > 1e-9,
            negative=np.sin(c) < -1e-9,
        )

    def side(self, sign: int) -> np.ndarray:
        """The mask of the positive (+1) or negative (-1) side."""
        return self.positive if sign > 0 else self.negative


class ModeSelector:
    """M(r*, theta*): the mode from the sector risks, with a decaying sector memory."""

    def __init__(self, params: ShieldParams, n_sectors: int) -> None:
        self.params = params
        self.dirs = Directions.for_sectors(n_sectors, params.front_angle)
        self.memory = np.zeros(n_sectors)
        self.cri_memory = 0.0
        self.mode = Mode.AGGRESSIVE

    def reset(self) -> None:
        """Forget the memory (new episode)."""
        self.memory[:] = 0.0
        self.cri_memory = 0.0
        self.mode = Mode.AGGRESSIVE

    def update(self, a: Assessment, dt: float = 1.0) -> Mode:
        """Fold one assessment into the memory (``dt`` [s] since the last) and return the mode."""
        p = self.params
        k = p.decay ** max(dt, 0.0)
        np.maximum(a.sectors, k * self.memory, out=self.memory)
        self.cri_memory = max(float(a.cri), k * self.cri_memory)
        front = float(self.memory[self.dirs.front].max(initial=0.0))
        neutral = front >= p.neutral_front or self.cri_memory >= p.neutral_cri
        if (
            front >= p.conservative_front
            or self.cri_memory >= p.conservative_cri
            or (self.mode == Mode.CONSERVATIVE and neutral)
        ):
            self.mode = Mode.CONSERVATIVE
        elif neutral:
            self.mode = Mode.NEUTRAL
        else:
            self.mode = Mode.AGGRESSIVE
        return self.mode
