"""Road users' speed over time: piecewise constant acceleration, exact in closed form."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shield.cri.checks import finite_number, is_finite_number


@dataclass(frozen=True)
class SpeedProfile:
    """Speed along a road user's path over time, piecewise constant acceleration.

    Starts at ``speed``; each phase ``(t_start, accel, v_target)`` accelerates at ``accel``
    [m/s^2] from ``t_start`` [s] until the speed reaches ``v_target`` [m/s], then the speed is
    held. Phases must not overlap. Travelled distance and speed are exact (closed form).

    Attributes:
        speed: Initial speed [m/s], >= 0.
        phases: ``(t_start [s], accel [m/s^2], v_target [m/s])`` tuples, in time order.
    """

    speed: float
    phases: tuple[tuple[float, float, float], ...] = ()
    knots: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        finite_number("SpeedProfile.speed", self.speed, low=0.0)
        rows = []  # (t, s, v, a) from t on
        t, s, v = 0.0, 0.0, float(self.speed)
        for i, phase in enumerate(self.phases):
            if len(phase) != 3 or not all(is_finite_number(p) for p in phase) or phase[2] < 0:
                raise ValueError(f"SpeedProfile.phases[{i}] must be finite with v_target >= 0, got {phase!r}")
            t0, acc, target = (float(p) for p in phase)
            if t0 < t - 1e-9:
                raise ValueError(
                    f"SpeedProfile.phases[{i}] starts at {t0} s, before the last phase ends ({t} s)"
                )
            if t0 > t:
                rows.append((t, s, v, 0.0))
                s, t = s + v * (t0 - t), t0
            if acc != 0 and (target - v) * acc > 0:
                dur = (target - v) / acc
                rows.append((t, s, v, acc))
                s, t, v = s + v * dur + 0.5 * acc * dur**2, t + dur, target
        rows.append((t, s, v, 0.0))
        object.__setattr__(self, "knots", np.array(rows, dtype=float))

    def state(self, t: float | np.ndarray) -> tuple[Any, Any]:
        """Distance travelled [m] and speed [m/s] at time ``t`` [s] (scalars or arrays, t >= 0)."""
        tt = np.maximum(np.asarray(t, dtype=float), 0.0)
        k = np.searchsorted(self.knots[:, 0], tt, side="right") - 1
        t0, s0, v0, a = (self.knots[np.maximum(k, 0), j] for j in range(4))
        dt = tt - t0
        s, v = s0 + v0 * dt + 0.5 * a * dt**2, v0 + a * dt
        if np.ndim(t) == 0:
            return float(s), float(v)
        return s, v


def constant(speed: float) -> SpeedProfile:
    """Constant ``speed`` [m/s]."""
    return SpeedProfile(speed)


def parked() -> SpeedProfile:
    """Stationary."""
    return SpeedProfile(0.0)


def brake_to_stop(speed: float, t_brake: float, decel: float) -> SpeedProfile:
    """``speed`` [m/s] until ``t_brake`` [s], then braking at ``decel`` [m/s^2] (> 0) to a stop."""
    return SpeedProfile(speed, ((t_brake, -abs(decel), 0.0),))


def stop_and_go(
    speed: float, t_brake: float, decel: float, wait: float, accel: float, speed_go: float | None = None
) -> SpeedProfile:
    """Brake at ``t_brake`` with ``decel`` to 0, wait ``wait`` [s], speed up at ``accel`` to ``speed_go``."""
    t_go = t_brake + speed / abs(decel) + wait
    go = speed if speed_go is None else speed_go
    return SpeedProfile(speed, ((t_brake, -abs(decel), 0.0), (t_go, abs(accel), go)))
