"""Perception degradation on SUMO: the visibility levels of :mod:`envs.perception`, per SUMO step.

:class:`SumoPerception` draws, after every ``reset`` and ``step`` (one SUMO step is one control
tick), one perceived copy of every other vehicle from SUMO's ground truth
(:meth:`~envs.sumo.env.SumoEnv.vehicles`): missed with probability ``miss_prob``, dropped when
its centre is beyond ``range_m`` of the ego's, and otherwise seen with Gaussian noise on its
position (``pos_sigma`` per axis, the whole body moved) and on its speed along its heading
(``vel_sigma``), as :class:`~envs.perception.DegradedPerception` does on highway-env. The
policy's observation is rebuilt from those copies (:meth:`~envs.sumo.env.SumoEnv.observe`)
and :func:`~envs.sumo.provider.sumo_scene` gives the shield the same ones, with the range as
its sight: both see the same degraded world. The ego's own state is exact.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from envs.perception import PerceptionWrapper, Visibility, visibility_of
from envs.sumo.env import SumoEnv, SumoVehicle
from envs.sumo.provider import vehicle_state


class SumoPerception(PerceptionWrapper):
    """Degrade what the policy and the shield perceive of a :class:`~envs.sumo.env.SumoEnv`.

    Args:
        env: A SUMO env (or a chain around one).
        visibility: A :class:`~envs.perception.Visibility` or a level name.
        seed: Seed of the perception noise (independent of SUMO's own randomness); a
            ``reset(seed=s)`` restarts the noise from ``(seed, s)``, so the same seed gives the
            same episode, perception included.

    Raises:
        TypeError: If ``env.unwrapped`` is not a ``SumoEnv`` or the seed is not an int.
        ValueError: An unknown level name.
    """

    def __init__(self, env: gym.Env, visibility: Visibility | str, seed: int = 0) -> None:
        visibility = visibility_of(visibility, seed, "SumoPerception")
        if not isinstance(env.unwrapped, SumoEnv):
            raise TypeError(f"SumoPerception needs a SumoEnv, got {type(env.unwrapped).__name__}")
        gym.utils.RecordConstructorArgs.__init__(self, visibility=visibility, seed=seed)
        super().__init__(env)
        self.visibility = visibility
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.ghosts: tuple[SumoVehicle, ...] = ()

    def _perceive(self) -> None:
        u: Any = self.env.unwrapped
        sim, ego = u.sim, u.ego_id
        if ego not in sim.vehicle.getIDList():  # the ego has left (arrived): nothing to see
            self.ghosts = ()
            return
        x, y = sim.vehicle.getPosition(ego)
        ex, ey = vehicle_state(x, y, sim.vehicle.getAngle(ego), 0.0, sim.vehicle.getLength(ego))[:2]
        v = self.visibility
        ghosts = []
        for o in u.vehicles():
            cx, cy = vehicle_state(o.front_x, o.front_y, o.angle, o.speed, o.length)[:2]
            missed = self.rng.random() < v.miss_prob
            noise = self.rng.normal(size=3)
            if missed or math.hypot(cx - ex, cy - ey) > v.range_m:
                continue
            if v.pos_sigma == 0 and v.vel_sigma == 0:
                ghosts.append(o)
                continue
            ghosts.append(
                replace(
                    o,
                    front_x=o.front_x + v.pos_sigma * float(noise[0]),
                    front_y=o.front_y + v.pos_sigma * float(noise[1]),
                    speed=o.speed + v.vel_sigma * float(noise[2]),
                )
            )
        self.ghosts = tuple(ghosts)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        u: Any = self.env.unwrapped
        if u.ego_id not in u.sim.vehicle.getIDList():
            return obs  # the env's last observation (the ego has arrived)
        return u.observe(self.ghosts)

    def _reseed(self, seed: int) -> None:
        self.rng = np.random.default_rng([self.seed, seed])


def find_sumo_perception(env: Any) -> SumoPerception | None:
    """The :class:`SumoPerception` wrapper in ``env``'s chain, if any."""
    from shield.wrappers.chain import find_wrapper

    return find_wrapper(env, SumoPerception)
