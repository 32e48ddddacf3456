"""``cri-shield evaluate``: policies x conditions x the scenario suite -> one CSV row per episode.

Conditions (the same seeded scenarios for all; paired comparisons are by scenario):

==================  ============================================================================
baseline            the plain PPO policy of the family, unshielded (the Transfuser++ stand-in)
cri_paper           the same policy with the CRI shield at test time, paper-exact CRI
cri_extent          the same, with the project's extent-aware TTC variant of the CRI
cri_conflict        the same, with the project's conflict-aware (time to first contact) variant
rule                the same policy with the rule-based shield (RSS / TTC brake, safe-gap lane
                    changes; ``shield.rules``), through the same adapters at the same rate
floor               the same policy with the kinematic floor alone (``shield.decide.FloorDecider``:
                    in-path braking, crossing yield/clear, fixed comfort; no CRI modes)
authority           the same policy with the shield's extra braking authority and no CRI
                    decision: the ego's speed grid extended down to 0 m/s (ablation)
trained_obs         PPO trained with CRIObservation (highway family only)
trained_reward      PPO trained with CRIReward (highway family only)
trained_shield      PPO trained with the CRI shield in the loop, evaluated shielded (highway)
==================  ============================================================================

Rows are appended to ``RUN_DIR/parts/<family>_<visibility>.csv`` as each episode finishes
(flushed and synced), so an interrupted run resumes where it stopped and loses no finished
episode; a failing episode is recorded with ``status = error``, the run goes on, and a resumed
run retries it. A run folder resumes only with the same settings (``RUN_DIR/settings.json``,
see :mod:`agents.runs`); every input is validated before anything is written. Each
(family, visibility) cell runs in a fresh worker process (intersection-v0 changes IDMVehicle
class attributes for the whole process). At the end the parts are merged into
``RUN_DIR/episodes.csv``.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from .fsutil import atomic_write_text
from .runs import (
    RunSettings,
    check_folder,
    config_hash,
    model_hash,
    move_aside,
    scenarios_hash,
    write_settings,
)

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MODELS = ROOT / "models"


@dataclass(frozen=True)
class Condition:
    """One evaluated condition.

    Attributes:
        name: Condition name.
        policy: ``"plain"`` (the family's plain policy) or a model directory name.
        shield: None, ``"cri"``, ``"rule"`` or ``"floor"`` (the kinematic floor alone).
        ttc_mode: CRI TTC variant for the shield.
        extended_speeds: Braking authority without CRI (the ablation).
        observation: Append the CRI features to the policy's observation.
        families: Families it applies to (None: all).
    """

    name: str
    policy: str = "plain"
    shield: str | None = None
    ttc_mode: str = "paper"
    extended_speeds: bool = False
    observation: bool = False
    families: tuple[str, ...] | None = None


CONDITIONS = {
    c.name: c
    for c in (
        Condition("baseline"),
        Condition("cri_paper", shield="cri", ttc_mode="paper"),
        Condition("cri_extent", shield="cri", ttc_mode="extent"),
        Condition("cri_conflict", shield="cri", ttc_mode="conflict"),
        Condition("rule", shield="rule"),
        Condition("floor", shield="floor"),
        Condition("authority", extended_speeds=True),
        Condition("trained_obs", policy="ppo_observation_highway", observation=True,
                  families=("highway",)),
        Condition("trained_reward", policy="ppo_reward_highway", families=("highway",)),
        Condition("trained_shield", policy="ppo_shield_highway", shield="cri",
                  families=("highway",)),
    )
}  # fmt: skip
TRACE_CONDITIONS = ("baseline", "cri_paper", "cri_extent", "cri_conflict")

COLUMNS = [
    "scenario_id", "family", "visibility", "seed", "condition", "status", "error", "steps",
    "collisions", "collision", "vehicle_collisions", "static_collisions", "cpr", "cpk",
    "distance_m", "completion", "sp", "cs", "rt", "maj", "saj", "mj", "mean_speed", "duration_s",
    "cri_mean", "cri_max", "intervention_rate", "mode_share_aggressive", "mode_share_neutral",
    "mode_share_conservative", "wall_s",
]  # fmt: skip


def _policy_dir(models: Path, family: str, cond: Condition) -> Path:
    from envs.suite import FAMILIES

    name = FAMILIES[family].policy if cond.policy == "plain" else cond.policy
    return models / name


def _completion(env, family, start_x: float, dist: float, terminated: bool, crashed: bool) -> float:
    u = env.unwrapped
    if family.end_x is not None:
        x = float(u.vehicle.position[0])
        if terminated and not crashed and x >= family.end_x:
            return 1.0
        return float(min(max((x - start_x) / (family.end_x - start_x), 0.0), 1.0))
    if hasattr(u, "has_arrived"):
        try:
            if u.has_arrived(u.vehicle):
                return 1.0
        except Exception:  # noqa: BLE001 - arrival is a bonus; distance still counts
            pass
        return float(min(dist / family.route_m, 0.99))
    return float(min(dist / family.route_m, 1.0))


def _collision_kind(env) -> tuple[int, int]:
    """(vehicle collisions, static collisions) of the ego in this episode (0 or 1 each)."""
    u = env.unwrapped
    ego = u.vehicle
    if not ego.crashed:
        return 0, 0
    from highway_env.vehicle.kinematics import Vehicle

    partners = [o for o in list(u.road.vehicles) + list(u.road.objects) if o is not ego and o.crashed]
    if not partners:
        return 1, 0
    near = min(partners, key=lambda o: float(((o.position - ego.position) ** 2).sum()))
    return (1, 0) if isinstance(near, Vehicle) else (0, 1)


def run_episode(scn, cond: Condition, policy, shield_cfg, trace: bool = False) -> tuple[dict, dict | None]:
    """Run one (scenario, condition) episode; returns its row and, if asked, its trace."""
    import numpy as np

    from agents.metrics import episode_metrics, path_length
    from envs.factory import SimRecorder, StackSpec, make_env
    from envs.perception import DegradedPerception, perceived_scene
    from envs.suite import FAMILIES
    from shield import assess
    from shield.chain import find_wrapper
    from shield.config import ShieldConfig
    from shield.episode import EpisodeStats

    fam = FAMILIES[scn.family]
    cfg = ShieldConfig(cri=shield_cfg.cri.replace(ttc_mode=cond.ttc_mode), shield=shield_cfg.shield,
                       reward=shield_cfg.reward)  # fmt: skip
    t0 = time.time()
    env = make_env(
        fam.env_id,
        StackSpec.from_condition(cond),
        config=cfg,
        env_config=fam.env_config or None,
        max_episode_steps=fam.max_episode_steps,
        scene_provider=perceived_scene,
        wrappers=[lambda e: DegradedPerception(e, scn.visibility, seed=scn.seed)],
    )
    recorder = find_wrapper(env, SimRecorder)
    obs, _ = env.reset(seed=scn.seed)
    start_x = float(env.unwrapped.vehicle.position[0])
    passive_params = cfg.cri.replace(ttc_mode="paper")
    stats, cris, mode_trace, steps = EpisodeStats(), [], [], 0
    terminated = truncated = False
    while not (terminated or truncated):
        cris.append(float(assess(perceived_scene(env), passive_params).cri))
        action, _ = policy.predict(np.asarray(obs), deterministic=True)
        action = (
            int(np.asarray(action).reshape(-1)[0]) if np.asarray(action).size == 1 else np.asarray(action)
        )
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        stats.add(cris[-1], info.get("shield_intervened"), info.get("cri_mode"))
        if "cri_mode" in info:
            mode_trace.append(info["cri_mode"])
        if steps > 500:
            raise RuntimeError("episode did not end within 500 steps")
    veh, static = _collision_kind(env)
    dist = path_length(recorder.positions)
    completion = _completion(env, fam, start_x, dist, terminated, bool(veh or static))
    m = episode_metrics(speeds=recorder.speeds, positions=recorder.positions, dt=recorder.dt,
                        vehicle_collisions=veh, static_collisions=static, completion=completion,
                        truncated=truncated)  # fmt: skip
    summary = stats.summary()
    row = {
        "scenario_id": scn.id, "family": scn.family, "visibility": scn.visibility, "seed": scn.seed,
        "condition": cond.name, "status": "ok", "error": "", "steps": steps,
        "vehicle_collisions": veh, "static_collisions": static, **m,
        **{k: summary.get(k, 0.0) for k in ("cri_mean", "cri_max", "intervention_rate",
           "mode_share_aggressive", "mode_share_neutral", "mode_share_conservative")},
        "wall_s": round(time.time() - t0, 3),
    }  # fmt: skip
    tr = None
    if trace:
        tr = {
            "scenario_id": scn.id, "condition": cond.name, "dt": recorder.dt,
            "policy_dt": 1.0 / float(env.unwrapped.config.get("policy_frequency", 1)),
            "speeds": [round(v, 3) for v in recorder.speeds], "cri": [round(c, 5) for c in cris],
            "modes": mode_trace, "collision": bool(veh or static),
        }  # fmt: skip
    env.close()
    return row, tr


def _append_row(path: Path, row: dict) -> None:
    new = not path.exists()
    with open(path, "a", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)
        f.flush()
        os.fsync(f.fileno())


def _append_json_line(path: Path, data: dict) -> None:
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(data) + "\n")
        f.flush()
        os.fsync(f.fileno())


def _worker(task: dict) -> int:
    """Run one (family, visibility) cell: every pending (scenario, condition) of it."""
    import warnings

    warnings.filterwarnings("ignore")
    import torch

    torch.set_num_threads(1)
    from agents.train import load_policy
    from envs.suite import Scenario
    from shield.config import load_shield_config

    run_dir = Path(task["run_dir"])
    part = run_dir / "parts" / f"{task['family']}_{task['visibility']}.csv"
    traces = run_dir / "traces" / f"{task['family']}_{task['visibility']}.jsonl"
    # the parsed config the run's settings were hashed from (a path: loaded here)
    shield_cfg = task["shield_config"]
    if isinstance(shield_cfg, str | Path):
        shield_cfg = load_shield_config(shield_cfg)
    policies: dict[str, Any] = {}
    n = 0
    for scn_d, cond_name in task["jobs"]:
        scn = Scenario(**scn_d)
        cond = CONDITIONS[cond_name]
        try:
            pdir = _policy_dir(Path(task["models"]), scn.family, cond)
            if str(pdir) not in policies:
                policies[str(pdir)] = load_policy(pdir)
            row, tr = run_episode(scn, cond, policies[str(pdir)], shield_cfg,
                                  trace=cond.name in TRACE_CONDITIONS)  # fmt: skip
            if tr is not None:
                _append_json_line(traces, tr)
        except Exception as exc:  # noqa: BLE001 - recorded, the run goes on
            row = {"scenario_id": scn.id, "family": scn.family, "visibility": scn.visibility,
                   "seed": scn.seed, "condition": cond.name, "status": "error",
                   "error": f"{type(exc).__name__}: {exc}"[:300]}  # fmt: skip
            traceback.print_exc(file=sys.stderr)
        _append_row(part, row)
        n += 1
    return n


def read_rows(run_dir: str | Path) -> list[dict]:
    """All rows written so far (parts, or the merged episodes.csv)."""
    run = Path(run_dir)
    files = sorted((run / "parts").glob("*.csv")) if (run / "parts").exists() else []
    if not files and (run / "episodes.csv").exists():
        files = [run / "episodes.csv"]
    rows = []
    for f in files:
        with open(f, newline="", encoding="utf-8") as fh:
            rows.extend(csv.DictReader(fh))
    return rows


def latest_rows(rows: list[dict]) -> dict[tuple[str, str], dict]:
    """The latest row of each (condition, scenario_id): a retried error's new row supersedes it."""
    latest: dict[tuple[str, str], dict] = {}
    for r in rows:  # rows of one key live in one part file, in the order they were written
        latest[(r["condition"], r["scenario_id"])] = r
    return latest


@dataclass(frozen=True)
class RunPlan:
    """A validated evaluation run, ready to start (see :func:`plan_run`).

    Attributes:
        run: The run folder.
        settings: Its settings fingerprint (``settings.json``).
        action: ``"fresh"``, ``"resume"`` or ``"replace"`` (``--new``: move the old folder aside).
        tasks: One worker task per (family, visibility) cell with episodes to run.
        done: Episodes already finished (status ok).
        retry: Episodes that errored before and run again.
        pending: Episodes to run in all (``retry`` included).
    """

    run: Path
    settings: RunSettings
    action: str
    tasks: tuple[dict, ...]
    done: int
    retry: int
    pending: int

    def describe(self) -> str:
        """One line on what the run will do."""
        if self.action == "resume":
            return (f"# resuming {self.run}: {self.done} episodes done, retrying {self.retry} that "
                    f"failed, {self.pending} to run")  # fmt: skip
        if self.action == "replace":
            return f"# --new: the old {self.run} is moved aside; {self.pending} episodes to run"
        return f"# {self.pending} episodes to run"


def _check_conditions(conditions: list[str]) -> None:
    if not conditions:
        raise ValueError(f"no condition given; known: {', '.join(CONDITIONS)}")
    for c in conditions:
        if c not in CONDITIONS:
            raise ValueError(f"unknown condition {c!r}; known: {', '.join(CONDITIONS)}")


def _used_models(models: Path, scenarios: list, conditions: list[str]) -> dict[str, str]:
    """Hash of every policy the run needs; a missing one is a ValueError naming it."""
    out: dict[str, str] = {}
    for fam in dict.fromkeys(s.family for s in scenarios):  # in the suite's order
        for c in conditions:
            cond = CONDITIONS[c]
            if cond.families is not None and fam not in cond.families:
                continue
            pdir = _policy_dir(models, fam, cond)
            if pdir.name in out:
                continue
            if not (pdir / "policy.pth").is_file():
                raise ValueError(f"models folder {models}: no policy weights {pdir.name}/policy.pth "
                                 f"(condition {c}, family {fam})")  # fmt: skip
            out[pdir.name] = model_hash(pdir)
    return out


def plan_run(
    run_dir: str | Path,
    scenarios: list,
    conditions: list[str],
    *,
    models: str | Path | None = None,
    shield_config: str | Path | None = None,
    suite: dict[str, Any] | None = None,
    new: bool = False,
) -> RunPlan:
    """Validate every input and the run folder, and list what is to run; writes nothing.

    Raises:
        ValueError: An unknown condition, a shield config that does not load (ConfigError), a
            missing policy, no scenario, or a folder holding rows made with other settings
            (:class:`~agents.runs.SettingsMismatch`), each with one line naming it.
    """
    from shield.config import load_shield_config

    _check_conditions(conditions)
    if not scenarios:
        raise ValueError("no scenario to run")
    models = Path(models) if models else DEFAULT_MODELS
    shield_config = Path(shield_config) if shield_config else ROOT / "configs" / "shield.yaml"
    cfg = load_shield_config(shield_config)
    if not models.is_dir():
        raise ValueError(f"models folder {models}: no such directory")
    settings = RunSettings(
        scenarios=scenarios_hash(scenarios), n_scenarios=len(scenarios),
        conditions=tuple(sorted(set(conditions))), shield_config=config_hash(cfg),
        models=_used_models(models, scenarios, conditions), suite=suite,
        condition_defs={c: config_hash(CONDITIONS[c]) for c in sorted(set(conditions))},
        info={"shield_config_path": str(shield_config), "models_dir": str(models)},
    )  # fmt: skip
    run = Path(run_dir)
    action = check_folder(run, settings, new=new)
    latest = latest_rows(read_rows(run)) if action == "resume" else {}
    cells: dict[tuple[str, str], list] = {}
    done = retry = 0
    for scn in scenarios:
        for c in conditions:
            cond = CONDITIONS[c]
            if cond.families is not None and scn.family not in cond.families:
                continue
            prev = latest.get((c, scn.id))
            if prev is not None and prev.get("status") == "ok":
                done += 1
                continue
            retry += prev is not None
            cells.setdefault((scn.family, scn.visibility), []).append(
                ({"family": scn.family, "visibility": scn.visibility, "seed": scn.seed}, c)
            )
    tasks = tuple(
        {"family": f, "visibility": v, "jobs": jobs_, "run_dir": str(run), "models": str(models),
         "shield_config": cfg}
        for (f, v), jobs_ in sorted(cells.items())
    )  # fmt: skip
    pending = sum(len(t["jobs"]) for t in tasks)
    return RunPlan(run, settings, action, tasks, done, retry, pending)


def _run_cell(task: dict, worker: Any = None) -> Any:
    """Run ``worker(task)`` (default :func:`_worker`) in a fresh spawned process of its own.

    A one-worker pool per cell gives each cell a new process on every supported Python
    (``ProcessPoolExecutor(max_tasks_per_child=1)`` would need 3.11); :func:`run_plan` runs
    ``jobs`` of them at a time from threads. A crashed process raises ``BrokenProcessPool``.
    """
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as ex:
        return ex.submit(worker or _worker, task).result()


def run_plan(plan: RunPlan, *, jobs: int = 2, progress: bool = True, argv: list[str] | None = None) -> Path:
    """Start a planned run: claim the folder, record it, run every pending episode, merge.

    Each (family, visibility) cell runs in its own fresh process (highway-env's intersection
    changes class attributes for the whole process); ``jobs`` cells at a time.
    """
    run = plan.run
    if plan.action == "replace":
        print(f"# moved the old run folder to {move_aside(run)}")
    (run / "parts").mkdir(parents=True, exist_ok=True)
    (run / "traces").mkdir(parents=True, exist_ok=True)
    write_settings(run, plan.settings)
    if argv is not None:
        write_run_info(run, argv, scenarios=plan.settings.n_scenarios,
                       conditions=list(plan.settings.conditions), suite=plan.settings.suite)  # fmt: skip
    if plan.pending:
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=plan.pending, desc="episodes", unit="ep")
        with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
            futures = {pool.submit(_run_cell, t): t for t in plan.tasks}
            for fut in as_completed(futures):
                t = futures[fut]
                try:
                    n = fut.result()
                except Exception as exc:  # noqa: BLE001 - a dead worker: its rows so far are kept
                    print(f"worker {t['family']}/{t['visibility']} failed: {exc}", file=sys.stderr)
                    n = len(t["jobs"])
                if bar is not None:
                    bar.update(n)
        if bar is not None:
            bar.close()
    merge_rows(run)
    return run


def evaluate(
    run_dir: str | Path,
    scenarios: list,
    conditions: list[str],
    *,
    models: str | Path | None = None,
    shield_config: str | Path | None = None,
    jobs: int = 2,
    progress: bool = True,
    suite: dict[str, Any] | None = None,
    new: bool = False,
    argv: list[str] | None = None,
) -> Path:
    """Run every pending (scenario, condition) and merge the rows into ``episodes.csv``.

    :func:`plan_run` (validation, settings check) then :func:`run_plan`; see them.
    """
    plan = plan_run(run_dir, scenarios, conditions, models=models, shield_config=shield_config,
                    suite=suite, new=new)  # fmt: skip
    return run_plan(plan, jobs=jobs, progress=progress, argv=argv)


def merge_rows(run_dir: str | Path) -> Path:
    """Merge the part files into ``episodes.csv`` (atomically), sorted by condition and scenario."""
    run = Path(run_dir)
    latest = latest_rows(read_rows(run))
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore")
    w.writeheader()
    for key in sorted(latest):
        w.writerow(latest[key])
    return atomic_write_text(run / "episodes.csv", buf.getvalue())


def write_run_info(run_dir: str | Path, argv: list[str], **extra: Any) -> None:
    """Record how the run was made (``run.json``); a resumed run's commands are added to it.

    The first command stays ``command`` (it made the rows, and a resumed run has the same
    settings, see :mod:`agents.runs`); each later one is appended to ``resumed``.
    """
    from agents.train import git_commit

    path = Path(run_dir) / "run.json"
    now = {"command": "cri-shield " + " ".join(argv), "git_commit": git_commit(),
           "started": time.strftime("%Y-%m-%d %H:%M:%S")}  # fmt: skip
    info = {**now, **extra, "resumed": []}
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            old = None
        if isinstance(old, dict) and "command" in old:
            info = {**old, "resumed": [*old.get("resumed", []), now]}
    atomic_write_text(path, json.dumps(info, indent=2) + "\n")
