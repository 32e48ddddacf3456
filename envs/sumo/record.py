"""Record the ego's speed and position after every SUMO step (the study's metrics need them)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from envs.sumo.env import SumoEnv


class SumoRecorder(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The ego's speed [m/s] and front-bumper position [m] after reset and every SUMO step.

    SUMO's counterpart of :class:`envs.factory.SimRecorder`: one SUMO step is one env step,
    so the record has one entry per step while the ego is in the simulation (a step that
    removes it, at its route's end, adds none). ``speeds``, ``positions`` and ``dt`` [s] hold
    the episode so far.

    Raises:
        TypeError: If ``env.unwrapped`` is not a :class:`~envs.sumo.env.SumoEnv`.
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        if not isinstance(env.unwrapped, SumoEnv):
            raise TypeError(f"SumoRecorder needs a SumoEnv, got {type(env.unwrapped).__name__}")
        self.sumo: SumoEnv = env.unwrapped
        self.speeds: list[float] = []
        self.positions: list[tuple[float, float]] = []
        self.dt = self.sumo.dt

    def _record(self) -> None:
        u = self.sumo
        if u.ego_id not in u.sim.vehicle.getIDList():
            return
        x, y = u.sim.vehicle.getPosition(u.ego_id)
        self.speeds.append(float(u.sim.vehicle.getSpeed(u.ego_id)))
        self.positions.append((float(x), float(y)))

    def reset(self, **kwargs: Any) -> Any:
        """Reset and start a new record."""
        out = self.env.reset(**kwargs)
        self.speeds.clear()
        self.positions.clear()
        self._record()
        return out

    def step(self, action: Any) -> Any:
        """Step, then record the ego."""
        out = self.env.step(action)
        self._record()
        return out
