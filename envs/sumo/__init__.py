"""SUMO traffic for the shield (groundwork of issue 16): a libsumo gymnasium env, its provider.

What exists:

* :class:`~envs.sumo.env.SumoMotorwayEnv` (also ``gymnasium.make("SumoMotorway-v0")``): the ego
  on a straight one-way motorway (3 lanes, 2 km, 33.33 m/s) generated once with ``netconvert``
  into ``~/.cache/cri-shield/sumo/`` (``CRI_SHIELD_SUMO_CACHE`` overrides). Each ``reset(seed)``
  writes a route file drawn from the seed with numpy's Generator
  (:func:`~envs.sumo.routes.write_routes`: vehicles around the ego, an inflow at the start, a
  share of impatient drivers with large ``sigma``, short ``tau`` and assertive LC2013
  parameters) and starts SUMO with ``--seed`` from it: same seed, same episode. The ego has
  SUMO's safety checks off (speed mode 0, lane-change mode 0); each step sets its speed from the
  action's acceleration (Box [-1, 1] -> [-6, 3] m/s^2, linear on each side of 0; or the
  discrete meta-actions LANE_LEFT, IDLE, LANE_RIGHT, FASTER +2, SLOWER -4 m/s^2, in
  highway-env's order) and advances SUMO one step of 0.1 s. Observation: highway-env's
  Kinematics shape (``vehicles_count`` x presence, x, y, vx, vy; the ego's row first, the
  nearest vehicles relative to it, normalised to [-1, 1]). Reward: progress (distance over
  speed limit x dt, in [0, 1]), ``collision_reward`` on a collision. Terminated on SUMO's
  collision detection (``simulation.getCollidingVehiclesIDList``, ``--collision.action warn``,
  junctions checked) or 20 m before the road's end; truncated after ``duration`` seconds.
* :func:`~envs.sumo.provider.sumo_scene` (``env -> shield.Scene``: centres from SUMO's
  front-bumper positions minus half the length along the heading, headings from SUMO's degrees
  clockwise from north, x east / y north so a positive lateral offset is left, SUMO ids as
  object ids, SUMO's time) and :func:`~envs.sumo.provider.sumo_actions` (the
  ``GenericActions`` adapter for the env's actions)::

      from envs.sumo import SumoMotorwayEnv, sumo_actions, sumo_scene
      from shield.wrappers import CRIShield

      base = SumoMotorwayEnv(discrete=True)
      env = CRIShield(base, scene_provider=sumo_scene, action_adapter=sumo_actions(base))

Install: ``pip install -e '.[sumo]'`` (``eclipse-sumo`` for the binaries, ``libsumo`` to run
SUMO in-process; PyPI wheels, offline afterwards). Tests: ``pytest tests/test_sumo.py`` (they
skip with one line when libsumo is missing).

libsumo runs ONE simulation per process: a second env's ``reset`` while another is open raises
a ``RuntimeError`` saying so; vectorise with subprocesses (``AsyncVectorEnv``,
``SubprocVecEnv``). Importing libsumo sets ``SUMO_HOME`` to the ``sumo-data`` package, which
has no binaries: :func:`~envs.sumo.network.sumo_binary` looks in the ``eclipse-sumo`` package too.

Left of issue 16: continuous steering / lateral motion; ``render_mode="rgb_array"``; the other
families (on-ramp, unsignalised junction, roundabout, urban grid) and junction-model
impatience; the map (lanes and successors) for the prediction issue; the study on SUMO (PPO
policies, the four conditions on >= 100 seeded scenarios, ``results/sumo``, a README section,
``evaluate --suite sumo``); the benchmark of the shield's cost per SUMO
step; the test that SUMO's collision counts and ours agree on every episode; the docs page.
"""

import gymnasium as gym

from envs.sumo.env import SumoConfig, SumoEnv, SumoMotorwayEnv
from envs.sumo.provider import sumo_actions, sumo_scene, vehicle_state
from envs.sumo.routes import SumoFamily, Traffic

__all__ = [
    "SumoConfig",
    "SumoEnv",
    "SumoFamily",
    "SumoMotorwayEnv",
    "Traffic",
    "sumo_actions",
    "sumo_scene",
    "vehicle_state",
]

#: The gymnasium ids of the families.
ENV_IDS = {
    SumoFamily.MOTORWAY: "SumoMotorway-v0",
    SumoFamily.MERGE: "SumoMerge-v0",
    SumoFamily.JUNCTION: "SumoJunction-v0",
}
for _family, _id in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(_id, entry_point="envs.sumo.env:SumoEnv", kwargs={"family": _family.value})
