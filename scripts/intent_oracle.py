"""What the hedge over the other drivers' routes costs: the shield with each car's true route.

Privileged analysis (:mod:`agents.study.intent_oracle`): every scenario of the chosen families
and split runs twice under one condition, with the shield's own prediction (every lane a car can
take next, and straight-line motion) and with each vehicle's true route only (read from the
simulator, which the shield may never do). The table (printed, and written to ``--out`` if
given) counts collided scenarios, route timeouts and distance both ways:

    python scripts/intent_oracle.py --families intersection --split calibration --seeds-per-cell 27 --jobs 2

Exit 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
warnings.filterwarnings("ignore")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="intersection,roundabout", help="comma-separated families")
    ap.add_argument("--levels", default=None, help="comma-separated visibility levels (default all)")
    ap.add_argument("--split", default="calibration", choices=("evaluation", "calibration"))
    ap.add_argument("--seeds-per-cell", type=int, default=9)
    ap.add_argument("--base-seed", type=int, default=0)
    ap.add_argument("--condition", default="cri_paper", help="a shielded condition of the study")
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "shield.yaml", help="shield YAML")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="write the table (Markdown) here")
    return ap


def _check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> tuple[list[str], list[str] | None]:
    from agents.study.conditions import CONDITIONS
    from envs.suite import FAMILIES, LEVELS

    families = [f for f in args.families.split(",") if f]
    for f in families:
        if f not in FAMILIES:
            ap.error(f"--families: unknown family {f!r}; known: {', '.join(FAMILIES)}")
    levels = [v for v in args.levels.split(",") if v] if args.levels else None
    for v in levels or []:
        if v not in LEVELS:
            ap.error(f"--levels: unknown level {v!r}; known: {', '.join(LEVELS)}")
    for name in ("seeds_per_cell", "jobs"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    cond = CONDITIONS.get(args.condition)
    if cond is None or cond.policy != "plain" or args.condition == "baseline":
        ap.error(f"--condition: {args.condition!r} is not a shielded condition with the plain policy")
    if not args.config.is_file():
        ap.error(f"--config: no file {str(args.config)!r}")
    return families, levels


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = _parser()
    args = ap.parse_args(argv)
    families, levels = _check(ap, args)

    from agents.fsutil import atomic_write_text
    from agents.study.intent_oracle import evaluate, table
    from envs.suite import build_suite

    scenarios = build_suite(
        args.base_seed, args.seeds_per_cell, tuple(families), tuple(levels) if levels else None, args.split
    )
    t0 = time.time()
    pairs = evaluate(scenarios, args.condition, args.config, args.jobs)
    command = "python scripts/intent_oracle.py " + " ".join(sys.argv[1:] if argv is None else argv)
    text = "\n".join(
        [
            f"# `{args.condition}` with its own prediction and with the true routes ({args.split} split)",
            "",
            f"`{command}` ({len(scenarios)} scenarios, {time.time() - t0:.0f} s)",
            "",
            table(pairs),
            "",
        ]
    )
    if args.out is not None:
        atomic_write_text(args.out, text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
