"""Record one episode, unshielded and CRI-shielded side by side, to an animated GIF.

Both runs use the same policy and the same seed. The policy is a shipped PPO model
(``--model models/ppo_plain``) or, without one, a driver that always chooses FASTER.

Usage:
    python scripts/record_video.py --env highway-fast-v0 --seed 5 --out runs/videos/demo.gif
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")


def run(env_id: str, seed: int, shielded: bool, policy, max_steps: int):
    from envs.factory import make_env
    from envs.providers import highway_scene
    from envs.render import overlay
    from shield import assess

    env = make_env(env_id, shield=shielded, monitor=False, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    frames, crashed = [], False
    for _ in range(max_steps):
        obs, _, te, tr, info = env.step(policy(obs))
        # both runs show the CRI of the scene reached; only the shielded one has a mode
        sectors = assess(highway_scene(env)).sectors
        frames.append(overlay(env.render(), env, sectors, info.get("cri_mode")))
        crashed |= bool(info.get("crashed", False))
        if te or tr:
            break
    env.close()
    return frames, crashed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="highway-fast-v0")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--model", default=None, help="a model directory with policy.pth")
    ap.add_argument("--max-steps", type=int, default=40)
    ap.add_argument("--fps", type=int, default=4)
    ap.add_argument("--out", default="runs/videos/side_by_side.gif")
    args = ap.parse_args()

    if args.model:
        from agents.train import load_policy

        pol = load_policy(args.model)

        def policy(obs):
            return int(pol.predict(np.asarray(obs).reshape(1, -1)[0], deterministic=True)[0])
    else:
        import gymnasium as gym

        from envs.factory import _register

        _register()
        names = gym.make(args.env).unwrapped.action_type.actions
        faster = next(i for i, n in names.items() if n == "FASTER")

        def policy(obs):
            return faster

    left, crashed_l = run(args.env, args.seed, False, policy, args.max_steps)
    right, crashed_r = run(args.env, args.seed, True, policy, args.max_steps)
    n = max(len(left), len(right))
    pad = lambda fs: fs + [fs[-1]] * (n - len(fs))  # noqa: E731
    frames = [np.concatenate([a, np.full((a.shape[0], 6, 3), 255, np.uint8), b], axis=1)
              for a, b in zip(pad(left), pad(right))]  # fmt: skip
    import imageio.v2 as imageio

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(out, frames, duration=1.0 / args.fps, loop=0)
    print(f"wrote {out}: {n} frames; unshielded crashed={crashed_l}, shielded crashed={crashed_r}")


if __name__ == "__main__":
    main()
