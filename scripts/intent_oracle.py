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
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from envs.suite import Scenario

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
warnings.filterwarnings("ignore")


def _parser() -> argparse.ArgumentParser:
    from agents.study.suite_args import add_analysis_arguments, add_suite_arguments

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_suite_arguments(ap, families="intersection,roundabout", split="calibration", seeds_per_cell=9)
    ap.add_argument("--condition", default="cri_paper", help="a shielded condition of the study")
    add_analysis_arguments(ap, ROOT / "configs" / "shield.yaml", "write the table (Markdown) here")
    return ap


def _check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> list[Scenario]:
    """The scenarios (a bad option: one line, exit 2)."""
    from agents.study.suite_args import analysis_suite_from_args, shielded_conditions

    scenarios = analysis_suite_from_args(ap, args)
    if args.condition not in shielded_conditions():
        ap.error(f"--condition: {args.condition!r} is not a shielded condition with the plain policy")
    return scenarios


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = _parser()
    args = ap.parse_args(argv)
    scenarios = _check(ap, args)

    from agents.fsutil import atomic_write_text
    from agents.study.intent_oracle import evaluate, table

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
