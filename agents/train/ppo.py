"""PPO training from a YAML config: ``cri-shield train CONFIG``.

A training config (see ``configs/train_*.yaml``) names the env, the variant (``plain``,
``observation``, ``reward``, ``shield``: which CRI wrappers are in the loop, see
``envs.factory.StackSpec.from_variant``), the seed, the number of steps and envs, an optional
``collision_penalty`` (:mod:`agents.train.rewards`), and PPO's hyperparameters. A run directory
gets TensorBoard logs (SB3's scalars plus the ``safety/*`` scalars of
:class:`agents.train.callbacks.SafetyCallback`: ``safety/cri_mean``, ``safety/collision_rate``,
``safety/intervention_rate``, ``safety/mode_share_<mode>``, the safe-RL cost sums), checkpoints
every ``checkpoint_every`` steps, and at the end the policy weights (``policy.pth``) with a
``manifest.json``. Running the same command again resumes from the newest checkpoint.
"""

from __future__ import annotations

import functools
import json
import subprocess
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, TypedDict

from agents.fsutil import atomic_path, atomic_write_text
from envs.factory import VARIANTS, StackSpec
from shield.cri.checks import finite_number, integer_at_least
from shield.wrappers.config import ConfigError, ShieldConfig, load_yaml, shield_config_from_dict

if TYPE_CHECKING:
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.vec_env import VecEnv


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
            integer_at_least(f"ppo.{name}", getattr(self, name), 1)
        for name in ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef"):
            finite_number(f"ppo.{name}", getattr(self, name), low=0)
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
    collision_penalty: float = 0.0
    ppo: PPOParams = field(default_factory=PPOParams)
    cri: ShieldConfig = field(default_factory=ShieldConfig)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        for name in ("total_timesteps", "n_envs", "checkpoint_every"):
            integer_at_least(name, getattr(self, name), 1)
        finite_number("collision_penalty", self.collision_penalty, low=0)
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
        return (
            subprocess.run(
                ["git", "rev-parse", "HEAD"],
                capture_output=True,
                text=True,
                timeout=10,
                cwd=Path(__file__).resolve().parent,
            ).stdout.strip()
            or "unknown"
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _atomic_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, default=str) + "\n")


class TrainState(TypedDict):
    """``train_state.json``: the wall time spent training so far, over every resume [s]."""

    wall_s: float


def _save_state(path: Path, state: TrainState, wall_s: float) -> None:
    state["wall_s"] += wall_s
    _atomic_json(path, dict(state))


def train(cfg: TrainConfig, out_dir: str | Path, *, progress: bool = True) -> Path:
    """Train (or resume) one PPO run; returns the run directory.

    Layout: ``out_dir/checkpoints/step_<n>.zip`` (full SB3 model, for resuming),
    ``out_dir/tb/`` (TensorBoard), ``out_dir/policy.pth`` and ``out_dir/manifest.json`` at the end.
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList

    from agents.train.callbacks import SafetyCallback, TrainCheckpoints

    torch.set_num_threads(1)
    out = Path(out_dir)
    ckpt_dir = out / "checkpoints"
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    env = _training_env(cfg)
    state_path = out / "train_state.json"
    state: TrainState = json.loads(state_path.read_text()) if state_path.exists() else {"wall_s": 0.0}
    model = _model(cfg, env, ckpt_dir, out)
    checkpoints = TrainCheckpoints(
        ckpt_dir,
        cfg.checkpoint_every,
        cfg.total_timesteps,
        desc=cfg.name,
        progress=progress,
        on_save=lambda dt: _save_state(state_path, state, dt),
    )
    callback = CallbackList([SafetyCallback(), checkpoints])
    remaining = cfg.total_timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(
            total_timesteps=remaining, callback=callback, reset_num_timesteps=False, tb_log_name="ppo"
        )
    env.close()
    _write_run(cfg, model, out, state)
    return out


def _training_env(cfg: TrainConfig) -> VecEnv:
    """The run's vectorised (and, by its variant, shielded or stacked) training env.

    A ``collision_penalty`` > 0 wraps each env right after ``gym.make`` in
    :class:`agents.train.rewards.CollisionPenalty` (under the variant's CRI wrappers).
    """
    from envs.factory import make_vec_env

    wrappers = []
    if cfg.collision_penalty > 0:
        from agents.train.rewards import CollisionPenalty

        wrappers.append(functools.partial(CollisionPenalty, penalty=cfg.collision_penalty))
    return make_vec_env(
        cfg.env_id,
        cfg.n_envs,
        seed=cfg.seed,
        subproc=cfg.subproc,
        config=cfg.cri,
        env_config=cfg.env_config or None,
        stack=StackSpec.from_variant(cfg.variant),
        wrappers=tuple(wrappers),
    )


def _model(cfg: TrainConfig, env: VecEnv, ckpt_dir: Path, out: Path) -> PPO:
    """The newest checkpoint of the run (a resume), else a new PPO model of the config."""
    from stable_baselines3 import PPO

    ckpts = sorted(ckpt_dir.glob("step_*.zip"), key=lambda p: int(p.stem.split("_")[1]))
    if ckpts:
        model = PPO.load(ckpts[-1], env=env, device="cpu")
        print(f"resuming from {ckpts[-1]} ({model.num_timesteps} steps)")
        return model
    return PPO(
        "MlpPolicy",
        env,
        seed=cfg.seed,
        device="cpu",
        verbose=0,
        tensorboard_log=str(out / "tb"),
        learning_rate=cfg.ppo.learning_rate,
        n_steps=cfg.ppo.n_steps,
        batch_size=cfg.ppo.batch_size,
        n_epochs=cfg.ppo.n_epochs,
        gamma=cfg.ppo.gamma,
        gae_lambda=cfg.ppo.gae_lambda,
        clip_range=cfg.ppo.clip_range,
        ent_coef=cfg.ppo.ent_coef,
        policy_kwargs={"net_arch": {"pi": list(cfg.ppo.net_arch), "vf": list(cfg.ppo.net_arch)}},
    )


def _write_run(cfg: TrainConfig, model: PPO, out: Path, state: TrainState) -> None:
    """The run's ``policy.pth`` and its ``manifest.json`` (config, steps, wall time, versions)."""
    import torch

    policy_path = out / "policy.pth"
    with atomic_path(policy_path) as tmp:
        model.policy.save(str(tmp))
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


def load_policy(model_dir: str | Path | BinaryIO) -> ActorCriticPolicy:
    """Load policy weights (a model folder, its ``policy.pth``, or that file's bytes as a stream).

    Returns an SB3 ActorCriticPolicy on the CPU.
    """
    from stable_baselines3.common.policies import ActorCriticPolicy

    if hasattr(model_dir, "read"):  # the bytes of a policy.pth (sent to a worker); torch.load reads a stream
        return ActorCriticPolicy.load(model_dir, device="cpu")  # type: ignore[arg-type]
    path = Path(model_dir)
    path = path / "policy.pth" if path.is_dir() else path
    if not path.exists():
        raise FileNotFoundError(f"no policy weights at {path}")
    return ActorCriticPolicy.load(str(path), device="cpu")
