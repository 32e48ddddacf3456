"""Episode sums of the safe-RL costs (``info["cost"]``, ``info["cost_collision"]``) per seed.

Runs one episode per seed of a policy in an env wrapped with ``CRIInfo`` (unshielded) or the
CRI shield (``--shielded``) and prints, per episode, its length, the sum of ``cost`` (the CRI
of each state reached) and of ``cost_collision`` (1 on the step that ends in a collision),
then their range over the seeds: the scale a Lagrangian method's cost limit must be set on.

Usage:
    python scripts/episode_costs.py [--model models/ppo_plain_highway] [--seeds 10] [--shielded]
"""

from __future__ import annotations

import argparse
import os
import warnings

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
warnings.filterwarnings("ignore")


def run(env_id: str, model: str | None, seeds: list[int], shielded: bool) -> list[dict]:
    """One episode per seed; returns a row per episode (seed, steps, cost, cost_collision)."""
    from envs.factory import StackSpec, make_env
    from shield.filter.contracts import ShieldKind

    stack = StackSpec(shield=ShieldKind.CRI) if shielded else StackSpec(info=True)
    env = make_env(env_id, stack)
    if model:
        from agents.train.ppo import load_policy

        pol = load_policy(model)

        def policy(obs):
            action = pol.predict(np.asarray(obs), deterministic=True)[0]
            return int(np.asarray(action).reshape(-1)[0])
    else:
        faster = 3  # highway-env's FASTER meta-action

        def policy(obs):
            return faster

    rows = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        steps, done, info = 0, False, {}
        cost = collision = 0.0
        while not done:
            obs, _, te, tr, info = env.step(policy(obs))
            cost += info["cost"]
            collision += info["cost_collision"]
            steps += 1
            done = te or tr
        assert np.isclose(cost, info["episode_cost"]) and collision == info["episode_cost_collision"]
        rows.append({"seed": seed, "steps": steps, "cost": cost, "cost_collision": collision})
    env.close()
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="highway-fast-v0")
    ap.add_argument("--model", default="models/ppo_plain_highway", help="policy dir ('' : always FASTER)")
    ap.add_argument("--seeds", type=int, default=10, help="episodes, seeds 0 .. N-1")
    ap.add_argument("--shielded", action="store_true", help="with the CRI shield (default: CRIInfo)")
    args = ap.parse_args()
    if args.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {args.seeds}")
    rows = run(args.env, args.model or None, list(range(args.seeds)), args.shielded)
    print("seed  steps  sum(cost)  sum(cost_collision)")
    for r in rows:
        print(f"{r['seed']:4d}  {r['steps']:5d}  {r['cost']:9.3f}  {r['cost_collision']:19.0f}")
    c = np.array([r["cost"] for r in rows])
    k = np.array([r["cost_collision"] for r in rows])
    n = np.array([r["steps"] for r in rows])
    print(
        f"episodes {len(rows)}: steps {n.min()}-{n.max()}, sum(cost) {c.min():.2f}-{c.max():.2f} "
        f"(median {np.median(c):.2f}), collisions {int(k.sum())} of {len(rows)}"
    )


if __name__ == "__main__":
    main()
