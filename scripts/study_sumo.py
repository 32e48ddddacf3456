"""The study on SUMO (issue 16): the plain PPO policy of each SUMO family, shielded or not.

Every (scenario, condition) episode of the SUMO families (``envs.sumo``: motorway, on-ramp
merge, unsignalised junction) under the study's conditions (``baseline``, ``cri_paper``,
``floor``, ``rule`` by default: :mod:`agents.study.conditions`), one row each in the study's
row format (:class:`agents.study.rows.EpisodeRow`, metrics of :mod:`agents.study.metrics`), then
the study's report (``cri-shield report``'s :func:`agents.report.build.write_report`: the
table, exact McNemar and Wilcoxon paired tests, figures) and a per-family table
(``families.md``: collided share, McNemar p, route timeouts, distance, speed, CS).

A scenario is ``sumo_<family>/good/<seed>`` (ground truth: no perception degradation on SUMO
yet); its seed is ``base + 1000 * family index + i``. The policy is ``models/ppo_sumo_<family>``
(``cri-shield train configs/train_sumo_<family>.yaml``), acting deterministically once per SUMO
step (0.1 s, the control tick); the passive paper CRI is assessed before every step.
Rows are appended as they finish (``OUT/parts/<family>_good.csv``); a rerun skips the done ones.
The folder's ``settings.json`` (:mod:`agents.study.runs`: the scenarios, the conditions'
definitions, the parsed shield config, the policies' hashes) must match the command's: a folder
made with other settings is refused with one line (exit 2), or moved aside with ``--new``.

    python scripts/study_sumo.py --seeds 40 --out results/sumo
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.report.stats import mcnemar_exact_p  # noqa: E402
from agents.study.conditions import CONDITIONS, Condition  # noqa: E402
from agents.study.metrics import episode_metrics  # noqa: E402
from agents.study.rows import (  # noqa: E402
    EpisodeRow,
    EpisodeTrace,
    append_rows,
    append_traces,
    merge_rows,
    read_rows,
)
from envs.sumo import ENV_IDS, SumoFamily  # noqa: E402

DEFAULT_CONDITIONS = ("baseline", "cri_paper", "floor", "rule")
SUMMARY_KEYS = (
    "cri_mean",
    "cri_max",
    "intervention_rate",
    "mode_share_aggressive",
    "mode_share_neutral",
    "mode_share_conservative",
)
TRACED = ("baseline", "cri_paper")


@dataclass(frozen=True)
class SumoScenario:
    """One SUMO scenario (``sumo_<family>/good/<seed>``)."""

    family: SumoFamily
    seed: int

    @property
    def name(self) -> str:
        """The family's name in the rows."""
        return f"sumo_{self.family.value}"

    @property
    def id(self) -> str:
        """The scenario id."""
        return f"{self.name}/good/{self.seed}"


@dataclass
class Drive:
    """What one episode's loop records (after every SUMO step)."""

    speeds: list[float] = field(default_factory=list)
    positions: list[tuple[float, float]] = field(default_factory=list)
    cris: list[float] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    steps: int = 0
    info: dict[str, Any] = field(default_factory=dict)
    truncated: bool = False


def scenarios(families: Sequence[SumoFamily], seeds: int, base: int) -> list[SumoScenario]:
    """``seeds`` scenarios per family; a seed depends on its family and index only."""
    order = list(SumoFamily)
    return [SumoScenario(f, base + 1000 * order.index(f) + i) for f in families for i in range(seeds)]


def _env(scn: SumoScenario, cond: Condition, cfg: Any) -> Any:
    """The condition's stack on the scenario's family (the factory's SUMO glue)."""
    from envs.factory import StackSpec, make_env

    stack = StackSpec(shield=cond.shield)
    return make_env(ENV_IDS[scn.family], stack, config=cfg, env_config={"discrete": True})


def drive(env: Any, policy: Any, cfg: Any, seed: int, stats: Any) -> Drive:
    """Run one episode with the policy; the passive paper CRI before every step."""
    from envs.sumo import sumo_scene
    from shield import assess

    passive = cfg.cri.replace(ttc_mode="paper")
    obs, info = env.reset(seed=seed)
    base = env.unwrapped
    d = Drive()

    def record(info: dict[str, Any]) -> None:
        d.speeds.append(float(info["speed"]))
        x, y = base.sim.vehicle.getPosition(base.ego_id)
        d.positions.append((float(x), float(y)))

    record(info)
    done = False
    while not done:
        d.cris.append(float(assess(sumo_scene(env), passive).cri))
        action, _ = policy.predict(np.asarray(obs), deterministic=True)
        obs, _, terminated, d.truncated, info = env.step(int(np.asarray(action).reshape(-1)[0]))
        done = terminated or d.truncated
        d.steps += 1
        stats.add(d.cris[-1], info.get("shield_intervened"), info.get("cri_mode"))
        if "cri_mode" in info:
            d.modes.append(info["cri_mode"])
        if base.ego_id in base.sim.vehicle.getIDList():
            record(info)
    d.info = info
    return d


def run_episode(scn: SumoScenario, cond: Condition, policy: Any, cfg: Any) -> tuple[EpisodeRow, EpisodeTrace]:
    """One (scenario, condition) episode: its row and its trace."""
    from shield.wrappers.episode import EpisodeStats

    t0 = time.time()
    env = _env(scn, cond, cfg)
    stats = EpisodeStats()
    try:
        d = drive(env, policy, cfg, scn.seed, stats)
    finally:
        env.close()
    crashed = int(bool(d.info["crashed"]))
    m = episode_metrics(
        speeds=d.speeds,
        positions=d.positions,
        dt=env.unwrapped.dt,
        vehicle_collisions=crashed,
        static_collisions=0,
        completion=float(d.info["completion"]),
        truncated=d.truncated,
    )
    summary = stats.summary()
    row = EpisodeRow(
        scenario_id=scn.id,
        family=scn.name,
        visibility="good",
        seed=scn.seed,
        condition=cond.name,
        steps=d.steps,
        vehicle_collisions=crashed,
        static_collisions=0,
        **m,  # type: ignore[arg-type]
        **{k: summary.get(k, 0.0) for k in SUMMARY_KEYS},  # type: ignore[arg-type]
        wall_s=round(time.time() - t0, 3),
    )
    dt = float(env.unwrapped.dt)
    trace = EpisodeTrace(scn.id, cond.name, dt, dt, [round(v, 3) for v in d.speeds],
                         [round(c, 5) for c in d.cris], d.modes, bool(crashed))  # fmt: skip
    return row, trace


def run_settings(
    scns: list[SumoScenario], conditions: Sequence[str], cfg: Any, models: Path, shield_config: Path
) -> Any:
    """The run's :class:`agents.study.runs.RunSettings` (what its rows depend on)."""
    from agents.study.conditions import condition_hash
    from agents.study.runs import RunSettings, config_hash, model_hash, scenarios_hash

    names = sorted(set(conditions))
    policies = sorted({f"ppo_sumo_{s.family.value}" for s in scns})
    return RunSettings(
        scenarios=scenarios_hash(scns),  # type: ignore[arg-type]  # id and seed, as a Scenario's
        n_scenarios=len(scns),
        conditions=tuple(names),
        shield_config=config_hash(cfg),
        models={m: model_hash(models / m) for m in policies},
        condition_defs={c: condition_hash(c, {}) for c in names},
        info={"shield_config_path": str(shield_config), "models_dir": str(models)},
    )


def run(out: Path, scns: list[SumoScenario], conditions: Sequence[str], models: Path, cfg: Any) -> None:
    """Every pending episode, appended to ``out/parts`` as it finishes."""
    from agents.train.ppo import load_policy

    (out / "parts").mkdir(parents=True, exist_ok=True)
    (out / "traces").mkdir(exist_ok=True)
    done = {(r.scenario_id, r.condition) for r in read_rows(out) if r.ok}
    policies = {f: load_policy(models / f"ppo_sumo_{f.value}") for f in {s.family for s in scns}}
    todo = [(s, c) for s in scns for c in conditions if (s.id, c) not in done]
    print(f"# {len(todo)} episodes to run ({len(done)} done)", flush=True)
    for k, (scn, c) in enumerate(todo):
        row, trace = run_episode(scn, CONDITIONS[c], policies[scn.family], cfg)
        cell = f"{scn.name}_good"
        if c in TRACED:
            append_traces(out / "traces" / f"{cell}.jsonl", [trace])
        append_rows(out / "parts" / f"{cell}.csv", [row])
        if k % 20 == 0:
            print(f"{k + 1}/{len(todo)} {scn.id} {c}: collided {row.collision}, {row.wall_s} s", flush=True)


def family_table(out: Path, conditions: Sequence[str]) -> str:
    """Per family and condition: collided share, exact McNemar p against baseline, RT, distance, speed."""
    rows = [r for r in read_rows(out) if r.ok]
    by: dict[tuple[str, str], dict[str, EpisodeRow]] = {}
    for r in rows:
        by.setdefault((r.family, r.condition), {})[r.scenario_id] = r
    lines = [
        "| family | condition | n | collided | exact McNemar p (collided only here vs only in baseline) "
        "| RT | completion | dist [m] "
        "| speed [m/s] | CS |",
        "|---|---|---:|---:|---|---:|---:|---:|---:|---:|",
    ]
    for fam in sorted({r.family for r in rows}):
        base = by.get((fam, "baseline"), {})
        for c in conditions:
            got = by.get((fam, c), {})
            if not got:
                continue
            ids = sorted(set(got) & set(base))
            p = "-"
            if c != "baseline" and ids:
                pv, b01, b10 = mcnemar_exact_p(
                    [base[i].collision for i in ids], [got[i].collision for i in ids]
                )
                p = f"{pv:.3g} ({b01} vs {b10})"
            vals = list(got.values())

            def mean(k: str, vs: list[EpisodeRow] = vals) -> float:
                return float(np.mean([getattr(v, k) for v in vs]))

            lines.append(
                f"| {fam} | {c} | {len(vals)} | {mean('collision'):.3f} | {p} | {mean('rt'):.3f} | "
                f"{mean('completion'):.3f} | {mean('distance_m'):.0f} | {mean('mean_speed'):.1f} "
                f"| {mean('cs'):.1f} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """The command line."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/sumo", help="run folder (default results/sumo)")
    ap.add_argument("--seeds", type=int, default=40, help="scenarios per family (default 40)")
    ap.add_argument("--base-seed", type=int, default=0)
    ap.add_argument("--families", default=",".join(SumoFamily), help="comma-separated families")
    ap.add_argument("--conditions", default=",".join(DEFAULT_CONDITIONS))
    ap.add_argument("--models", default=str(ROOT / "models"))
    ap.add_argument("--shield-config", default=str(ROOT / "configs" / "shield.yaml"))
    ap.add_argument("--new", action="store_true", help="move a folder made with other settings aside")
    args = ap.parse_args(argv)
    try:  # bad input or another run's folder: one line, exit 2, before any episode runs
        plan = _prepare(args)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return _run(plan, sys.argv[1:] if argv is None else list(argv))


@dataclass(frozen=True)
class _Plan:
    out: Path
    scns: list[SumoScenario]
    conditions: list[str]
    models: Path
    cfg: Any


def _bad(what: str, value: object, known: Sequence[str]) -> ValueError:
    return ValueError(f"{what}: unknown {value!r}; known: {', '.join(known)}")


def _prepare(args: argparse.Namespace) -> _Plan:
    """Validate the command, check (and claim) its run folder."""
    from agents.study.runs import check_folder, move_aside, write_settings
    from shield.wrappers.config import load_shield_config

    known = [f.value for f in SumoFamily]
    for f in args.families.split(","):
        if f not in known:
            raise _bad("--families", f, known)
    fams = [SumoFamily(f) for f in args.families.split(",")]
    conditions = args.conditions.split(",")
    for c in conditions:
        if c not in CONDITIONS:
            raise _bad("--conditions", c, list(CONDITIONS))
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    out, models, shield_config = Path(args.out), Path(args.models), Path(args.shield_config)
    cfg = load_shield_config(shield_config)
    scns = scenarios(fams, args.seeds, args.base_seed)
    settings = run_settings(scns, conditions, cfg, models, shield_config)
    if check_folder(out, settings, new=args.new) == "replace":
        print(f"# --new: moved the old folder to {move_aside(out)}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    write_settings(out, settings)
    return _Plan(out, scns, conditions, models, cfg)


def _run(plan: _Plan, argv: list[str]) -> int:
    """Run the pending episodes, then write the rows, the report and the family table."""
    from agents.report.build import write_report
    from agents.train.ppo import git_commit

    out = plan.out
    run(out, plan.scns, plan.conditions, plan.models, plan.cfg)
    cmd = "python scripts/study_sumo.py " + " ".join(argv)
    (out / "run.json").write_text(json.dumps({"command": cmd, "git_commit": git_commit()}, indent=2) + "\n")
    merge_rows(out)
    print(f"wrote {write_report(out)}")
    table = family_table(out, plan.conditions)
    (out / "families.md").write_text(f"Per family ({cmd}):\n\n" + table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
