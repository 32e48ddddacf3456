r"""Calibrate shield thresholds on the calibration split (never on the evaluation suite).

Evaluates the CRI shield condition(s) for each candidate setting (overrides of
``configs/shield.yaml``) on calibration seeds, next to the unshielded baseline, and prints
collisions per route, composed score, mean absolute jerk and distance per candidate. The
baseline runs once (``OUT/baseline``); each candidate has its own run folder (``OUT/<setting>``,
its config ``OUT/<setting>.yaml``), so an interrupted calibration resumes, and a rerun with other
families or seeds stops with one line (use another ``--out``).

Usage:
    python scripts/calibrate.py --families highway,intersection --seeds-per-cell 3 \\
        --grid '{"decay": [0.6, 0.7], "neutral_cri": [0.25, 0.3]}'
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _table(rows: dict) -> dict:
    from agents.report.build import aggregate

    return aggregate(list(rows.values()))


def _candidates(grid_json: str, cri_grid_json: str) -> list[tuple[str, dict]]:
    """Every combination of the grids' values as (name, config): ``configs/shield.yaml`` overridden.

    Each candidate's config is validated here, so a bad value stops the calibration up front.
    """
    from shield.wrappers.config import shield_config_from_dict

    base_cfg = yaml.safe_load((ROOT / "configs" / "shield.yaml").read_text())
    try:
        grid, cri_grid = json.loads(grid_json), json.loads(cri_grid_json)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--grid / --cri-grid: invalid JSON ({exc.msg})") from None
    keys = [("shield", k) for k in grid] + [("cri", k) for k in cri_grid]
    values = [grid[k] for k in grid] + [cri_grid[k] for k in cri_grid]
    if not all(isinstance(v, list) and v for v in values):
        raise ValueError("--grid / --cri-grid: each field needs a non-empty list of values")
    candidates = []
    for combo in itertools.product(*values) if values else [()]:
        cfg = json.loads(json.dumps(base_cfg))
        name = "_".join(f"{k}={v}" for (_, k), v in zip(keys, combo)) or "default"
        for (section, k), v in zip(keys, combo):
            cfg.setdefault(section, {})[k] = v
        shield_config_from_dict(cfg, where=f"candidate {name}")  # every candidate valid, up front
        candidates.append((name, cfg))
    return candidates


def _calibration_suite(families: str, seeds_per_cell: int) -> tuple[list, dict]:
    """The calibration split's scenarios of the comma-separated families, and the suite's description."""
    from envs.suite import LEVELS, build_suite

    fams = tuple(families.split(","))
    scenarios = build_suite(0, seeds_per_cell, fams, LEVELS, split="calibration")
    suite = {
        "split": "calibration",
        "base_seed": 0,
        "seeds_per_cell": seeds_per_cell,
        "families": list(fams),
        "levels": list(LEVELS),
    }
    return scenarios, suite


def _table_row(setting: str, condition: str, a: dict) -> tuple:
    """One row of the printed table from a condition's aggregate."""
    return (setting, condition, a["n"], a["cpr"], a["cs"], a["maj"], a["distance_m"], a["rt"])


def calibrate(args: argparse.Namespace) -> list[tuple]:
    """Run the baseline once and every candidate; returns the table rows."""
    from agents.fsutil import atomic_write_text
    from agents.report.build import load
    from agents.study.evaluate import evaluate

    candidates = _candidates(args.grid, args.cri_grid)
    scenarios, suite = _calibration_suite(args.families, args.seeds_per_cell)
    conds = args.conditions.split(",")
    out = Path(args.out)
    # the unshielded baseline does not depend on the shield settings: run it once, in its own
    # folder (its own settings), and compare every candidate with its rows
    evaluate(out / "baseline", scenarios, ["baseline"], jobs=args.jobs, progress=False, suite=suite)
    rows = [_table_row("(unshielded)", "baseline", _table(load(out / "baseline")["baseline"]))]
    for name, cfg in candidates:
        run = out / name
        shield_yaml = run.parent / f"{name}.yaml"  # beside the run folder: not one of its rows
        atomic_write_text(shield_yaml, yaml.safe_dump(cfg))
        evaluate(
            run, scenarios, conds, shield_config=shield_yaml, jobs=args.jobs, progress=False, suite=suite
        )
        data = load(run)
        rows += [_table_row(name, c, _table(data[c])) for c in conds]
        print(f"done {name}", flush=True)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="highway", help="comma-separated families (default highway)")
    ap.add_argument("--seeds-per-cell", type=int, default=3, help="calibration seeds per cell")
    ap.add_argument("--conditions", default="cri_paper,cri_extent", help="shielded conditions to tune")
    ap.add_argument("--grid", default="{}", help="JSON: shield field -> list of values")
    ap.add_argument("--cri-grid", default="{}", help="JSON: cri field -> list of values")
    ap.add_argument("--out", default="runs/calibration", help="output folder (one run folder per setting)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    args = ap.parse_args()
    try:
        rows = calibrate(args)
    except (ValueError, FileNotFoundError) as exc:  # bad input, or a folder of other settings
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"\n{'setting':<48}{'condition':<12}{'n':>4}{'CpR':>7}{'CS':>8}{'MAJ':>7}{'dist':>8}{'RT':>6}")
    for r in rows:
        print(f"{r[0]:<48}{r[1]:<12}{r[2]:>4}{r[3]:>7.3f}{r[4]:>8.2f}{r[5]:>7.2f}{r[6]:>8.1f}{r[7]:>6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
