"""Benchmark of the CRI core: single-scene latency and batched throughput, fast path and numpy.

Prints, for 1, 10, 20, 32, 50 and 200 objects and two kinds of scene (highway-like traffic, and
random headings, where the crossing-envelope branch runs), the latency of one full assessment
of an already validated scene on each path: the compiled kernel of ``shield.cri.fast`` (numba;
``shield.cri.assess`` uses it up to ``fast.MAX_OBJECTS`` objects, here it is called directly at every
size) and the numpy reference (``CRI_SHIELD_NO_NUMBA=1``). Each figure is min / median / max over
``--runs`` runs, each run the median over blocks of 50 calls; the runs interleave the paths so
that machine load hits both. Then the batched throughput (objects per second) of
``shield.assess_batch`` for B scenes of 16 objects on both paths (and the kernel on ``--threads``
threads, ``assess_batch(..., threads=k)``, where numba runs), the start-up cost in a fresh
process (``import shield``, and the first assessment, which imports numba and loads the cached
kernel), with ``--python`` the same kernel run as plain Python (the "scalar path"), and with
``--scene`` the scene extraction from highway-v0 with 20, 50 and 200 vehicles, with the
provider's spatial cut and without.

Usage:
    python scripts/bench_cri.py [--repeats 2000] [--runs 3] [--batch 1024] [--threads 2]
        [--ttc-mode paper] [--python] [--scene]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from shield import CRIParams, Ego, Objects, Road, Scene, SceneBatch, assess, assess_batch
from shield.cri import fast

SIZES = (1, 10, 20, 32, 50, 200)
KINDS = ("highway", "random")


def make_objects(rng: np.random.Generator, n: int, kind: str) -> Objects:
    if kind == "highway":
        return Objects(
            rng.uniform(-80, 80, n),
            rng.choice([-4.0, 0.0, 4.0, 8.0], n),
            rng.normal(0, 0.05, n),
            rng.uniform(15, 30, n),
            rng.normal(0, 0.5, n),
            np.full(n, 5.0),
            np.full(n, 2.0),
        )
    return Objects(
        rng.uniform(-40, 40, n),
        rng.uniform(-40, 40, n),
        rng.uniform(-np.pi, np.pi, n),
        rng.uniform(-15, 15, n),
        rng.uniform(-15, 15, n),
        np.full(n, 5.0),
        np.full(n, 2.0),
    )


def median_latency(call: Callable[[], object], repeats: int, block: int = 50) -> float:
    """Median over blocks of ``block`` calls of the mean time per call [s]."""
    for _ in range(min(block, repeats)):
        call()  # warm up
    times = []
    for _ in range(max(repeats // block, 1)):
        t0 = time.perf_counter()
        for _ in range(block):
            call()
        times.append((time.perf_counter() - t0) / block)
    return statistics.median(times)


def spread(values: list[float], scale: float = 1e6, fmt: str = "{:.1f}") -> str:
    """'min / median / max' of the values times ``scale``."""
    v = sorted(x * scale for x in values)
    return " / ".join(fmt.format(x) for x in (v[0], statistics.median(v), v[-1]))


def max_difference(a, b) -> float:
    """Largest absolute difference over the float fields of two assessments."""
    worst = 0.0
    for name in ("f_orientation", "f_lon", "f_lat", "cri_objects", "d_rss", "gap_lon", "sectors"):
        worst = max(worst, float(np.max(np.abs(getattr(a, name) - getattr(b, name)), initial=0.0)))
    return max(worst, abs(float(np.max(a.cri)) - float(np.max(b.cri))))


def startup_cost() -> dict:
    """``import shield`` and the first assessment in a fresh process [s]."""
    code = (
        "import json, time; t0 = time.perf_counter(); import shield; t1 = time.perf_counter(); "
        "shield.assess(shield.Scene(shield.Ego(0, 0, 0, 1), shield.Road(30, 3))); "
        "t2 = time.perf_counter(); from shield.cri import fast; "
        "print(json.dumps(dict(imp=t1 - t0, first=t2 - t1, backend=fast.active_backend().value)))"
    )
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def python_scalar_rows(scenes: dict, params: CRIParams, repeats: int) -> list[str]:
    """The kernel as plain Python (before numba replaces it), at each size, highway scenes."""
    if fast._single is not fast.PYTHON_KERNELS["_single"]:
        return ["  (skipped: the kernel is already compiled in this process)"]
    rows = []
    for n in SIZES:
        s = scenes[n, "highway"]
        t = median_latency(lambda s=s: fast.kernel_single(s, params), max(repeats // 20, 10), block=10)
        rows.append(f"  python kernel, {n:>4} objects: {t * 1e6:9.1f} us")
    return rows


def scene_rows(runs: int) -> list[str]:
    """highway_scene on highway-v0 with 20, 50 and 200 vehicles, with the spatial cut and without."""
    import warnings

    import gymnasium as gym
    import highway_env  # noqa: F401

    from envs.highway.provider import DEFAULT_REACH_M, highway_scene

    warnings.filterwarnings("ignore")
    rows = []
    for count in (20, 50, 200):
        env = gym.make("highway-v0", config={"vehicles_count": count})
        env.reset(seed=0)
        env.step(1)
        cut = {"cut": [], "all": []}
        for _ in range(runs):  # interleaved
            cut["cut"].append(median_latency(lambda env=env: highway_scene(env), 500))
            cut["all"].append(median_latency(lambda env=env: highway_scene(env, reach_m=None), 500))
        kept = len(highway_scene(env).objects)
        rows.append(
            f"  {count:>4} vehicles ({kept:>3} within {DEFAULT_REACH_M} m): with the cut "
            f"{spread(cut['cut'])} us, without {spread(cut['all'])} us"
        )
        env.close()
    return rows


def batch_throughput(batch: SceneBatch, params: CRIParams, reps: int, threads: int = 1) -> float:
    """Median time of one ``assess_batch`` call [s] (on ``threads`` threads)."""
    assess_batch(batch, params, threads=threads)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        assess_batch(batch, params, threads=threads)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2000, help="calls per latency figure")
    ap.add_argument("--runs", type=int, default=3, help="runs; each figure is min/median/max over them")
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2, help="threads of the threaded batch row (>= 2)")
    ap.add_argument("--objects-per-scene", type=int, default=16)
    ap.add_argument("--ttc-mode", default="paper", choices=("paper", "extent", "conflict"))
    ap.add_argument("--python", action="store_true", help="also time the kernel as plain Python")
    ap.add_argument(
        "--scene", action="store_true", help="also time highway_scene on highway-v0 (20-200 vehicles)"
    )
    return ap.parse_args()


def timed_paths(params: CRIParams) -> dict[str, Callable[[Scene], object]]:
    """The paths to time: the compiled kernel ("fast", where numba is active) and "numpy"."""
    fast.set_backend("auto")
    paths: dict[str, Callable[[Scene], object]] = {"numpy": lambda s: assess(s, params)}
    if fast.active_backend() is fast.Backend.NUMBA:
        paths = {"fast": lambda s: fast.kernel_single(s, params), **paths}
    return paths


def latency_runs(scenes: dict, paths: dict, runs: int, repeats: int) -> dict:
    """Per scene and path, one median latency per run [s]; the runs interleave the paths."""
    lat: dict = {key: {p: [] for p in paths} for key in scenes}
    for _ in range(runs):
        for key, s in scenes.items():
            for name, call in paths.items():
                with fast.use_backend("numpy" if name == "numpy" else "auto"):
                    lat[key][name].append(median_latency(lambda s=s, call=call: call(s), repeats))
    return lat


def print_latency_table(scenes: dict, paths: dict, lat: dict, params: CRIParams) -> None:
    """One row per size: each path and kind, the numpy/fast ratio, then the largest |fast - numpy|."""
    cols = [(p, k) for p in paths for k in KINDS]
    print(
        f"{'objects':>7}"
        + "".join(f" {p + ' ' + k:>22}" for p, k in cols)
        + ("   numpy/fast" if len(paths) > 1 else "")
    )
    worst = 0.0
    for n in SIZES:
        row = f"{n:>7}" + "".join(f" {spread(lat[n, k][p]):>22}" for p, k in cols)
        if "fast" in paths:
            ratio = statistics.median(lat[n, "highway"]["numpy"]) / statistics.median(
                lat[n, "highway"]["fast"]
            )
            row += f"   {ratio:10.1f}"
            for k in KINDS:
                with fast.use_backend("numpy"):
                    ref = assess(scenes[n, k], params)
                worst = max(worst, max_difference(fast.kernel_single(scenes[n, k], params), ref))
        print(row)
    if "fast" in paths:
        print(f"largest |fast - numpy| over the fields of these scenes: {worst:.1e}")


def print_batch_throughput(
    rng: np.random.Generator, road: Road, paths: dict, params: CRIParams, args: argparse.Namespace
) -> None:
    """``assess_batch`` on ``--batch`` scenes of ``--objects-per-scene`` objects, on each path."""
    b, m = args.batch, args.objects_per_scene
    batch_scenes = [
        Scene(Ego(0.0, 0.0, rng.uniform(-3, 3), rng.uniform(0, 30)), road, make_objects(rng, m, KINDS[i % 2]))
        for i in range(b)
    ]
    batch = SceneBatch.from_scenes(batch_scenes)
    reps = max(5, args.repeats // 100)
    rows = {name: (name, 1) for name in paths}
    if "fast" in paths:
        threaded = f"fast, {args.threads} threads"
        rows = {"fast": ("fast", 1), threaded: ("fast", args.threads), "numpy": ("numpy", 1)}
    thr: dict[str, list[float]] = {label: [] for label in rows}
    for _ in range(args.runs):  # the rows interleaved
        for label, (name, threads) in rows.items():
            with fast.use_backend("numpy" if name == "numpy" else "auto"):
                thr[label].append(batch_throughput(batch, params, reps, threads))
    print(f"\nbatched: B={b} scenes x N={m} objects, min / median / max over {args.runs} runs")
    for name, times in thr.items():
        rates = [b * m / t for t in times]
        print(
            f"  {name:>16}: {spread(times, 1e3, '{:.2f}')} ms per batch, "
            f"{spread(rates, 1e-6, '{:.2f}')} M objects/s"
        )


def main() -> None:
    args = parse_args()
    if args.threads < 2:
        print(f"error: --threads must be >= 2, got {args.threads}", file=sys.stderr)
        sys.exit(2)
    params = CRIParams(ttc_mode=args.ttc_mode)
    rng = np.random.default_rng(0)
    ego, road = Ego(0.0, 0.0, 0.0, 25.0), Road(30.0, 4, 4.0)
    scenes = {(n, k): Scene(ego, road, make_objects(rng, n, k)) for n in SIZES for k in KINDS}

    start = startup_cost()
    python_rows = python_scalar_rows(scenes, params, args.repeats) if args.python else []
    paths = timed_paths(params)
    print(f"CRI core benchmark (ttc_mode={args.ttc_mode}); fast path: {fast.backend_reason()}")
    imp, first = start["imp"], start["first"]
    print(f"start-up (fresh process): import shield {imp:.3f} s, first assessment {first:.3f} s")
    print(
        f"one assessment [us], min / median / max over {args.runs} runs (each the median over blocks of 50)"
    )
    lat = latency_runs(scenes, paths, args.runs, args.repeats)
    print_latency_table(scenes, paths, lat, params)
    print_batch_throughput(rng, road, paths, params, args)
    if python_rows:
        print("\nthe kernel as plain Python (no numba), highway scenes, median:")
        print("\n".join(python_rows))
    if args.scene:
        print(f"\nscene extraction (highway_scene), min / median / max over {args.runs} runs:")
        print("\n".join(scene_rows(args.runs)))


if __name__ == "__main__":
    main()
