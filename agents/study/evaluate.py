"""``cri-shield evaluate``: policies x conditions x the scenario suite -> one CSV row per episode.

Conditions (the same seeded scenarios for all; paired comparisons are by scenario):

==================  ============================================================================
baseline            the plain PPO policy of the family, unshielded (the Transfuser++ stand-in)
cri_paper           the same policy with the CRI shield at test time, paper-exact CRI
cri_extent          the same, with the project's extent-aware TTC variant of the CRI
cri_conflict        the same, with the project's conflict-aware (time to first contact) variant
rule                the same policy with the rule-based shield (RSS / TTC brake, safe-gap lane
                    changes; ``shield.filter.rule_shield``), through the same adapters at the same rate
floor               the same policy with the kinematic floor alone (``shield.filter.deciders.FloorDecider``:
                    in-path braking, crossing yield/clear, fixed comfort; no CRI modes)
authority           the same policy with the shield's extra braking authority and no CRI
                    decision: the ego's speed grid extended down to 0 m/s (ablation)
trained_obs         PPO trained with CRIObservation (highway family only)
trained_reward      PPO trained with CRIReward (highway family only)
trained_reward_s1   the same config trained with seed 1 (and ``_s2``: seed 2); reported with
                    ``trained_reward`` over the training seeds (:mod:`agents.report.seeds`)
trained_shield      PPO trained with the CRI shield in the loop, evaluated shielded (highway)
cri_tuned           the CRI shield with the tuned config (``cri-shield tune``'s chosen point,
                    ``results/tune/chosen.yaml``; ``--tuned-config`` for another)
==================  ============================================================================

The episodes go out as *work units* of a few episodes (``--unit-size``, default 4) to a backend
(:mod:`agents.backends`: a local pool of reused worker processes, or Ray with ``--backend ray``);
this process, the driver, is the only writer of rows: each finished unit's rows are appended to
``RUN_DIR/parts/<family>_<visibility>.csv`` (flushed and synced), so an interrupted run resumes
where it stopped and loses no finished episode; a failing episode is recorded with
``status = error``, the run goes on, and a resumed run retries it. A run folder resumes only
with the same settings (``RUN_DIR/settings.json``, see :mod:`agents.study.runs`); every input is
validated before anything is written. Workers restore highway-env's vehicle class constants
before every episode (:mod:`envs.highway.isolation`: intersection-v0 changes them for the whole
process), so a row is the same whatever ran before it in that worker, on either backend. At the
end the parts are merged into ``RUN_DIR/episodes.csv``.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from agents.fsutil import atomic_write_text
from agents.study.runs import (
    RunSettings,
    check_folder,
    config_hash,
    model_hash,
    move_aside,
    scenarios_hash,
    write_settings,
)

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MODELS = ROOT / "models"
DEFAULT_UNIT_SIZE = 4  # episodes per work unit: small enough to balance, large enough to be cheap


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
        shield_config: The condition's own shield config (a path from the repository root),
            instead of the run's; ``--tuned-config`` replaces it for ``cri_tuned``.
        replicate_of: The condition this one repeats with a policy trained with another seed
            (reported together: :mod:`agents.report.seeds`).
        train_seed: The training seed of the condition's policy.
    """

    name: str
    policy: str = "plain"
    shield: str | None = None
    ttc_mode: str = "paper"
    extended_speeds: bool = False
    observation: bool = False
    families: tuple[str, ...] | None = None
    shield_config: str | None = None
    replicate_of: str | None = None
    train_seed: int = 0


TUNED_CONFIG = "results/tune/chosen.yaml"  # written by ``cri-shield tune`` (its chosen point)
CONDITIONS = {
    c.name: c
    for c in (
        Condition("baseline"),
        Condition("cri_paper", shield="cri", ttc_mode="paper"),
        Condition("cri_extent", shield="cri", ttc_mode="extent"),
        Condition("cri_conflict", shield="cri", ttc_mode="conflict"),
        Condition("rule", shield="rule"),
        Condition("floor", shield="floor"),
        Condition("cri_tuned", shield="cri", ttc_mode="paper", shield_config=TUNED_CONFIG),
        Condition("authority", extended_speeds=True),
        Condition("trained_obs", policy="ppo_observation_highway", observation=True,
                  families=("highway",)),
        Condition("trained_reward", policy="ppo_reward_highway", families=("highway",)),
        Condition("trained_shield", policy="ppo_shield_highway", shield="cri",
                  families=("highway",)),
        # trained_reward's config trained with two more seeds (cri-shield train --seeds 1,2)
        Condition("trained_reward_s1", policy="ppo_reward_highway_s1", families=("highway",),
                  replicate_of="trained_reward", train_seed=1),
        Condition("trained_reward_s2", policy="ppo_reward_highway_s2", families=("highway",),
                  replicate_of="trained_reward", train_seed=2),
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

    from agents.study.metrics import episode_metrics, path_length
    from envs.factory import SimRecorder, StackSpec, make_env
    from envs.perception import DegradedPerception, perceived_scene
    from envs.suite import FAMILIES
    from shield import assess
    from shield.wrappers.chain import find_wrapper
    from shield.wrappers.config import ShieldConfig
    from shield.wrappers.episode import EpisodeStats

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


_POLICIES: dict[tuple[str, str], Any] = {}  # in a worker: (model name, hash) -> loaded policy


def _policy(models: Path, family: str, cond: Condition, shared: Any):
    """The condition's policy for the family: from the shared weights, or read from ``models``."""
    import io as _io

    from agents.train.ppo import load_policy

    pdir = _policy_dir(models, family, cond)
    weights = shared["models"].get(pdir.name) if shared else None
    key = (pdir.name, weights[0] if weights else str(pdir))
    if key not in _POLICIES:
        _POLICIES[key] = load_policy(_io.BytesIO(weights[1]) if weights else pdir)
    return _POLICIES[key]


def _error_row(scn_d: dict, cond_name: str, error: str) -> dict:
    from envs.suite import Scenario

    return {"scenario_id": Scenario(**scn_d).id, **scn_d, "condition": cond_name, "status": "error",
            "error": error[:300]}  # fmt: skip


def run_unit(unit: dict, shared: Any = None) -> dict[str, list[dict]]:
    """Run one work unit (a few episodes of one cell) in a worker; returns its rows and traces.

    Writes nothing: the driver (:func:`run_plans`) is the only writer of rows. Before each
    episode highway-env's vehicle class constants are restored (:mod:`envs.highway.isolation`), so a
    row does not depend on what the worker process ran before. ``shared``: ``{"models": {name:
    (hash, policy.pth bytes)}}`` (the weights travel with the work, so no worker needs the
    models folder), or None (read from ``unit["models"]``). A failing episode is a row with
    ``status = error``.
    """
    import warnings

    warnings.filterwarnings("ignore")
    import torch

    torch.set_num_threads(1)
    from envs.highway.isolation import restore_vehicle_classes
    from envs.suite import Scenario
    from shield.wrappers.config import load_shield_config

    shield_cfg = unit["shield_config"]
    if isinstance(shield_cfg, str | Path):
        shield_cfg = load_shield_config(shield_cfg)
    own = unit.get("condition_configs") or {}
    rows, traces = [], []
    for scn_d, cond_name in unit["jobs"]:
        scn = Scenario(**scn_d)
        cond = CONDITIONS[cond_name]
        try:
            restore_vehicle_classes()
            policy = _policy(Path(unit["models"]), scn.family, cond, shared)
            row, tr = run_episode(scn, cond, policy, own.get(cond_name, shield_cfg),
                                  trace=cond.name in TRACE_CONDITIONS)  # fmt: skip
            if tr is not None:
                traces.append(tr)
        except Exception as exc:  # noqa: BLE001 - recorded, the run goes on
            row = _error_row(scn_d, cond.name, f"{type(exc).__name__}: {exc}")
            traceback.print_exc(file=sys.stderr)
        rows.append(row)
    return {"rows": rows, "traces": traces}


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

    def units(self, size: int = DEFAULT_UNIT_SIZE) -> list[dict]:
        """The pending episodes as work units of at most ``size`` episodes, cell by cell."""
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ValueError(f"--unit-size must be an integer >= 1, got {size!r}")
        return [{**t, "jobs": t["jobs"][i : i + size]} for t in self.tasks
                for i in range(0, len(t["jobs"]), size)]  # fmt: skip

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


def _condition_configs(conditions: list[str], tuned_config: str | Path | None) -> dict[str, tuple]:
    """``{condition: (path, parsed config)}`` of the conditions with a shield config of their own."""
    from shield.wrappers.config import load_shield_config

    out = {}
    for c in dict.fromkeys(conditions):
        own = CONDITIONS[c].shield_config
        if own is None:
            continue
        path = Path(tuned_config) if tuned_config else ROOT / own
        if not path.is_file():
            raise ValueError(f"condition {c}: no shield config at {path} (make one with cri-shield tune, "
                             "or give --tuned-config)")  # fmt: skip
        out[c] = (path, load_shield_config(path))
    return out


def _condition_hash(name: str, own: dict[str, tuple]) -> str:
    """A condition's definition; with a config of its own, that config's values too."""
    cond = CONDITIONS[name]
    if name not in own:
        return config_hash(cond)
    return config_hash({**asdict(cond), "shield_config": config_hash(own[name][1])})


def plan_run(
    run_dir: str | Path,
    scenarios: list,
    conditions: list[str],
    *,
    models: str | Path | None = None,
    shield_config: str | Path | None = None,
    tuned_config: str | Path | None = None,
    suite: dict[str, Any] | None = None,
    new: bool = False,
) -> RunPlan:
    """Validate every input and the run folder, and list what is to run; writes nothing.

    ``tuned_config`` replaces the shield config of the conditions that bring their own
    (``cri_tuned``: by default ``results/tune/chosen.yaml``).

    Raises:
        ValueError: An unknown condition, a shield config that does not load (ConfigError), a
            missing policy, no scenario, or a folder holding rows made with other settings
            (:class:`~agents.study.runs.SettingsMismatch`), each with one line naming it.
    """
    from shield.wrappers.config import load_shield_config

    _check_conditions(conditions)
    if not scenarios:
        raise ValueError("no scenario to run")
    models = Path(models) if models else DEFAULT_MODELS
    shield_config = Path(shield_config) if shield_config else ROOT / "configs" / "shield.yaml"
    cfg = load_shield_config(shield_config)
    if not models.is_dir():
        raise ValueError(f"models folder {models}: no such directory")
    own = _condition_configs(conditions, tuned_config)
    settings = RunSettings(
        scenarios=scenarios_hash(scenarios), n_scenarios=len(scenarios),
        conditions=tuple(sorted(set(conditions))), shield_config=config_hash(cfg),
        models=_used_models(models, scenarios, conditions), suite=suite,
        condition_defs={c: _condition_hash(c, own) for c in sorted(set(conditions))},
        info={"shield_config_path": str(shield_config), "models_dir": str(models),
              **{f"{c}_shield_config_path": str(p) for c, (p, _) in own.items()}},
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
         "shield_config": cfg, "condition_configs": {c: c_cfg for c, (_, c_cfg) in own.items()}}
        for (f, v), jobs_ in sorted(cells.items())
    )  # fmt: skip
    pending = sum(len(t["jobs"]) for t in tasks)
    return RunPlan(run, settings, action, tasks, done, retry, pending)


def _shared_weights(plans: list[RunPlan]) -> dict:
    """``{"models": {name: (hash, policy.pth bytes)}}`` of every policy the plans use.

    One object per set of policies (kept), so that a warm local pool is reused by the next run.
    """
    wanted = {}
    for p in plans:
        models = Path(p.tasks[0]["models"]) if p.tasks else None
        for name, digest in p.settings.models.items():
            if models is not None:
                wanted[name] = (digest, models / name / "policy.pth")
    key = tuple(sorted((n, d) for n, (d, _) in wanted.items()))
    if key not in _SHARED_CACHE:
        _SHARED_CACHE.clear()
        _SHARED_CACHE[key] = {"models": {n: (d, f.read_bytes()) for n, (d, f) in wanted.items()}}
    return _SHARED_CACHE[key]


_SHARED_CACHE: dict[tuple, dict] = {}


def _start(plan: RunPlan, argv: list[str] | None) -> None:
    """Claim the run folder (move an old one aside with --new) and record its settings."""
    run = plan.run
    if plan.action == "replace":
        print(f"# moved the old run folder to {move_aside(run)}")
    (run / "parts").mkdir(parents=True, exist_ok=True)
    (run / "traces").mkdir(parents=True, exist_ok=True)
    write_settings(run, plan.settings)
    if argv is not None:
        write_run_info(run, argv, scenarios=plan.settings.n_scenarios,
                       conditions=list(plan.settings.conditions), suite=plan.settings.suite)  # fmt: skip


def _write_unit(unit: dict, rows: list[dict], traces: list[dict]) -> None:
    """The driver's write of one finished unit: its traces, then its rows (each synced)."""
    run, cell = Path(unit["run_dir"]), f"{unit['family']}_{unit['visibility']}"
    for tr in traces:
        _append_json_line(run / "traces" / f"{cell}.jsonl", tr)
    for row in rows:
        _append_row(run / "parts" / f"{cell}.csv", row)


def run_plans(plans: list[RunPlan], backend: Any, *, progress: bool = True,
              unit_size: int = DEFAULT_UNIT_SIZE, argv: list[str] | None = None) -> list[Path]:  # fmt: skip
    """Start planned runs on a backend (:mod:`agents.backends`): every pending episode, then merge.

    The episodes of all the plans go out together as work units of ``unit_size`` episodes; this
    process (the driver) is the only writer of rows, appending each finished unit's rows to its
    run folder's part file (flushed and synced). A unit the backend could not run is recorded as
    ``status = error`` rows (a resumed run retries them).
    """
    units = [u for p in plans for u in p.units(unit_size)]
    for p in plans:
        _start(p, argv)
    bar = None
    if progress and units:
        from tqdm import tqdm

        bar = tqdm(total=sum(len(u["jobs"]) for u in units), desc="episodes", unit="ep")
    for out in backend.run(run_unit, units, _shared_weights(plans)):
        unit = units[out.index]
        if out.error is not None:
            print(f"work unit {unit['family']}/{unit['visibility']} failed: {out.error}", file=sys.stderr)
            rows, traces = [_error_row(j[0], j[1], out.error) for j in unit["jobs"]], []
        else:
            rows, traces = out.result["rows"], out.result["traces"]
        _write_unit(unit, rows, traces)
        if bar is not None:
            bar.update(len(unit["jobs"]))
    if bar is not None:
        bar.close()
    return [merge_rows(p.run).parent for p in plans]


def run_plan(plan: RunPlan, *, jobs: int = 2, backend: Any = None, progress: bool = True,
             unit_size: int = DEFAULT_UNIT_SIZE, argv: list[str] | None = None) -> Path:  # fmt: skip
    """Start one planned run (:func:`run_plans`); without ``backend``, a local pool of ``jobs``."""
    from agents.backends import LocalBackend

    if backend is None:
        with LocalBackend(jobs) as own:
            return run_plans([plan], own, progress=progress, unit_size=unit_size, argv=argv)[0]
    return run_plans([plan], backend, progress=progress, unit_size=unit_size, argv=argv)[0]


def evaluate(
    run_dir: str | Path,
    scenarios: list,
    conditions: list[str],
    *,
    models: str | Path | None = None,
    shield_config: str | Path | None = None,
    tuned_config: str | Path | None = None,
    jobs: int = 2,
    backend: Any = None,
    progress: bool = True,
    suite: dict[str, Any] | None = None,
    new: bool = False,
    argv: list[str] | None = None,
) -> Path:
    """Run every pending (scenario, condition) and merge the rows into ``episodes.csv``.

    :func:`plan_run` (validation, settings check) then :func:`run_plan`; see them.
    """
    plan = plan_run(run_dir, scenarios, conditions, models=models, shield_config=shield_config,
                    tuned_config=tuned_config, suite=suite, new=new)  # fmt: skip
    return run_plan(plan, jobs=jobs, backend=backend, progress=progress, argv=argv)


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
    settings, see :mod:`agents.study.runs`); each later one is appended to ``resumed``.
    """
    from agents.train.ppo import git_commit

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
