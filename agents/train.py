"""PPO training from a YAML config: ``cri-shield train CONFIG``.

A training config (see ``configs/train_*.yaml``) names the env, the variant (``plain``,
``observation``, ``reward``, ``shield``: which CRI wrappers are in the loop), the seed, the number
of steps and envs, and PPO's hyperparameters. A run directory gets TensorBoard logs (SB3's
scalars plus ``safety/cri_mean``, ``safety/collision_rate``, ``safety/intervention_rate`` and
``safety/mode_share_<mode>``), checkpoints every ``checkpoint_every`` steps, and at the end the
policy weights (``policy.pth``) with a ``manifest.json``. Running the same command again resumes
from the newest checkpoint.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from shield.config import ConfigError, ShieldConfig, load_yaml, shield_config_from_dict

VARIANTS = ("plain", "observation", "reward", "shield")


@dataclass(frozen=True)
class PPOParams:
    """PPO hyperparameters (stable-baselines3 names)."""

    learning_rate: float = 5e-4
    n_steps: int = 256
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.8
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    net_arch: tuple = (256, 256)

    def __post_init__(self) -> None:
        for name in ("n_steps", "batch_size", "n_epochs"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"ppo.{name} must be an integer >= 1, got {v!r}")
        for name in ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ValueError(f"ppo.{name} must be a finite number >= 0, got {v!r}")
        object.__setattr__(self, "net_arch", tuple(int(x) for x in self.net_arch))


@dataclass(frozen=True)
class TrainConfig:
    """One training run."""

    name: str
    env_id: str = "highway-fast-v0"
    variant: str = "plain"
    seed: int = 0
    total_timesteps: int = 20000
    n_envs: int = 1
    subproc: bool = False
    checkpoint_every: int = 5000
    env_config: dict = field(default_factory=dict)
    ppo: PPOParams = field(default_factory=PPOParams)
    cri: ShieldConfig = field(default_factory=ShieldConfig)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        for name in ("total_timesteps", "n_envs", "checkpoint_every"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise ValueError(f"name must be a plain non-empty string, got {self.name!r}")


def load_train_config(path: str | Path) -> TrainConfig:
    """Load a training config; unknown keys are an error."""
    data = load_yaml(path)
    known = {f.name for f in fields(TrainConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {', '.join(unknown)}")
    ppo = data.pop("ppo", None) or {}
    unknown = sorted(set(ppo) - {f.name for f in fields(PPOParams)})
    if unknown:
        raise ConfigError(f"{path}: ppo: unknown key(s) {', '.join(unknown)}")
    try:
        return TrainConfig(
            **{k: v for k, v in data.items() if k != "cri"},
            ppo=PPOParams(**ppo),
            cri=shield_config_from_dict(data.get("cri"), where=f"{path}: cri"),
        )
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: {exc}") from None


def git_commit() -> str:
    """The current git commit (or 'unknown')."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip() or "unknown"  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def variant_flags(variant: str) -> dict[str, bool]:
    """make_env flags of a variant."""
    return {
        "observation": variant == "observation",
        "reward": variant == "reward",
        "shield": variant == "shield",
    }


def _atomic_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n")
    os.replace(tmp, path)


def train(cfg: TrainConfig, out_dir: str | Path, *, progress: bool = True) -> Path:
    """Train (or resume) one PPO run; returns the run directory.

    Layout: ``out_dir/checkpoints/step_<n>.zip`` (full SB3 model, for resuming),
    ``out_dir/tb/`` (TensorBoard), ``out_dir/policy.pth`` and ``out_dir/manifest.json`` at the end.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from envs.factory import make_vec_env

    torch.set_num_threads(1)
    out = Path(out_dir)
    ckpt_dir = out / "checkpoints"
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    env = make_vec_env(
        cfg.env_id, cfg.n_envs, seed=cfg.seed, subproc=cfg.subproc, config=cfg.cri,
        env_config=cfg.env_config or None, cri_info=True, **variant_flags(cfg.variant),
    )  # fmt: skip

    ckpts = sorted(ckpt_dir.glob("step_*.zip"), key=lambda p: int(p.stem.split("_")[1]))
    state_path = out / "train_state.json"
    state = json.loads(state_path.read_text()) if state_path.exists() else {"wall_s": 0.0}
    if ckpts:
        model = PPO.load(ckpts[-1], env=env, device="cpu")
        print(f"resuming from {ckpts[-1]} ({model.num_timesteps} steps)")
    else:
        model = PPO(
            "MlpPolicy", env, seed=cfg.seed, device="cpu", verbose=0,
            tensorboard_log=str(out / "tb"),
            learning_rate=cfg.ppo.learning_rate, n_steps=cfg.ppo.n_steps,
            batch_size=cfg.ppo.batch_size, n_epochs=cfg.ppo.n_epochs, gamma=cfg.ppo.gamma,
            gae_lambda=cfg.ppo.gae_lambda, clip_range=cfg.ppo.clip_range, ent_coef=cfg.ppo.ent_coef,
            policy_kwargs={"net_arch": {"pi": list(cfg.ppo.net_arch),
                                        "vf": list(cfg.ppo.net_arch)}},
        )  # fmt: skip

    class SafetyAndCheckpoints(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.bar = None
            self.episodes: list[dict[str, float]] = []
            self.t0 = time.time()

        def _on_training_start(self) -> None:
            if progress:
                from tqdm import tqdm

                self.bar = tqdm(total=cfg.total_timesteps, initial=self.model.num_timesteps,
                                desc=cfg.name, unit="step")  # fmt: skip

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    self.episodes.append({
                        "collision": float(bool(info.get("crashed", False))),
                        "cri_mean": float(info.get("cri_mean", math.nan)),
                        "intervention_rate": float(info.get("intervention_rate", math.nan)),
                        **{k: float(info[k]) for k in info if k.startswith("mode_share_")},
                    })  # fmt: skip
            if self.bar is not None:
                self.bar.update(self.training_env.num_envs)
            n = self.model.num_timesteps
            if n % cfg.checkpoint_every < self.training_env.num_envs and n > 0:
                self._checkpoint()
            return True

        def _on_rollout_end(self) -> None:
            if not self.episodes:
                return
            eps = self.episodes
            self.logger.record("safety/collision_rate", sum(e["collision"] for e in eps) / len(eps))
            for key in ("cri_mean", "intervention_rate"):
                vals = [e[key] for e in eps if not math.isnan(e[key])]
                if vals:
                    self.logger.record(f"safety/{key}", sum(vals) / len(vals))
            for key in sorted({k for e in eps for k in e if k.startswith("mode_share_")}):
                self.logger.record(f"safety/{key}", sum(e.get(key, 0.0) for e in eps) / len(eps))
            self.episodes = []

        def _checkpoint(self) -> None:
            path = ckpt_dir / f"step_{self.model.num_timesteps}.zip"
            tmp = ckpt_dir / f"tmp_{self.model.num_timesteps}"
            self.model.save(tmp)
            os.replace(tmp.with_suffix(".zip"), path)
            state["wall_s"] += time.time() - self.t0
            self.t0 = time.time()
            _atomic_json(state_path, state)

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()
            self._checkpoint()

    remaining = cfg.total_timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=SafetyAndCheckpoints(),
                    reset_num_timesteps=False, tb_log_name="ppo")  # fmt: skip
    env.close()
    policy_path = out / "policy.pth"
    tmp = out / "policy.pth.tmp"
    model.policy.save(tmp)
    os.replace(tmp, policy_path)
    manifest = {
        "name": cfg.name,
        "config": asdict(cfg),
        "env_id": cfg.env_id,
        "variant": cfg.variant,
        "seed": cfg.seed,
        "steps": int(model.num_timesteps),
        "train_wall_s": round(state["wall_s"], 1),
        "git_commit": git_commit(),
        "torch": torch.__version__,
        "policy_file": policy_path.name,
    }
    _atomic_json(out / "manifest.json", manifest)
    return out


def load_policy(model_dir: str | Path):
    """Load shipped policy weights (``policy.pth``) as an SB3 ActorCriticPolicy on the CPU."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    path = Path(model_dir)
    path = path / "policy.pth" if path.is_dir() else path
    if not path.exists():
        raise FileNotFoundError(f"no policy weights at {path}")
    return ActorCriticPolicy.load(str(path), device="cpu")
