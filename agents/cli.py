"""The ``cri-shield`` command line.

Subcommands:
    risk FILE      Assess JSON scenes (one JSON document, or JSON Lines) and print one JSON
                   result a line. Bad scenes: a one-line error on stderr naming the field and
                   the line, exit status 2.
    rollout        Run a short highway-env rollout and print the CRI and the dominant
                   direction each step.
    train CONFIG.. Train PPO from YAML configs, each (config, seed) of ``--seeds`` in parallel,
                   one folder and manifest each (resumes from the newest checkpoint).
    evaluate       The shielded-versus-unshielded study (``--suite highway``, the default, or
                   ``--suite sumo``); resumes a run folder with the same settings only, retries
                   failed episodes.

``train``, ``evaluate`` and ``tune`` run their work on ``--backend local`` (``--jobs`` worker
processes, the default) or ``--backend ray`` (a local Ray, or a cluster at ``--address``).
    tune           Optuna over the CRI's and the shield's parameters on the calibration split
                   (multi-objective); writes the Pareto front and the chosen config.
    report RUN_DIR The Markdown report, statistics and figures of a run.
    falsify        Search a battery target's scenario space for the shield's failures (Optuna);
                   ``rollout --scenario FILE [--record]`` replays a counterexample it found.

Bad input anywhere is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from shield.cri.checks import integer_at_least

if TYPE_CHECKING:
    from agents.study.runs import SuiteSpec
    from envs.suite import Scenario


def _cmd_risk(args: argparse.Namespace) -> int:
    from shield.cri.io import assess_json_line
    from shield.cri.params import CRIParams
    from shield.cri.scene import SceneError

    try:
        text = sys.stdin.read() if args.file == "-" else open(args.file, encoding="utf-8").read()
    except OSError as exc:
        print(f"error: cannot read {args.file}: {exc.strerror}", file=sys.stderr)
        return 2
    base = CRIParams(ttc_mode=args.ttc_mode) if args.ttc_mode else CRIParams()
    stripped = text.strip()
    # one JSON document (possibly pretty-printed over several lines) or JSON Lines
    try:
        json.loads(stripped)
        lines = [(1, stripped)]
    except json.JSONDecodeError:
        lines = [(i, ln) for i, ln in enumerate(text.splitlines(), start=1) if ln.strip()]
    if not lines:
        print(f"error: {args.file}: no scene", file=sys.stderr)
        return 2
    status = 0
    for lineno, line in lines:
        try:
            out = assess_json_line(line, base)
        except SceneError as exc:
            print(f"error: line {lineno}: {exc}", file=sys.stderr)
            status = 2
            continue
        print(out)
    return status


def _cmd_rollout(args: argparse.Namespace) -> int:
    import warnings

    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the envs)

    from envs.highway.provider import HIGHWAY_SECTOR_NAMES, highway_scene
    from shield.cri.assess import assess

    if args.scenario is not None:  # a falsifier's counterexample (agents.falsify)
        from agents.falsify.commands import cmd_replay

        return cmd_replay(args)
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    try:
        env = gym.make(args.env)
    except gym.error.Error as exc:  # unknown id, bad version: one line
        raise ValueError(f"--env {args.env}: {exc}") from None
    env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    names = HIGHWAY_SECTOR_NAMES if env.unwrapped.__module__.startswith("highway_env") else None
    print(f"# {args.env}, seed {args.seed}, random actions; sectors in highway-env (y right)")
    print(f"{'step':>4} {'speed':>6} {'CRI':>7} {'R_max':>7}  dominant")
    for t in range(args.steps):
        a = assess(highway_scene(env))
        d = a.dominant_sector
        speed = env.unwrapped.vehicle.speed  # type: ignore[attr-defined]  # highway-env's ego vehicle
        where = "none" if d < 0 else (names[d] if names and len(names) == len(a.sectors) else str(d))
        print(f"{t:>4} {speed:>6.2f} {a.cri:>7.4f} {a.r_max:>7.4f}  {where}")
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            print(f"# episode ended after {t + 1} steps")
            break
    env.close()
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from agents.backends import make_backend
    from agents.train.sweep import RunStatus, plan_sweep, run_sweep

    integer_at_least("--jobs", args.jobs, 1)
    single = len(args.config) == 1 and args.seeds is None  # --out: the run folder itself
    runs = plan_sweep(
        args.config,
        args.seeds,
        (None if single else args.out) or "runs/train",
        total_timesteps=args.steps,
        run_dir=args.out if single else None,
    )
    backend = make_backend(args.backend, min(args.jobs, len(runs)), args.address)
    print(
        f"# {len(runs)} run(s) of {len(args.config)} config(s), {args.backend} backend, "
        f"{backend.workers} worker(s)",
        flush=True,
    )

    def done(o) -> None:
        print(o.line(), file=sys.stdout if o.status is RunStatus.OK else sys.stderr, flush=True)

    with backend:
        result = run_sweep(
            runs, backend, progress=not args.no_progress, models_dir=args.models_dir, on_done=done
        )
    print(
        f"# {len(runs) - len(result.failed)} ok, {len(result.failed)} failed; "
        f"sweep manifests: {', '.join(map(str, result.sweep_files))}"
    )
    return 1 if result.failed else 0


def _split_list(text: str | None, what: str) -> list[str] | None:
    if text is None:
        return None
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise ValueError(f"--{what}: empty list")
    return items


def _suite(
    args: argparse.Namespace, seeds: int, levels: str | None, split: str
) -> tuple[list[Scenario], SuiteSpec]:
    """The scenarios of ``--families`` x ``levels`` (default all) and how they were asked for."""
    from agents.study.runs import SuiteSpec
    from envs.suite import FAMILIES, LEVELS, build_suite

    fams = tuple(_split_list(args.families, "families") or FAMILIES)
    lv = tuple(_split_list(levels, "levels") or LEVELS)
    suite = SuiteSpec(
        split=split,
        base_seed=args.base_seed,
        seeds_per_cell=seeds,
        families=list(fams),
        levels=list(lv),
    )
    return build_suite(args.base_seed, seeds, fams, lv, split=split), suite


#: ``evaluate --suite``: highway-env's scenario suite (the default) or SUMO's.
SUITES = ("highway", "sumo")


def _sumo_suite(args: argparse.Namespace, seeds: int, split: str) -> tuple[list[Scenario], SuiteSpec]:
    """The SUMO scenarios of ``--families`` (default all) x ``--levels`` (default ``good``)."""
    from agents.study.runs import SuiteSpec
    from agents.study.sumo import LEVEL, build_sumo_suite, family_names

    fams = family_names(_split_list(args.families, "families"))
    lv = list(dict.fromkeys(_split_list(args.levels, "levels") or [LEVEL]))
    suite = SuiteSpec(split=split, base_seed=args.base_seed, seeds_per_cell=seeds, families=fams, levels=lv)
    return build_sumo_suite(args.base_seed, seeds, fams, split=split, levels=lv), suite


def _evaluation(args: argparse.Namespace) -> tuple[list[Scenario], SuiteSpec, list[str], str, str]:
    """The scenarios, suite, conditions, run folder and a description of ``--suite``'s run."""
    from agents.study.conditions import CONDITIONS
    from envs.suite import SEEDS_PER_CELL

    if args.suite not in SUITES:
        raise ValueError(f"--suite: unknown {args.suite!r}; known: {', '.join(SUITES)}")
    sumo = args.suite == "sumo"
    full_seeds, total, folder, default = SEEDS_PER_CELL, 216, "", list(CONDITIONS)
    if args.ego_driver == "idm":  # the conditions that drive the plain policy (IDM replaces it)
        default = [c for c, d in CONDITIONS.items() if d.policy == "plain" and not d.observation]
    if sumo:
        from agents.study.sumo import DEFAULT_CONDITIONS, FAMILIES, SEEDS_FULL

        full_seeds, total, folder = SEEDS_FULL, SEEDS_FULL * len(FAMILIES), "sumo-"
        default = list(DEFAULT_CONDITIONS)
    seeds = args.seeds_per_cell if args.seeds_per_cell is not None else (full_seeds if args.full else 2)
    conds = _split_list(args.conditions, "conditions") or default
    scenarios, suite = (
        _sumo_suite(args, seeds, args.split) if sumo else _suite(args, seeds, args.levels, args.split)
    )
    if sumo:  # the SUMO suite's size grows with the levels asked for
        total *= len(suite["levels"])
    run = args.run_dir or f"runs/eval/{folder}{'full' if args.full else 'quick'}"
    kind = "full suite" if args.full else f"quick subset (use --full for all {total} scenarios)"
    return scenarios, suite, conds, run, kind


def _cmd_evaluate(args: argparse.Namespace) -> int:
    import time as _time

    from agents.backends import make_backend
    from agents.report.build import build, short_table, write_report
    from agents.study.ego_driver import EgoDriver
    from agents.study.evaluate import run_plan
    from agents.study.plan import plan_run

    scenarios, suite, conds, run, kind = _evaluation(args)
    # everything is validated (and the folder's settings checked) before anything is written
    integer_at_least("--unit-size", args.unit_size, 1)
    plan = plan_run(
        run,
        scenarios,
        conds,
        models=args.models,
        shield_config=args.shield_config,
        tuned_config=args.tuned_config,
        suite=suite,
        new=args.new,
        ego_driver=EgoDriver(args.ego_driver),
    )
    where = f"Ray at {args.address}" if args.address else f"{args.jobs} workers ({args.backend})"
    print(f"# {len(scenarios)} scenarios ({kind}), {len(conds)} conditions, {where} -> {run}")
    print(plan.describe())
    t0 = _time.time()
    with make_backend(args.backend, args.jobs, args.address) as backend:
        run_plan(
            plan,
            backend=backend,
            progress=not args.no_progress,
            unit_size=args.unit_size,
            argv=sys.argv[1:] if args.argv is None else args.argv,
        )
    if "baseline" not in conds:  # the report compares with the baseline: rows only
        print(
            f"# {_time.time() - t0:.0f} s; rows: {run}/episodes.csv (no report: it needs the baseline "
            "condition in the run)"
        )
        return 0
    report = write_report(run)
    print(short_table(build(run)))
    print(f"# {_time.time() - t0:.0f} s; report: {report}")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    import time as _time

    from agents.backends import make_backend
    from agents.tune.study import tune

    scenarios, suite = _suite(args, args.seeds_per_cell, args.levels, "calibration")
    print(f"# {len(scenarios)} calibration scenarios a trial, {args.trials} trials -> {args.run_dir}")
    t0 = _time.time()
    with make_backend(args.backend, args.jobs, args.address) as backend:
        chosen = tune(
            args.run_dir,
            trials=args.trials,
            backend=backend,
            scenarios=scenarios,
            suite=suite,
            base_config=args.base_config,
            storage=args.storage,
            seed=args.seed,
            parallel=args.parallel,
            new=args.new,
            progress=not args.no_progress,
            choose=args.choose,
        )
    print(f"# {_time.time() - t0:.0f} s; front: {chosen.parent / 'pareto.md'}; chosen config: {chosen}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from agents.report.build import build, short_table, write_report

    report = write_report(args.run_dir)
    print(short_table(build(args.run_dir)))
    print(f"# report: {report}")
    return 0


def _backend_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help='local: a pool of worker processes (default); ray: Ray tasks (pip install -e ".[ray]")',
    )
    p.add_argument(
        "--address",
        default=None,
        help="with --backend ray: a running Ray cluster (ray start --head prints it; "
        "'auto' finds a local one); default: start a local Ray of --jobs CPUs",
    )


def _add_risk(sub: argparse._SubParsersAction) -> None:
    """The ``risk`` subcommand."""
    r = sub.add_parser("risk", help="assess JSON scenes, print one JSON result a line")
    r.add_argument("file", help="a JSON scene or JSON Lines file ('-' for stdin)")
    r.add_argument(
        "--ttc-mode",
        choices=("paper", "extent", "conflict"),
        default=None,
        help="TTC variant (default: the paper's, or the scene's params)",
    )
    r.set_defaults(func=_cmd_risk)


def _add_rollout(sub: argparse._SubParsersAction) -> None:
    """The ``rollout`` subcommand."""
    ro = sub.add_parser("rollout", help="short highway-env rollout printing the CRI per step")
    ro.add_argument("--env", default="highway-fast-v0", help="a gymnasium env id (default highway-fast-v0)")
    ro.add_argument("--steps", type=int, default=15, help="steps to run, >= 1 (default 15)")
    ro.add_argument("--seed", type=int, default=0, help="seed of the reset and the random actions")
    ro.add_argument(
        "--scenario",
        default=None,
        help="replay a counterexample YAML of cri-shield falsify instead (exit 1 if it does not "
        "reproduce its robustness)",
    )
    ro.add_argument(
        "--record",
        action="store_true",
        help="with --scenario: draw it to FILE.png and animate it to FILE.gif",
    )
    ro.set_defaults(func=_cmd_rollout)


def _add_falsify(sub: argparse._SubParsersAction) -> None:
    """The ``falsify`` subcommand (agents.falsify)."""
    from agents.falsify.commands import cmd_falsify
    from agents.falsify.search import Sampler
    from agents.falsify.space import BATTERY_TARGETS, FAMILY_TARGETS

    f = sub.add_parser(
        "falsify",
        help="search a battery target's or a highway-env family's scenario space for the shield's "
        "failures (resumable)",
        description="Optuna minimises the episode's robustness (negative exactly on a collision) over "
        "the target's declared space; collisions an oracle avoids are failures. Resumes RUN_DIR "
        "(same settings only); docs/falsify.md.",
    )
    f.add_argument(
        "--target",
        required=True,
        help=f"battery target ({', '.join(t.value for t in BATTERY_TARGETS)}) or highway-env family "
        f"({', '.join(t.value for t in FAMILY_TARGETS)})",
    )
    f.add_argument("--shield", default="cri", help="shield under test: cri (default), floor, rule")
    f.add_argument("--budget", type=int, default=100, help="finished evaluations the search should have")
    f.add_argument("--run-dir", required=True, help="search folder (resumed with the same settings)")
    samplers = ", ".join(s.value for s in Sampler)
    f.add_argument("--sampler", default="tpe", help=f"Optuna sampler: {samplers} (default tpe)")
    f.add_argument("--seed", type=int, default=0, help="search seed (default 0)")
    f.add_argument("--new", action="store_true", help="move a folder of other settings aside")
    f.set_defaults(func=cmd_falsify)


def _add_train(sub: argparse._SubParsersAction) -> None:
    """The ``train`` subcommand."""
    t = sub.add_parser(
        "train",
        help="train PPO from YAML configs, several seeds in parallel (resumes if interrupted)",
        description="Every (config, seed) run gets its own folder and manifest.json, each config "
        "a sweep.json; rerunning skips finished runs and resumes the others. Exit status 1 if "
        "a run failed (after all ran).",
    )
    t.add_argument("config", nargs="+", help="configs/train_*.yaml files")
    t.add_argument(
        "--seeds", default=None, help="comma-separated seeds for every config, e.g. 0,1,2 (default: its own)"
    )
    t.add_argument(
        "--out",
        default=None,
        help="run folder of one config without --seeds (default runs/train/NAME); "
        "else the root of the run folders (default runs/train)",
    )
    t.add_argument("--steps", type=int, default=None, help="override total_timesteps")
    t.add_argument("--jobs", type=int, default=2, help="runs trained at the same time (default 2)")
    _backend_args(t)
    t.add_argument(
        "--models-dir",
        default=None,
        help="copy each ok run's policy.pth + manifest.json to DIR/NAME (DIR/NAME_sSEED with several seeds)",
    )
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=_cmd_train)


def _add_evaluate(sub: argparse._SubParsersAction) -> None:
    """The ``evaluate`` subcommand."""
    from agents.study.conditions import CONDITIONS
    from envs.suite import FAMILIES
    from envs.sumo.routes import SumoFamily

    e = sub.add_parser(
        "evaluate",
        help="shielded vs unshielded study on the scenario suite",
        description="The study. A run folder resumes only with the same settings "
        "(RUN_DIR/settings.json); episodes that failed are run again.",
    )
    e.add_argument(
        "--suite",
        default="highway",
        help="highway: highway-env's families x visibility levels (default); sumo: the SUMO "
        'families (pip install -e ".[sumo]"), ground truth unless --levels, conditions '
        "baseline,cri_paper,floor,rule by default",
    )
    e.add_argument(
        "--full", action="store_true", help="all 216 scenarios, or SUMO's 170 (default: a quick subset)"
    )
    e.add_argument(
        "--run-dir",
        default=None,
        help="output folder (default runs/eval/quick|full; SUMO: runs/eval/sumo-quick|full)",
    )
    e.add_argument(
        "--seeds-per-cell",
        type=int,
        default=None,
        help="seeds per (family, visibility) (default 2, or 9 with --full; SUMO: 34 with --full)",
    )
    e.add_argument("--base-seed", type=int, default=0, help="base seed of the suite (default 0)")
    e.add_argument(
        "--split",
        choices=("evaluation", "calibration"),
        default="evaluation",
        help="scenario seeds: evaluation (default) or the disjoint calibration split",
    )
    e.add_argument(
        "--families",
        default=None,
        help=f"comma-separated subset of: {','.join(FAMILIES)} (default all; with --suite sumo: of "
        f"{','.join(SumoFamily)})",
    )
    e.add_argument(
        "--levels",
        default=None,
        help="comma-separated visibility levels, of good,moderate,poor,very_poor (default all; "
        "with --suite sumo: good, ground truth)",
    )
    e.add_argument(
        "--conditions",
        default=None,
        help=f"comma-separated subset of: {','.join(CONDITIONS)} (default all; with --suite sumo: "
        "baseline,cri_paper,floor,rule)",
    )
    e.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    _backend_args(e)
    e.add_argument(
        "--unit-size", type=int, default=4, help="episodes per work unit sent to a worker (default 4)"
    )
    e.add_argument(
        "--tuned-config", default=None, help="shield YAML of cri_tuned (default results/tune/chosen.yaml)"
    )
    e.add_argument("--models", default=None, help="models folder (default: the shipped models/)")
    e.add_argument(
        "--ego-driver",
        choices=("ppo", "idm"),
        default="ppo",
        help="who drives the ego: ppo, each condition's policy from --models (default); idm, "
        "highway-env's IDM/MOBIL for every condition (conditions of the plain policy only, "
        "and by default all of those)",
    )
    e.add_argument("--shield-config", default=None, help="shield YAML (default configs/shield.yaml)")
    e.add_argument(
        "--new",
        action="store_true",
        help="start afresh: move an existing run folder aside (RUN_DIR.old-<time>)",
    )
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.set_defaults(func=_cmd_evaluate, argv=None)


def _add_tune(sub: argparse._SubParsersAction) -> None:
    """The ``tune`` subcommand."""
    tu = sub.add_parser(
        "tune",
        help="Optuna: tune the CRI and the shield on the calibration split (multi-objective)",
        description="Multi-objective Optuna study (CpR down, CS up, MAJ down) of the CRI shield on the "
        "calibration split; resumes from its storage; writes the Pareto front and chosen.yaml.",
    )
    tu.add_argument("--trials", type=int, required=True, help="complete trials the study should have")
    tu.add_argument("--run-dir", default="runs/tune", help="study folder (default runs/tune)")
    tu.add_argument("--seeds-per-cell", type=int, default=3, help="calibration seeds per cell (default 3)")
    tu.add_argument("--base-seed", type=int, default=0, help="base seed of the suite (default 0)")
    tu.add_argument("--families", default=None, help="comma-separated families (default all)")
    tu.add_argument("--levels", default=None, help="comma-separated visibility levels (default all)")
    tu.add_argument("--base-config", default=None, help="the hand-set config (default configs/shield.yaml)")
    tu.add_argument(
        "--storage",
        default=None,
        help="an Optuna storage URL (sqlite:///FILE); default RUN_DIR/study.journal",
    )
    tu.add_argument("--parallel", type=int, default=1, help="trials evaluated at once (default 1)")
    tu.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0)")
    tu.add_argument(
        "--choose",
        choices=("safety_first", "balanced"),
        default="safety_first",
        help="rule picking the chosen point of the front (default safety_first)",
    )
    tu.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    _backend_args(tu)
    tu.add_argument("--new", action="store_true", help="move an existing study folder aside")
    tu.add_argument("--no-progress", action="store_true", help="no progress bar")
    tu.set_defaults(func=_cmd_tune)


def _add_report(sub: argparse._SubParsersAction) -> None:
    """The ``report`` subcommand."""
    rp = sub.add_parser("report", help="write the Markdown report of an evaluation run")
    rp.add_argument("run_dir", help="an evaluation run folder (with episodes.csv or parts/)")
    rp.set_defaults(func=_cmd_report)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cri-shield``."""
    p = argparse.ArgumentParser(prog="cri-shield", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    _add_risk(sub)
    _add_rollout(sub)
    _add_train(sub)
    _add_evaluate(sub)
    _add_tune(sub)
    _add_report(sub)
    _add_falsify(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cri-shield`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:  # bad input: one clear line
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
