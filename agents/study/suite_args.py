"""The suite's command-line options, shared by the scripts that run scenarios of it.

:func:`add_suite_arguments` adds ``--families``, ``--levels``, ``--split``, ``--seeds-per-cell``
and ``--base-seed``; :func:`suite_from_args` checks them (a bad one: the parser's one-line
error, exit 2) and builds the scenarios (:func:`envs.suite.build_suite`). The analyses that rerun
the study's episodes under a shield YAML (``scripts/intent_oracle.py``,
``scripts/stop_attribution.py``) add ``--config``, ``--jobs`` and ``--out`` with
:func:`add_analysis_arguments` and check them with :func:`analysis_suite_from_args`;
:func:`shielded_conditions` names the conditions they accept.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from envs.suite import FAMILIES, LEVELS, SEEDS_PER_CELL, Scenario, build_suite, parse_names


def add_suite_arguments(
    ap: argparse.ArgumentParser,
    families: str = ",".join(FAMILIES),
    split: str = "evaluation",
    seeds_per_cell: int = SEEDS_PER_CELL,
) -> None:
    """Add the suite's options to ``ap`` with these defaults."""
    ap.add_argument("--families", default=families, help=f"comma-separated families (default {families})")
    ap.add_argument("--levels", default=None, help="comma-separated visibility levels (default all)")
    ap.add_argument("--split", default=split, choices=("evaluation", "calibration"))
    ap.add_argument("--seeds-per-cell", type=int, default=seeds_per_cell)
    ap.add_argument("--base-seed", type=int, default=0)


def suite_from_args(ap: argparse.ArgumentParser, args: argparse.Namespace) -> list[Scenario]:
    """The scenarios the options name; a bad option is ``ap.error`` (one line, exit 2)."""
    try:
        families = parse_names(args.families, tuple(FAMILIES), "family")
        levels = parse_names(args.levels, LEVELS, "level")
    except ValueError as exc:
        ap.error(str(exc))
    if args.seeds_per_cell < 1:
        ap.error(f"--seeds-per-cell must be >= 1, got {args.seeds_per_cell}")
    return build_suite(args.base_seed, args.seeds_per_cell, families, levels, args.split)


def add_analysis_arguments(ap: argparse.ArgumentParser, config: Path, out_help: str) -> None:
    """Add ``--config`` (default ``config``), ``--jobs`` and ``--out`` (help ``out_help``) to ``ap``."""
    ap.add_argument("--config", type=Path, default=config, help="shield YAML")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help=out_help)


def analysis_suite_from_args(ap: argparse.ArgumentParser, args: argparse.Namespace) -> list[Scenario]:
    """:func:`suite_from_args`, then ``--jobs`` and ``--config`` checked (one line, exit 2)."""
    scenarios = suite_from_args(ap, args)
    if args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    if not args.config.is_file():
        ap.error(f"--config: no file {str(args.config)!r}")
    return scenarios


def shielded_conditions() -> tuple[str, ...]:
    """The study's conditions that shield the plain policy (every plain-policy one but the baseline)."""
    from agents.study.conditions import CONDITIONS

    return tuple(n for n, c in CONDITIONS.items() if c.policy == "plain" and n != "baseline")
