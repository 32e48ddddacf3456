"""Perception degradation: visibility levels that hit the policy's observation and the shield alike.

Each tick, :class:`DegradedPerception` draws one perceived copy ("ghost") of every other road
user: it is missed with probability ``miss_prob``, dropped beyond ``range_m``, and otherwise
seen with Gaussian position noise (``pos_sigma`` per axis) and speed noise (``vel_sigma``).
The policy's highway-env Kinematics observation is recomputed from the ghosts (highway-env's own
``observe`` with the road's object query answered by ghosts), and :func:`perceived_scene` gives
the shield the same ghosts, so both see the same degraded world. The ego's own state is exact.

Per tick. The policy's observation is drawn once per env step (it decides once per step). The
shield works at the control rate: within a step, in every simulation frame, :func:`perceived_scene`
draws the frame's own ghosts from the ground truth of that frame (same visibility level, an
independent noise stream seeded from the same seed, so the policy's draws are the same whether
or not a shield reads frames). At a step boundary the shield sees the policy's own ghosts.

Levels (Bench2Drive's visibility classes as perception degradation; documented choices):

============  ========  ===========  ===========  =========
level         range     position σ   speed σ      missed
============  ========  ===========  ===========  =========
good          200 m     0            0            0
moderate      100 m     0.3 m        0.3 m/s      2 %
poor          60 m      0.8 m        0.8 m/s      8 %
very_poor     35 m      1.5 m        1.5 m/s      15 %
============  ========  ===========  ===========  =========
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from shield.cri.checks import finite_number
from shield.cri.scene import Scene


@dataclass(frozen=True)
class Visibility:
    """One visibility level.

    Attributes:
        name: Level name.
        range_m: Perception range [m].
        pos_sigma: Position noise standard deviation per axis [m].
        vel_sigma: Speed noise standard deviation [m/s].
        miss_prob: Probability that an object in range is missed in a step, in [0, 1].
    """

    name: str
    range_m: float
    pos_sigma: float
    vel_sigma: float
    miss_prob: float

    def __post_init__(self) -> None:
        finite_number("Visibility.range_m", self.range_m, low=0.0, low_open=True)
        finite_number("Visibility.pos_sigma", self.pos_sigma, low=0.0)
        finite_number("Visibility.vel_sigma", self.vel_sigma, low=0.0)
        finite_number("Visibility.miss_prob", self.miss_prob, low=0.0, high=1.0)


VISIBILITY = {
    "good": Visibility("good", 200.0, 0.0, 0.0, 0.0),
    "moderate": Visibility("moderate", 100.0, 0.3, 0.3, 0.02),
    "poor": Visibility("poor", 60.0, 0.8, 0.8, 0.08),
    "very_poor": Visibility("very_poor", 35.0, 1.5, 1.5, 0.15),
}


def visibility_of(visibility: Visibility | str, seed: Any, who: str) -> Visibility:
    """A perception wrapper's level (a :class:`Visibility` or a level name), its seed checked.

    Raises:
        ValueError: An unknown level name.
        TypeError: A seed that is not an int.
    """
    if isinstance(visibility, str):
        if visibility not in VISIBILITY:
            raise ValueError(f"unknown visibility {visibility!r}; known: {sorted(VISIBILITY)}")
        visibility = VISIBILITY[visibility]
    if not isinstance(visibility, Visibility):
        raise TypeError(f"{who}.visibility must be a Visibility or a level name, got {visibility!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise TypeError(f"{who}.seed must be an int, got {seed!r}")
    return visibility


class PerceptionWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """A wrapper that perceives after every ``reset`` and ``step`` and rebuilds the observation.

    Subclasses draw what is perceived (``_perceive``), rebuild the policy's observation from it
    (``_observe``) and may restart their noise on a seeded ``reset`` (``_reseed``).
    """

    def _perceive(self) -> None:
        raise NotImplementedError

    def _observe(self, obs: Any) -> Any:
        raise NotImplementedError

    def _reseed(self, seed: int) -> None:
        """A ``reset(seed=...)``: by default the noise goes on (its seed was the constructor's)."""

    def reset(self, **kwargs):
        """Reset and perceive."""
        obs, info = self.env.reset(**kwargs)
        if kwargs.get("seed") is not None:
            self._reseed(int(kwargs["seed"]))
        self._perceive()
        return self._observe(obs), info

    def step(self, action):
        """Step and perceive."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._perceive()
        return self._observe(obs), reward, terminated, truncated, info


class DegradedPerception(PerceptionWrapper):
    """Degrade what the policy and the shield perceive (highway-env Kinematics observations).

    Args:
        env: A highway-env env.
        visibility: A :class:`Visibility` or a level name.
        seed: Seed of the perception noise (independent of the env's own randomness).
    """

    def __init__(self, env: gym.Env, visibility: Visibility | str, seed: int = 0) -> None:
        visibility = visibility_of(visibility, seed, "DegradedPerception")
        gym.utils.RecordConstructorArgs.__init__(self, visibility=visibility, seed=seed)
        super().__init__(env)
        self.visibility = visibility
        self.rng = np.random.default_rng(seed)
        self.frame_rng = np.random.default_rng([seed, 1])
        self.ghosts: list[Any] = []
        self._ghost_frame: Any = None

    def _frame(self) -> Any:
        return getattr(self.env.unwrapped, "steps", None)

    def _perceive(self) -> None:
        self.ghosts = self._draw(self.rng)
        self._ghost_frame = self._frame()

    def tick_ghosts(self) -> list[Any]:
        """The ghosts of the current simulation frame (drawn anew in each new frame)."""
        frame = self._frame()
        if frame is not None and frame != self._ghost_frame:
            self.ghosts = self._draw(self.frame_rng)
            self._ghost_frame = frame
        return self.ghosts

    def _draw(self, rng: np.random.Generator) -> list[Any]:
        u: Any = self.env.unwrapped  # highway-env (untyped): its vehicle and road
        ego = u.vehicle
        v = self.visibility
        ghosts = []
        for o in list(u.road.vehicles) + list(u.road.objects):
            if o is ego:
                continue
            dist = float(np.linalg.norm(np.asarray(o.position) - ego.position))
            missed = rng.random() < v.miss_prob
            noise = rng.normal(size=3)
            if missed or dist > v.range_m:
                continue
            if v.pos_sigma == 0 and v.vel_sigma == 0:
                ghosts.append(o)
                continue
            g = copy.copy(o)
            g.position = np.asarray(o.position, dtype=float) + v.pos_sigma * noise[:2]
            g.speed = float(o.speed) + v.vel_sigma * noise[2]
            g._real = o
            ghosts.append(g)
        return ghosts

    def _observe(self, obs):
        u: Any = self.env.unwrapped  # highway-env (untyped): its road and observation type
        road = u.road
        obs_type = getattr(u, "observation_type", None)
        if obs_type is None or not hasattr(obs_type, "vehicles_count"):
            return obs  # only Kinematics observations are degraded
        ghosts = self.ghosts
        real_of = {id(getattr(g, "_real", g)): g for g in ghosts}
        original = road.close_objects_to

        def perceived_close_objects_to(
            vehicle, distance, count=None, see_behind=True, sort=True, vehicles_only=False
        ):
            found = original(vehicle, distance, None, see_behind, sort, vehicles_only)
            seen = [real_of[id(o)] for o in found if id(o) in real_of]
            return seen[:count] if count else seen

        road.close_objects_to = perceived_close_objects_to
        try:
            return obs_type.observe()
        finally:
            del road.close_objects_to  # back to the class method


def find_perception(env: Any) -> DegradedPerception | None:
    """The :class:`DegradedPerception` wrapper in ``env``'s chain, if any."""
    from shield.wrappers.chain import find_wrapper

    return find_wrapper(env, DegradedPerception)


def perceived_scene(env: Any) -> Scene:
    """Scene provider: the highway-env scene as perceived through :class:`DegradedPerception`.

    The scene declares the level's range as its ``sight``. Falls back to ground truth
    (:func:`envs.highway.provider.highway_scene`) when the env has no perception wrapper.
    """
    from envs.highway.provider import highway_scene

    p = find_perception(env)
    if p is None:
        return highway_scene(env)
    return highway_scene(env, objects=p.tick_ghosts(), sight=p.visibility.range_m)
