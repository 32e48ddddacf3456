"""SUMO traffic for the shield (issue 16): a libsumo gymnasium env family, its provider and map.

What exists (``docs/sumo.md``):

* :class:`~envs.sumo.env.SumoEnv`, settings in
  :class:`~envs.sumo.env.SumoConfig`, five families (:class:`~envs.sumo.routes.SumoFamily`;
  gym ids :data:`ENV_IDS`): ``motorway`` (3 lanes, 2 km), ``merge`` (a 2-lane mainline with an
  on-ramp whose acceleration lane ends), ``junction`` (an unsignalised four-arm priority
  junction), ``roundabout`` (single-lane, four arms) and ``grid`` (an urban grid of 3 x 3
  unsignalised priority junctions), networks built once with ``netconvert`` into ``~/.cache/cri-shield/sumo/``
  (``CRI_SHIELD_SUMO_CACHE`` overrides). Each ``reset(seed)`` writes a route file drawn from the
  seed (:func:`~envs.sumo.routes.write_routes`: vehicles on each entry edge and inflows, a share
  of impatient drivers: large ``sigma``, short ``tau``, assertive LC2013 parameters,
  ``impatience`` and ``jmIgnoreFoeProb`` at junctions) and starts SUMO with ``--seed`` from it:
  same seed, same episode. The ego has SUMO's safety checks off (speed mode 0, lane-change mode
  0); each step sets its speed from the action's acceleration (Box [-1, 1] -> [-6, 3] m/s^2, or
  the discrete meta-actions in highway-env's order; lane changes only onto lanes that continue
  its route) and advances SUMO one step of 0.1 s (the control tick). Observation: highway-env's
  Kinematics shape in the ego's frame. Reward: progress. Terminated on SUMO's collision detection
  (junction collisions included) or at the route's end; truncated by time.
  ``collision_output=`` has SUMO write its own collision list (the agreement test).
  ``render_mode="rgb_array"``: a top-down view around the ego (:mod:`envs.sumo.render`).
* :func:`~envs.sumo.provider.sumo_scene` (centres from SUMO's front bumpers, headings from its
  degrees clockwise from north, SUMO ids, SUMO's time, ``Scene.lane_map`` from the network with
  the ego's own route lanes: :mod:`envs.sumo.lanes`) and
  :func:`~envs.sumo.provider.sumo_actions` (the ``GenericActions`` adapter); ``make_env`` gives
  the ``Sumo*`` ids these two (:func:`~envs.sumo.provider.sumo_glue`)::

      from envs.sumo import SumoEnv, sumo_actions, sumo_scene
      from shield.wrappers import CRIShield

      base = SumoEnv("merge", discrete=True)
      env = CRIShield(base, scene_provider=sumo_scene, action_adapter=sumo_actions(base))

* :class:`~envs.sumo.record.SumoRecorder` (the ego's speed and position after every step, for
  the study's metrics); ``configs/train_sumo_<family>.yaml`` (plain PPO, ``cri-shield train``);
  ``cri-shield evaluate --suite sumo`` (the study on SUMO scenarios: :mod:`agents.study.sumo`;
  ``scripts/study_sumo.py`` adds a per-family table: ``results/sumo``);
  ``scripts/bench_sumo.py`` (the shield's cost per SUMO step as a ratio).

Install: ``pip install -e '.[sumo]'`` (``eclipse-sumo`` for the binaries, ``libsumo`` to run
SUMO in-process; PyPI wheels, offline afterwards). Tests: ``pytest tests/test_sumo.py`` (they
skip with one line when libsumo is missing).

libsumo runs ONE simulation per process: a second env's ``reset`` while another is open raises
a ``RuntimeError`` saying so; vectorise with subprocesses (``AsyncVectorEnv``,
``SubprocVecEnv``). Importing libsumo sets ``SUMO_HOME`` to the ``sumo-data`` package, which
has no binaries: :func:`~envs.sumo.network.sumo_binary` looks in the ``eclipse-sumo`` package too.

Perception degradation: :class:`~envs.sumo.perception.SumoPerception` (the visibility levels of
:mod:`envs.perception`, for the policy and the shield alike). ``lane_action=True`` adds a
lane-change request to the Box action (its second component, from +-0.5).

Left of issue 16: continuous lateral motion (SUMO's sublane model); the shield's cost per SUMO
step is several SUMO steps (target 10 %, missed: ``results/sumo/bench.md``).
"""

import gymnasium as gym

from envs.sumo.env import SumoConfig, SumoEnv
from envs.sumo.provider import sumo_actions, sumo_scene, vehicle_state
from envs.sumo.routes import SumoFamily, Traffic

__all__ = [
    "SumoConfig",
    "SumoEnv",
    "SumoFamily",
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
    SumoFamily.ROUNDABOUT: "SumoRoundabout-v0",
    SumoFamily.GRID: "SumoGrid-v0",
}
for _family, _id in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(_id, entry_point="envs.sumo.env:SumoEnv", kwargs={"family": _family.value})
