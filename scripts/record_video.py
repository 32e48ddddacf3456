"""Record one episode, unshielded and CRI-shielded side by side, to an animated GIF.

Both runs use the same policy and the same seed. The policy is a shipped PPO model
(``--model models/ppo_plain_highway``, any folder of ``models/``, the SUMO ones included) or,
without one, a driver that always chooses FASTER. On a SUMO env (``Sumo*``) a frame is the env's
own top-down view (``envs.sumo.render``) after every SUMO step (0.1 s), labelled with the CRI
and the shield's mode; on highway-env, highway-env's view with the CRI sectors drawn over it.
With a model, the env, its config and the observation the policy was trained on
(CRIObservation for the ``observation`` variant) come from the model's ``manifest.json``, so
every shipped model works as it is. Each panel is labelled
(``unshielded`` / ``shielded (CRI)``); the frame of a crash, and every frame after it, has a
red border and ``CRASH``.

Usage:
    python scripts/record_video.py --model models/ppo_plain_highway --seed 5 --out runs/videos/demo.gif
    python scripts/record_video.py --model models/ppo_sumo_junction --seed 3 --max-steps 300 --fps 10
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

BAND = 22  # label band above each panel [px]
CRASH_RED = (220, 20, 20)


def annotate(frame: np.ndarray, label: str, crashed: bool) -> np.ndarray:
    """``frame`` under a black label band; a crashed frame gets a red border and ``CRASH``."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    img = Image.new("RGB", (w, h + BAND), (0, 0, 0))
    img.paste(Image.fromarray(np.ascontiguousarray(frame[..., :3])), (0, BAND))
    draw = ImageDraw.Draw(img)
    draw.text((6, 5), label, fill=(255, 255, 255))
    if crashed:
        draw.rectangle((0, 0, w - 1, h + BAND - 1), outline=CRASH_RED, width=4)
        draw.text((w - 52, 5), "CRASH", fill=CRASH_RED)
    return np.asarray(img)


def load_model(model_dir: str) -> tuple[object, dict]:
    """The policy and its training settings (env id, env config, variant) from the manifest."""
    from agents.train.ppo import load_policy

    path = Path(model_dir)
    manifest = path / "manifest.json"
    if not manifest.exists():
        raise ValueError(f"--model {model_dir}: no manifest.json (a folder of models/ is expected)")
    info = json.loads(manifest.read_text())
    cfg = info.get("config", {})
    return load_policy(path), {
        "env_id": info.get("env_id", cfg.get("env_id")),
        "env_config": cfg.get("env_config") or None,
        "observation": info.get("variant", cfg.get("variant")) == "observation",
    }


def run(
    env_id: str,
    seed: int,
    shielded: bool,
    policy,
    max_steps: int,
    *,
    observation: bool = False,
    env_config: dict | None = None,
):
    """One episode; returns the annotated frames and whether the ego crashed."""
    from envs.factory import StackSpec, make_env
    from shield.filter.contracts import ShieldKind

    sumo = env_id.startswith("Sumo")  # SUMO: the top-down view, the CRI in the label
    shield = ShieldKind.CRI if shielded else None
    stack = StackSpec(shield=shield, observation=observation, info=sumo and not shielded)
    env = make_env(env_id, stack, env_config=env_config, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    label = "shielded (CRI)" if shielded else "unshielded"
    frames, crashed = [], False
    for _ in range(max_steps):
        obs, _, te, tr, info = env.step(policy(obs))
        crashed |= bool(info.get("crashed", False))
        if sumo:
            mode = f", {info['cri_mode']}" if "cri_mode" in info else ""
            frames.append(
                annotate(env.render(), f"{label}  CRI {info.get('cri', float('nan')):.2f}{mode}", crashed)
            )
        else:
            frames.append(annotate(_highway_frame(env, info), label, crashed))
        if te or tr:
            break
    env.close()
    return frames, crashed


def _highway_frame(env, info) -> np.ndarray:
    """highway-env's frame with the CRI sectors of the scene reached (and the shield's mode)."""
    from envs.highway.provider import highway_scene
    from envs.highway.render import overlay
    from shield import assess

    # both runs show the CRI of the scene reached; only the shielded one has a mode
    sectors = assess(highway_scene(env)).sectors
    return overlay(env.render(), env, sectors, info.get("cri_mode"))


def _faster(env_id: str) -> tuple[int, dict | None]:
    """The FASTER action of ``env_id`` and the env config that has it (SUMO: discrete actions)."""
    if env_id.startswith("Sumo"):
        from envs.sumo.env import META_ACTIONS

        return next(i for i, n in META_ACTIONS.items() if n == "FASTER"), {"discrete": True}
    import gymnasium as gym

    from envs.factory import _register

    _register()
    names = gym.make(env_id).unwrapped.action_type.actions
    return next(i for i, n in names.items() if n == "FASTER"), None


def side_by_side(left: list[np.ndarray], right: list[np.ndarray]) -> list[np.ndarray]:
    """Frames of both runs next to each other; the shorter run holds its last frame."""
    n = max(len(left), len(right))

    def pad(fs):
        return fs + [fs[-1]] * (n - len(fs))

    return [
        np.concatenate([a, np.full((a.shape[0], 6, 3), 255, np.uint8), b], axis=1)
        for a, b in zip(pad(left), pad(right))
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default=None, help="env id (default: the model's, else highway-fast-v0)")
    ap.add_argument("--seed", type=int, default=5, help="seed of both runs")
    ap.add_argument("--model", default=None, help="a model folder with policy.pth and manifest.json")
    ap.add_argument("--max-steps", type=int, default=40, help="policy steps at most")
    ap.add_argument("--fps", type=int, default=4, help="frames per second of the GIF")
    ap.add_argument("--out", default="runs/videos/side_by_side.gif", help="output GIF")
    args = ap.parse_args()
    if args.max_steps < 1 or args.fps < 1:
        print("error: --max-steps and --fps must be >= 1", file=sys.stderr)
        return 2

    kw: dict = {}
    if args.model:
        try:
            pol, trained = load_model(args.model)
        except (ValueError, FileNotFoundError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        env_id = args.env or trained["env_id"]
        kw = {"observation": trained["observation"], "env_config": trained["env_config"]}

        def policy(obs):
            # the observation as the policy was trained on it (SB3 checks the shape)
            return int(np.asarray(pol.predict(np.asarray(obs), deterministic=True)[0]).reshape(-1)[0])
    else:
        env_id = args.env or "highway-fast-v0"
        faster, env_config = _faster(env_id)
        kw = {"env_config": env_config}

        def policy(obs):
            return faster

    left, crashed_l = run(env_id, args.seed, False, policy, args.max_steps, **kw)
    right, crashed_r = run(env_id, args.seed, True, policy, args.max_steps, **kw)
    frames = side_by_side(left, right)
    import imageio.v2 as imageio

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(out, frames, duration=1.0 / args.fps, loop=0)
    print(
        f"wrote {out}: {len(frames)} frames ({env_id}); unshielded crashed={crashed_l}, "
        f"shielded crashed={crashed_r}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
