"""Which route timeouts were avoidable: a beam search over the ego's meta-actions with the true future.

For every scenario of the chosen families and split, :func:`agents.study.route_oracle.search`
looks for a collision-free way through with the simulator as the model of the future (a driver
of the family's meta-actions at its policy frequency; the shield commands more). The results go
to a resumable run folder (:mod:`agents.study.oracle_runs`); with ``--against`` the report puts
each condition's collisions and route timeouts of a study run beside them:

    python scripts/route_oracle.py --families intersection,roundabout,two_way --run-dir results/route-oracle
        --against results/prediction --jobs 2                                      (one line)

The report (``RUN_DIR/report.md``, also printed) lists per family the share of scenarios the oracle
completes; per condition and family, the timeouts in scenarios it completes (avoidable) and in
the others. Exit 2 on a bad argument or a folder of other settings, 1 when a search failed twice.
"""

from __future__ import annotations

import argparse
import os
import sys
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

DEFAULT_CONDITIONS = "baseline,cri_paper,floor,rule"


def _parser() -> argparse.ArgumentParser:
    from agents.study.suite_args import add_suite_arguments

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_suite_arguments(ap, families="intersection,roundabout,two_way")
    ap.add_argument("--beam", type=int, default=10, help="nodes kept per decision")
    ap.add_argument("--run-dir", required=True, type=Path)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--against", type=Path, default=None, help="a study run folder to compare")
    ap.add_argument("--conditions", default=DEFAULT_CONDITIONS, help="the --against run's conditions to show")
    ap.add_argument("--no-progress", action="store_true")
    return ap


def _check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> list[Scenario]:
    """The scenarios (a bad option: one line, exit 2)."""
    from agents.study.suite_args import suite_from_args

    scenarios = suite_from_args(ap, args)
    for name in ("beam", "jobs"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.against is not None and not args.against.is_dir():
        ap.error(f"--against: no run folder {str(args.against)!r}")
    return scenarios


def report(run_dir: Path, against: Path | None, conditions: Sequence[str]) -> str:
    """The report's Markdown: the oracle per family, and beside a study run's conditions."""
    from agents.study.oracle_runs import against_table, oracle_table, read_results
    from agents.study.rows import read_rows

    results = read_results(run_dir)
    parts = [f"# Route oracle: {run_dir}", "", oracle_table(results)]
    if against is not None:
        rows = [r for r in read_rows(against) if r.ok]
        parts += ["", f"Against `{against}`:", "", against_table(results, rows, conditions)]
    return "\n".join(parts) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = _parser()
    args = ap.parse_args(argv)
    scenarios = _check(ap, args)

    from tqdm import tqdm

    from agents.fsutil import atomic_write_text
    from agents.study.oracle_runs import check_folder, folder_settings, run
    from agents.study.route_oracle import OracleSettings
    from agents.study.runs import SettingsMismatch

    settings = OracleSettings(args.beam)
    try:
        check_folder(args.run_dir, folder_settings(scenarios, settings))
    except SettingsMismatch as exc:
        print(f"route_oracle: {exc}", file=sys.stderr)
        return 2
    with tqdm(total=len(scenarios), disable=args.no_progress, desc="route oracle") as bar:
        errors = run(args.run_dir, scenarios, settings, args.jobs, lambda *_: bar.update())
    conditions = [c for c in args.conditions.split(",") if c]
    text = report(args.run_dir, args.against, conditions)
    atomic_write_text(args.run_dir / "report.md", text)
    print(text, end="")
    for e in errors:
        print(f"route_oracle: failed twice: {e}", file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    raise SystemExit(main())
