r"""Scale of the study: the same subset at 1 and 2 workers, local pool and Ray, in one run.

For each backend and worker count the same scenarios and conditions run into a fresh run folder;
measured: the backend's start (spawning the pool / starting a local Ray), the run itself (every
episode, rows written by the driver), the speed-up of each backend's run at N workers over its
own run at 1, and each backend's own cost per work unit (no-op units, after a warm-up). The rows
of every run are compared (all columns but ``wall_s``): they must be identical. Writes
``OUT/scale.json`` and ``OUT/scale.md`` (and prints the table).

Usage:
    python scripts/bench_scale.py --out results/scale              # 24 scenarios x 2 conditions
    python scripts/bench_scale.py --families highway --seeds-per-cell 1 --conditions baseline \
        --workers 1,2 --backends local --out /tmp/scale            # a smoke run
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _rows(run: Path) -> dict:
    with open(run / "episodes.csv", newline="", encoding="utf-8") as f:
        return {
            (r["condition"], r["scenario_id"]): {k: v for k, v in r.items() if k != "wall_s"}
            for r in csv.DictReader(f)
        }


def _one(kind: str, workers: int, scenarios: list, conds: list[str], tmp: Path, unit_size: int) -> dict:
    from agents.backends import make_backend, overhead_per_unit
    from agents.study.evaluate import run_plan
    from agents.study.plan import plan_run

    run = tmp / f"{kind}_{workers}"
    plan = plan_run(run, scenarios, conds)
    t0 = time.perf_counter()
    with make_backend(kind, workers) as backend:
        t1 = time.perf_counter()
        run_plan(plan, backend=backend, progress=False, unit_size=unit_size)
        t2 = time.perf_counter()
        per_unit = overhead_per_unit(backend, n=200)
    return {
        "backend": kind,
        "workers": workers,
        "episodes": plan.pending,
        "units": len(plan.units(unit_size)),
        "start_s": round(t1 - t0, 2),
        "run_s": round(t2 - t1, 2),
        "noop_unit_ms": round(per_unit * 1000, 3),
        "rows": _rows(run),
    }


def _markdown(results: list[dict], meta: dict) -> str:
    base = {r["backend"]: r["run_s"] for r in results if r["workers"] == 1}
    lines = [
        f"# Study scale: {meta['episodes']} episodes ({meta['scenarios']} scenarios x "
        f"{len(meta['conditions'])} conditions), units of {meta['unit_size']} episodes, {meta['machine']}",
        "",
        "| backend | workers | start [s] | run [s] | speed-up | episodes/s | no-op unit [ms] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        sp = base[r["backend"]] / r["run_s"] if r["backend"] in base else float("nan")
        lines.append(
            f"| {r['backend']} | {r['workers']} | {r['start_s']:.2f} | {r['run_s']:.1f} | "
            f"{sp:.2f}x | {r['episodes'] / r['run_s']:.2f} | {r['noop_unit_ms']:.2f} |"
        )
    lines += ["", f"Rows identical across all runs (every column but wall_s): {meta['identical']}."]
    for w, extra in meta.get("ray_extra_per_unit_ms", {}).items():
        lines.append(f"Ray's run against the local pool's at {w} workers: {extra:+.1f} ms per work unit.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from envs.suite import FAMILIES, LEVELS, build_suite

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", default=",".join(FAMILIES))
    p.add_argument("--seeds-per-cell", type=int, default=1)
    p.add_argument("--conditions", default="baseline,cri_paper")
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts (the first is the base)")
    p.add_argument("--backends", default="local,ray")
    p.add_argument("--unit-size", type=int, default=4)
    p.add_argument("--out", default="runs/scale")
    a = p.parse_args(argv)
    try:
        workers = [int(x) for x in a.workers.split(",")]
        scenarios = build_suite(0, a.seeds_per_cell, tuple(a.families.split(",")), LEVELS)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    conds, kinds = a.conditions.split(","), a.backends.split(",")
    tmp = Path(tempfile.mkdtemp(prefix="cri_scale_"))
    try:
        results = [_one(k, w, scenarios, conds, tmp, a.unit_size) for k in kinds for w in workers]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    identical = all(r["rows"] == results[0]["rows"] for r in results)
    meta = {
        "scenarios": len(scenarios),
        "conditions": conds,
        "episodes": results[0]["episodes"],
        "unit_size": a.unit_size,
        "identical": identical,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
    }
    by = {(r["backend"], r["workers"]): r for r in results}
    meta["ray_extra_per_unit_ms"] = {
        w: round((by["ray", w]["run_s"] - by["local", w]["run_s"]) * 1000 / by["ray", w]["units"], 1)
        for w in workers
        if ("ray", w) in by and ("local", w) in by
    }
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from agents.fsutil import atomic_write_text

    table = [{k: v for k, v in r.items() if k != "rows"} for r in results]
    atomic_write_text(out / "scale.json", json.dumps({"meta": meta, "runs": table}, indent=2) + "\n")
    md = _markdown(results, meta)
    atomic_write_text(out / "scale.md", md)
    print(md, end="")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
