"""Who keeps the ego slow: the shield's bound or the policy's own command.

Analysis (:mod:`agents.study.stops`): every scenario of the chosen highway-env families and split
runs unshielded and under the chosen shielded conditions; each episode's simulation frames below
2 m/s are split into those a safety bound of the shield changed the policy's acceleration in,
those a comfort bound changed it in, and those under the policy's own command. A second table
keeps the scenarios where a shielded condition timed out and the baseline completed its route
(printed, and written to ``--out`` if given):

    python scripts/stop_attribution.py --families roundabout,intersection --split calibration \
        --seeds-per-cell 27 --jobs 2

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
    ap.add_argument(
        "--conditions", default="cri_paper", help="comma-separated shielded conditions (plain policy)"
    )
    add_analysis_arguments(ap, ROOT / "configs" / "shield.yaml", "write the tables (Markdown) here")
    return ap


def _check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> tuple[list[Scenario], list[str]]:
    """The scenarios and the shielded conditions (a bad option: one line, exit 2)."""
    from agents.study.suite_args import analysis_suite_from_args, shielded_conditions
    from envs.suite import parse_names

    scenarios = analysis_suite_from_args(ap, args)
    try:
        conditions = parse_names(args.conditions, shielded_conditions(), "shielded condition")
    except ValueError as exc:
        ap.error(f"--conditions: {exc}")
    if not conditions:
        ap.error("--conditions: name at least one shielded condition")
    return scenarios, list(conditions)


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = _parser()
    args = ap.parse_args(argv)
    scenarios, conditions = _check(ap, args)

    from agents.fsutil import atomic_write_text
    from agents.study.stops import evaluate, stop_table

    t0 = time.time()
    counts = evaluate(scenarios, ["baseline", *conditions], args.config, args.jobs)
    command = "python scripts/stop_attribution.py " + " ".join(sys.argv[1:] if argv is None else argv)
    text = "\n".join(
        [
            f"# Who keeps the ego slow ({args.split} split)",
            "",
            f"`{command}` ({len(scenarios)} scenarios, {time.time() - t0:.0f} s). A frame is slow when "
            "the ego starts it below 2 m/s; shares are of the slow frames (`agents/study/stops.py`).",
            "",
            stop_table(counts),
            "",
        ]
    )
    if args.out is not None:
        atomic_write_text(args.out, text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
