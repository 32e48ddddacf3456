"""The suite's command-line options, shared by the scripts that run scenarios of it.

:func:`add_suite_arguments` adds ``--families``, ``--levels``, ``--split``, ``--seeds-per-cell``
and ``--base-seed``; :func:`suite_from_args` checks them (a bad one: the parser's one-line
error, exit 2) and builds the scenarios (:func:`envs.suite.build_suite`).
"""

from __future__ import annotations

import argparse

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
