"""Benchmark of the CRI core: single-scene latency and batched throughput.

Prints a table: the median (over blocks of 50 calls) latency of one full assessment
(``shield.assess`` on an already validated scene) for 1, 10, 50 and 200 objects, in two
kinds of scene (highway-like traffic, and random headings, where the crossing-envelope
branch runs), and the batched throughput (objects per second) of ``shield.assess_batch``
for B scenes of 16 objects.

Usage:
    python scripts/bench_cri.py [--repeats 2000] [--batch 1024] [--ttc-mode paper]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from shield import CRIParams, Ego, Objects, Road, Scene, SceneBatch, assess, assess_batch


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


def median_latency(scene: Scene, params: CRIParams, repeats: int, block: int = 50) -> float:
    """Median over blocks of ``block`` calls of the mean time per call [s]."""
    for _ in range(block):
        assess(scene, params)  # warm up
    times = []
    for _ in range(max(repeats // block, 1)):
        t0 = time.perf_counter()
        for _ in range(block):
            assess(scene, params)
        times.append((time.perf_counter() - t0) / block)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2000)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--objects-per-scene", type=int, default=16)
    ap.add_argument("--ttc-mode", default="paper", choices=("paper", "extent", "conflict"))
    args = ap.parse_args()
    params = CRIParams(ttc_mode=args.ttc_mode)
    rng = np.random.default_rng(0)
    ego, road = Ego(0.0, 0.0, 0.0, 25.0), Road(30.0, 4, 4.0)

    print(f"CRI core benchmark (ttc_mode={args.ttc_mode}, median of {args.repeats} runs)")
    print(f"{'objects':>8} {'highway [us]':>13} {'random [us]':>12}")
    for n in (1, 10, 50, 200):
        row = [
            median_latency(Scene(ego, road, make_objects(rng, n, k)), params, args.repeats)
            for k in ("highway", "random")
        ]
        print(f"{n:>8} {row[0] * 1e6:>13.1f} {row[1] * 1e6:>12.1f}")

    b, m = args.batch, args.objects_per_scene
    scenes = [
        Scene(
            Ego(0.0, 0.0, rng.uniform(-3, 3), rng.uniform(0, 30)),
            road,
            make_objects(rng, m, "highway" if i % 2 else "random"),
        )
        for i in range(b)
    ]
    batch = SceneBatch.from_scenes(scenes)
    assess_batch(batch, params)
    reps = max(5, args.repeats // 100)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        assess_batch(batch, params)
        times.append(time.perf_counter() - t0)
    t = statistics.median(times)
    print(
        f"\nbatched: B={b} scenes x N={m} objects: {t * 1e3:.2f} ms per batch, "
        f"{b * m / t / 1e6:.2f} M objects/s, {t / b * 1e6:.2f} us per scene"
    )


if __name__ == "__main__":
    main()
