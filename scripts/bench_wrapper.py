"""Overhead of the full CRI wrapper stack relative to the plain env's step time.

Runs highway-fast-v0 plain and with CRIShield -> CRIReward -> CRIObservation, on the same
seeds with the same action sequence, interleaving the two so that machine load hits both,
and prints the mean step times, the ratio, and the time of each CRI component (scene
extraction, assessment, mode and adaptation, observation features) measured on the same states.

Usage:
    python scripts/bench_wrapper.py [--steps 300] [--env highway-fast-v0]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="highway-fast-v0")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from envs.factory import make_env
    from envs.providers import highway_scene
    from shield import assess
    from shield.modes import ShieldDecider

    plain = make_env(args.env, monitor=False)
    full = make_env(args.env, shield=True, reward=True, observation=True, monitor=False)
    rng = np.random.default_rng(args.seed)
    actions = rng.integers(0, plain.action_space.n, size=args.steps)
    t_plain = t_full = 0.0
    seeds = [args.seed, args.seed]
    plain.reset(seed=seeds[0])
    full.reset(seed=seeds[1])
    for a in actions:
        for name, env in (("plain", plain), ("full", full)):
            t0 = time.perf_counter()
            _, _, te, tr, _ = env.step(int(a))
            dt = time.perf_counter() - t0
            if name == "plain":
                t_plain += dt
            else:
                t_full += dt
            if te or tr:
                env.reset(seed=int(rng.integers(1 << 30)))

    # component timings on states of the plain env
    shield_env = full
    while not hasattr(shield_env, "shield"):
        shield_env = shield_env.env
    ctx_fn = shield_env.actions.context
    decider = ShieldDecider()
    t_scene = t_assess = t_decide = t_ctx = 0.0
    plain.reset(seed=args.seed)
    n = 0
    for a in actions[:100]:
        t0 = time.perf_counter()
        scene = highway_scene(plain)
        t1 = time.perf_counter()
        ass = assess(scene)
        t2 = time.perf_counter()
        ctx = ctx_fn(plain)
        t3 = time.perf_counter()
        decider.decide(int(a), ass, ctx, ego_speed=scene.ego.speed, scene=scene)
        t4 = time.perf_counter()
        t_scene, t_assess, t_ctx, t_decide = (
            t_scene + t1 - t0,
            t_assess + t2 - t1,
            t_ctx + t3 - t2,
            t_decide + t4 - t3,
        )
        n += 1
        _, _, te, tr, _ = plain.step(int(a))
        if te or tr:
            plain.reset(seed=int(rng.integers(1 << 30)))

    k = len(actions)
    print(f"{args.env}, {k} steps each, interleaved")
    print(f"plain env step:        {t_plain / k * 1e3:8.3f} ms")
    print(f"with CRI stack:        {t_full / k * 1e3:8.3f} ms")
    print(f"overhead ratio:        {(t_full - t_plain) / t_plain * 100:8.2f} %")
    print("components (mean per decision):")
    print(f"  scene extraction     {t_scene / n * 1e6:8.1f} us")
    print(f"  CRI assessment       {t_assess / n * 1e6:8.1f} us")
    print(f"  action context       {t_ctx / n * 1e6:8.1f} us")
    print(f"  mode + adaptation    {t_decide / n * 1e6:8.1f} us")
    total = (t_scene + t_assess + t_ctx + t_decide) / n
    print(
        f"  sum                  {total * 1e6:8.1f} us = {total / (t_plain / k) * 100:.2f} % of a plain step"
    )


if __name__ == "__main__":
    main()
