r"""Calibrate shield thresholds on the calibration split (never on the evaluation suite).

Evaluates the CRI shield condition(s) for each candidate setting (overrides of
``configs/shield.yaml``) on calibration seeds, next to the unshielded baseline, and prints
collisions per route, composed score, mean absolute jerk and distance per candidate. Each
candidate's run folder is kept, so an interrupted calibration resumes.

Usage:
    python scripts/calibrate.py --families highway,intersection --seeds-per-cell 3 \\
        --grid '{"emergency_step": [6, 10], "brake_step": [3, 5]}'
"""

from __future__ import annotations

import argparse
import itertools
import json
import shutil
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from agents.evaluate import evaluate
    from agents.report import build
    from envs.suite import LEVELS, build_suite

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="highway")
    ap.add_argument("--seeds-per-cell", type=int, default=3)
    ap.add_argument("--conditions", default="cri_paper,cri_extent")
    ap.add_argument("--grid", default="{}", help="JSON: shield field -> list of values")
    ap.add_argument("--cri-grid", default="{}", help="JSON: cri field -> list of values")
    ap.add_argument("--out", default="runs/calibration")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()

    base_cfg = yaml.safe_load((ROOT / "configs" / "shield.yaml").read_text())
    grid = json.loads(args.grid)
    cri_grid = json.loads(args.cri_grid)
    keys = [("shield", k) for k in grid] + [("cri", k) for k in cri_grid]
    values = [grid[k] for k in grid] + [cri_grid[k] for k in cri_grid]
    scenarios = build_suite(0, args.seeds_per_cell, tuple(args.families.split(",")), LEVELS,
                            split="calibration")  # fmt: skip
    conds = args.conditions.split(",")
    out = Path(args.out)
    # the unshielded baseline does not depend on the shield settings: run it once, share its rows
    evaluate(out / "baseline", scenarios, ["baseline"], jobs=args.jobs, progress=False)
    rows = []
    for combo in itertools.product(*values) if values else [()]:
        cfg = json.loads(json.dumps(base_cfg))
        name = "_".join(f"{k}={v}" for (_, k), v in zip(keys, combo)) or "default"
        for (section, k), v in zip(keys, combo):
            cfg[section][k] = v
        run = out / name
        run.mkdir(parents=True, exist_ok=True)
        (run / "shield.yaml").write_text(yaml.safe_dump(cfg))
        (run / "parts").mkdir(exist_ok=True)
        for part in (out / "baseline" / "parts").glob("*.csv"):
            shutil.copyfile(part, run / "parts" / f"baseline__{part.name}")
        evaluate(run, scenarios, conds, shield_config=run / "shield.yaml", jobs=args.jobs,
                 progress=False)  # fmt: skip
        summary = build(run)
        for c in ["baseline", *conds]:
            a = summary["conditions"][c]["ALL"]
            rows.append((name, c, a["n"], a["cpr"], a["cs"], a["maj"], a["distance_m"], a["rt"]))
        print(f"done {name}", flush=True)
    print(f"\n{'setting':<48}{'condition':<12}{'n':>4}{'CpR':>7}{'CS':>8}{'MAJ':>7}{'dist':>8}{'RT':>6}")
    for r in rows:
        print(f"{r[0]:<48}{r[1]:<12}{r[2]:>4}{r[3]:>7.3f}{r[4]:>8.2f}{r[5]:>7.2f}{r[6]:>8.1f}{r[7]:>6.2f}")


if __name__ == "__main__":
    main()
