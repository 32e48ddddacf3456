"""The ``cri-shield`` command line.

Subcommands:
    risk FILE      Assess JSON scenes (one JSON document, or JSON Lines) and print one JSON
                   result a line. Bad scenes: a one-line error on stderr naming the field and
                   the line, exit status 2.
    rollout        Run a short highway-env rollout and print the CRI and the dominant
                   direction each step.
    train CONFIG   Train PPO from a YAML config (resumes from the newest checkpoint).
    evaluate       The shielded-versus-unshielded study; resumes a run folder with the same
                   settings only, retries failed episodes.
    report RUN_DIR The Markdown report, statistics and figures of a run.

Bad input anywhere is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence


def _cmd_risk(args: argparse.Namespace) -> int:
    from shield.io import assess_json_line
    from shield.params import CRIParams
    from shield.scene import SceneError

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

    from envs.providers import HIGHWAY_SECTOR_NAMES, highway_scene
    from shield.assess import assess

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
        where = "none" if d < 0 else (names[d] if names and len(names) == len(a.sectors) else str(d))
        print(f"{t:>4} {env.unwrapped.vehicle.speed:>6.2f} {a.cri:>7.4f} {a.r_max:>7.4f}  {where}")
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            print(f"# episode ended after {t + 1} steps")
            break
    env.close()
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from agents.train import load_train_config, train

    cfg = load_train_config(args.config)
    if args.steps is not None:
        from dataclasses import replace

        cfg = replace(cfg, total_timesteps=args.steps)
    out = args.out or f"runs/train/{cfg.name}"
    path = train(cfg, out, progress=not args.no_progress)
    print(f"policy and manifest in {path}")
    return 0


def _split_list(text: str | None, what: str) -> list[str] | None:
    if text is None:
        return None
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise ValueError(f"--{what}: empty list")
    return items


def _cmd_evaluate(args: argparse.Namespace) -> int:
    import time as _time

    from agents.evaluate import CONDITIONS, plan_run, run_plan
    from agents.report import build, short_table, write_report
    from envs.suite import FAMILIES, LEVELS, SEEDS_PER_CELL, build_suite

    seeds = args.seeds_per_cell if args.seeds_per_cell is not None else (SEEDS_PER_CELL if args.full else 2)
    fams = tuple(_split_list(args.families, "families") or FAMILIES)
    conds = _split_list(args.conditions, "conditions") or list(CONDITIONS)
    scenarios = build_suite(args.base_seed, seeds, fams, LEVELS, split=args.split)
    run = args.run_dir or f"runs/eval/{'full' if args.full else 'quick'}"
    suite = {"split": args.split, "base_seed": args.base_seed, "seeds_per_cell": seeds,
             "families": list(fams), "levels": list(LEVELS)}  # fmt: skip
    # everything is validated (and the folder's settings checked) before anything is written
    plan = plan_run(run, scenarios, conds, models=args.models, shield_config=args.shield_config,
                    suite=suite, new=args.new)  # fmt: skip
    kind = "full suite" if args.full else "quick subset (use --full for all 216 scenarios)"
    print(f"# {len(scenarios)} scenarios ({kind}), {len(conds)} conditions, {args.jobs} workers -> {run}")
    print(plan.describe())
    t0 = _time.time()
    run_plan(plan, jobs=args.jobs, progress=not args.no_progress,
             argv=sys.argv[1:] if args.argv is None else args.argv)  # fmt: skip
    report = write_report(run)
    print(short_table(build(run)))
    print(f"# {_time.time() - t0:.0f} s; report: {report}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from agents.report import build, short_table, write_report

    report = write_report(args.run_dir)
    print(short_table(build(args.run_dir)))
    print(f"# report: {report}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cri-shield``."""
    p = argparse.ArgumentParser(prog="cri-shield", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("risk", help="assess JSON scenes, print one JSON result a line")
    r.add_argument("file", help="a JSON scene or JSON Lines file ('-' for stdin)")
    r.add_argument(
        "--ttc-mode",
        choices=("paper", "extent", "conflict"),
        default=None,
        help="TTC variant (default: the paper's, or the scene's params)",
    )
    r.set_defaults(func=_cmd_risk)

    ro = sub.add_parser("rollout", help="short highway-env rollout printing the CRI per step")
    ro.add_argument("--env", default="highway-fast-v0", help="a gymnasium env id (default highway-fast-v0)")
    ro.add_argument("--steps", type=int, default=15, help="steps to run, >= 1 (default 15)")
    ro.add_argument("--seed", type=int, default=0, help="seed of the reset and the random actions")
    ro.set_defaults(func=_cmd_rollout)

    t = sub.add_parser("train", help="train PPO from a YAML config (resumes if interrupted)")
    t.add_argument("config", help="a configs/train_*.yaml file")
    t.add_argument("--out", default=None, help="run directory (default runs/train/NAME)")
    t.add_argument("--steps", type=int, default=None, help="override total_timesteps")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=_cmd_train)

    from agents.evaluate import CONDITIONS
    from envs.suite import FAMILIES

    e = sub.add_parser(
        "evaluate",
        help="shielded vs unshielded study on the scenario suite",
        description="The study. A run folder resumes only with the same settings "
        "(RUN_DIR/settings.json); episodes that failed are run again.",
    )
    e.add_argument("--full", action="store_true", help="all 216 scenarios (default: a quick subset)")
    e.add_argument("--run-dir", default=None, help="output folder (default runs/eval/quick|full)")
    e.add_argument(
        "--seeds-per-cell",
        type=int,
        default=None,
        help="seeds per (family, visibility) (default 2, or 9 with --full)",
    )
    e.add_argument("--base-seed", type=int, default=0, help="base seed of the suite (default 0)")
    e.add_argument("--split", choices=("evaluation", "calibration"), default="evaluation",
                   help="scenario seeds: evaluation (default) or the disjoint calibration split")  # fmt: skip
    e.add_argument("--families", default=None,
                   help=f"comma-separated subset of: {','.join(FAMILIES)} (default all)")  # fmt: skip
    e.add_argument("--conditions", default=None,
                   help=f"comma-separated subset of: {','.join(CONDITIONS)} (default all)")  # fmt: skip
    e.add_argument("--jobs", type=int, default=2, help="worker processes")
    e.add_argument("--models", default=None, help="models folder (default: the shipped models/)")
    e.add_argument("--shield-config", default=None, help="shield YAML (default configs/shield.yaml)")
    e.add_argument("--new", action="store_true",
                   help="start afresh: move an existing run folder aside (RUN_DIR.old-<time>)")  # fmt: skip
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.set_defaults(func=_cmd_evaluate, argv=None)

    rp = sub.add_parser("report", help="write the Markdown report of an evaluation run")
    rp.add_argument("run_dir", help="an evaluation run folder (with episodes.csv or parts/)")
    rp.set_defaults(func=_cmd_report)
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
