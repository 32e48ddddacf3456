"""The study's SUMO suite (``cri-shield evaluate --suite sumo``): scenarios, policies, one episode.

A SUMO scenario is an :class:`envs.suite.Scenario` whose family is ``sumo_<family>`` (the
families of :class:`envs.sumo.routes.SumoFamily`: motorway, merge, junction, roundabout, grid) at
visibility ``good`` (ground truth) unless other levels are asked for (``--levels``: perception
degradation, :mod:`envs.sumo.perception`); its id is ``sumo_<family>/<level>/<seed>`` and its
seed ``base + 1000 * family index + 100 * level index + i`` (the calibration
split adds :data:`envs.suite.CALIBRATION_OFFSET`), so a scenario's seed depends on its family,
level and index only. The plain policy of ``sumo_<family>`` is ``models/ppo_sumo_<family>``
(``cri-shield train configs/train_sumo_<family>.yaml``). Everything else is the study's own:
the plan, the work units, the backends, the rows, the run folder's settings and the report
(:mod:`agents.study.evaluate`); only the episode differs (:func:`run_sumo_episode`).

Not every condition means something on SUMO: ``authority`` extends highway-env's speed grid,
and the ``trained_*`` policies were trained on highway-env's highway family; the conditions
that run on SUMO are :data:`SUMO_CONDITIONS`.
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from agents.study.conditions import CONDITIONS, Condition
from agents.study.episode import condition_config, drive, episode_row, episode_trace
from agents.study.rows import EpisodeRow, EpisodeTrace
from envs.sumo.routes import SumoFamily

if TYPE_CHECKING:
    from envs.suite import Scenario
    from shield.wrappers.config import ShieldConfig

#: The prefix of the SUMO families' names in the rows.
PREFIX = "sumo_"
#: The SUMO families, in the order that gives their seeds (``envs.sumo.routes.SumoFamily``'s).
FAMILIES = tuple(f.value for f in SumoFamily)
#: The visibility level of the SUMO study unless others are asked for (ground truth).
LEVEL = "good"
#: Scenarios per family of the full SUMO study (5 x 34 = 170 scenarios).
SEEDS_FULL = 34
#: The conditions run when none are given.
DEFAULT_CONDITIONS = ("baseline", "cri_paper", "floor", "rule")
#: The conditions that mean something on SUMO (all but the highway-env-only ones).
SUMO_CONDITIONS = tuple(c.name for c in CONDITIONS.values() if c.families is None and not c.extended_speeds)
#: Seconds an episode may run past its family's length before it is an error (in steps: / dt).
_SLACK_S = 1.0


def is_sumo(family: str) -> bool:
    """Whether ``family`` (a row's family name) is a SUMO family."""
    return family.startswith(PREFIX)


def sumo_policy(family: str) -> str:
    """The plain policy's model name of a SUMO family (``sumo_merge`` -> ``ppo_sumo_merge``).

    Raises:
        ValueError: ``family`` is not a SUMO family.
    """
    if not is_sumo(family) or family[len(PREFIX) :] not in FAMILIES:
        known = ", ".join(PREFIX + f for f in FAMILIES)
        raise ValueError(f"unknown family {family!r}; known: {known}")
    return f"ppo_{family}"


def family_names(given: Sequence[str] | None) -> list[str]:
    """The SUMO families asked for (``motorway`` or ``sumo_motorway``) as row names; None: all.

    Raises:
        ValueError: An unknown family, naming it and the known ones.
    """
    out = []
    for f in given or FAMILIES:
        name = f[len(PREFIX) :] if f.startswith(PREFIX) else f
        if name not in FAMILIES:
            raise ValueError(f"--families: unknown SUMO family {f!r}; known: {', '.join(FAMILIES)}")
        out.append(PREFIX + name)
    return list(dict.fromkeys(out))


def build_sumo_suite(
    base_seed: int,
    seeds_per_family: int,
    families: Sequence[str] | None = None,
    split: str = "evaluation",
    levels: Sequence[str] = (LEVEL,),
) -> list[Scenario]:
    """The SUMO scenarios: ``seeds_per_family`` of each family (row names, default all) and level.

    A scenario's seed is ``base + 1000 * family index + 100 * level index + i`` (the levels of
    :data:`envs.suite.LEVELS`; ``good`` is 0, so the ground-truth scenarios keep their seeds).

    Raises:
        ValueError: An unknown family, level or split, or fewer than one seed.
    """
    from envs.suite import CALIBRATION_OFFSET, LEVELS, Scenario, scenario_seed

    if split not in ("evaluation", "calibration"):
        raise ValueError(f"--split: must be evaluation or calibration, got {split!r}")
    if seeds_per_family < 1:
        raise ValueError(f"--seeds-per-cell: must be >= 1, got {seeds_per_family}")
    for v in levels:
        if v not in LEVELS:
            raise ValueError(f"--levels: unknown visibility {v!r}; known: {', '.join(LEVELS)}")
    if seeds_per_family > 100 and len(levels) > 1:
        raise ValueError(f"--seeds-per-cell: at most 100 with several levels, got {seeds_per_family}")
    offset = base_seed + (CALIBRATION_OFFSET if split == "calibration" else 0)
    return [
        Scenario(f, v, scenario_seed(offset, FAMILIES.index(f[len(PREFIX) :]), LEVELS.index(v), i))
        for f in family_names(families)
        for v in dict.fromkeys(levels)
        for i in range(seeds_per_family)
    ]


def check_sumo(scenarios: Sequence[Scenario], conditions: Sequence[str]) -> None:
    """With SUMO scenarios: libsumo is installed and every condition runs on SUMO.

    Raises:
        ValueError: One line naming what to install, or the condition that does not run on SUMO.
    """
    if not any(is_sumo(s.family) for s in scenarios):
        return
    if importlib.util.find_spec("libsumo") is None:
        from envs.sumo.network import INSTALL_HINT

        raise ValueError(f"--suite sumo: libsumo is not installed; {INSTALL_HINT}")
    for c in conditions:
        if c not in SUMO_CONDITIONS:
            raise ValueError(
                f"--conditions: {c} does not run on SUMO (highway-env only); "
                f"on SUMO: {', '.join(SUMO_CONDITIONS)}"
            )


def _make_sumo_env(scn: Scenario, cond: Condition, cfg: ShieldConfig) -> Any:
    """The condition's stack on the scenario's SUMO family, the ego recorded every step."""
    from envs.factory import StackSpec, make_env
    from envs.sumo import ENV_IDS
    from envs.sumo.perception import SumoPerception
    from envs.sumo.record import SumoRecorder

    stack = StackSpec(shield=cond.shield, observation=cond.observation)
    env_id = ENV_IDS[SumoFamily(scn.family[len(PREFIX) :])]
    wrappers: list[Any] = [SumoRecorder]
    if scn.visibility != LEVEL:  # ground truth stays SUMO's own observation and scene
        wrappers.append(lambda e: SumoPerception(e, scn.visibility, seed=scn.seed))
    return make_env(env_id, stack, config=cfg, env_config={"discrete": True}, wrappers=wrappers)


def run_sumo_episode(
    scn: Scenario, cond: Condition, policy: Any, shield_cfg: ShieldConfig, trace: bool = False
) -> tuple[EpisodeRow, EpisodeTrace | None]:
    """Run one (scenario, condition) episode of a SUMO family (see :func:`agents.study.episode.run_episode`).

    The policy acts once per SUMO step (the control tick), on the discrete meta-actions; the
    passive paper CRI is assessed before every step on the SUMO scene as perceived (ground
    truth at ``good``; else :class:`~envs.sumo.perception.SumoPerception` at the scenario's
    level, seeded by its seed, for the policy and the shield alike). A
    collision is SUMO's (``info["crashed"]``, always with a vehicle), the route completion the
    env's (``info["completion"]``). The env is closed however the episode ends (libsumo holds
    one simulation per process).
    """
    from agents.study.metrics import episode_metrics
    from envs.sumo import sumo_scene
    from envs.sumo.record import SumoRecorder
    from shield.wrappers.chain import find_wrapper
    from shield.wrappers.episode import EpisodeStats

    cfg = condition_config(shield_cfg, cond)
    t0 = time.time()
    env = _make_sumo_env(scn, cond, cfg)
    try:
        recorder = find_wrapper(env, SumoRecorder)
        if recorder is None:  # _make_sumo_env puts it there
            raise RuntimeError("the SUMO stack has no SumoRecorder")
        obs, _ = env.reset(seed=scn.seed)
        stats = EpisodeStats()
        u = env.unwrapped
        max_steps = int(round((u.duration + _SLACK_S) / u.dt))
        d = drive(env, obs, policy, cfg, stats, scene=sumo_scene, max_steps=max_steps)
        crashed = int(bool(d.info["crashed"]))
        m = episode_metrics(
            speeds=recorder.speeds,
            positions=recorder.positions,
            dt=recorder.dt,
            vehicle_collisions=crashed,
            static_collisions=0,
            completion=float(d.info["completion"]),
            truncated=d.truncated,
        )
        row = episode_row(scn, cond, d, (crashed, 0), m, stats, t0)
        tr = episode_trace(scn, cond, recorder.dt, recorder, d, bool(crashed)) if trace else None
    finally:
        env.close()
    return row, tr
