"""``SafetyCallback``: SB3 callback that logs the CRI wrappers' episode statistics as ``safety/*``.

Also :class:`TrainCheckpoints`, the checkpoints and progress bar of ``cri-shield train``.

``SafetyCallback`` is importable by dotted path, so an rl-zoo3 hyperparameter file can name it
(``callback: [agents.train.callbacks.SafetyCallback]``); ``cri-shield train`` uses it too.

It reads the top-level ``info`` of the step that ends each episode (``dones``), where the CRI
wrappers write their episode keys, so it needs neither SB3's ``Monitor`` nor its
``info_keywords`` (which fail with ``KeyError`` when ``make_vec_env`` puts Monitor inside the
wrappers). At the end of every rollout it records the mean over the episodes that ended in it:

* ``safety/collision_rate``: share of episodes that ended in a collision
  (``episode_cost_collision`` > 0, else highway-env's ``crashed``) [-];
* ``safety/cri_mean``, ``safety/cri_max``: per-episode mean and peak CRI [-];
* ``safety/intervention_rate`` (and its ``safety_intervention_rate`` / ``comfort_intervention_rate``
  parts), ``safety/mode_share_<mode>``: shielded stacks [-];
* ``safety/episode_cost``, ``safety/episode_cost_collision``: the safe-RL cost sums
  (``shield.wrappers``) [-];
* ``safety/episodes``: how many episodes ended in the rollout.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from agents.fsutil import atomic_path
from shield.cri.checks import integer_at_least, is_finite_number
from shield.wrappers.episode import mean_of

#: Episode keys of the CRI wrappers that are logged when present.
EPISODE_KEYS = (
    "cri_mean",
    "cri_max",
    "intervention_rate",
    "safety_intervention_rate",
    "comfort_intervention_rate",
    "episode_cost",
    "episode_cost_collision",
)


def episode_row(info: Mapping[str, Any]) -> dict[str, float]:
    """The safety statistics of one ended episode, from the info of its last step."""
    if "episode_cost_collision" in info:
        collided = float(info["episode_cost_collision"]) > 0
    else:
        collided = bool(info.get("crashed", False))
    row = {"collision_rate": float(collided)}
    for k, v in info.items():
        wanted = k in EPISODE_KEYS or k.startswith("mode_share_")
        if wanted and is_finite_number(v):
            row[k] = float(v)
    return row


class SafetyCallback(BaseCallback):
    """Log ``safety/*`` scalars once per rollout (module docstring).

    Args:
        verbose: SB3 verbosity.
    """

    def __init__(self, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.episodes: list[dict[str, float]] = []
        #: The scalars of the last rollout that had an episode end (for tests and scripts).
        self.last: dict[str, float] = {}

    def _on_step(self) -> bool:
        infos = self.locals.get("infos") or []
        dones = self.locals.get("dones")
        if dones is None:
            return True
        for done, info in zip(dones, infos):
            if done:
                self.episodes.append(episode_row(info))
        return True

    def _on_rollout_end(self) -> None:
        if not self.episodes:
            return
        means = mean_of(self.episodes)
        means["episodes"] = float(len(self.episodes))
        for k in sorted(means):
            self.logger.record(f"safety/{k}", means[k])
        self.last = means
        self.episodes = []


class TrainCheckpoints(BaseCallback):
    """A progress bar, and a full SB3 checkpoint every ``every`` steps and at the end.

    Checkpoints are written atomically as ``ckpt_dir/step_<n>.zip``.

    Args:
        ckpt_dir: Checkpoint directory.
        every: Steps between checkpoints, >= 1.
        total: Total steps of the run (for the progress bar).
        desc: Progress bar label.
        progress: Show the progress bar (tqdm).
        on_save: Called after each checkpoint with the wall time [s] since the previous one.
    """

    def __init__(
        self,
        ckpt_dir: str | Path,
        every: int,
        total: int,
        *,
        desc: str = "train",
        progress: bool = True,
        on_save: Callable[[float], None] | None = None,
    ) -> None:
        super().__init__()
        integer_at_least("TrainCheckpoints.every", every, 1)
        self.ckpt_dir, self.every, self.total, self.desc = Path(ckpt_dir), every, total, desc
        self.progress, self.on_save = progress, on_save
        self.bar = None
        self.t0 = time.time()

    def _on_training_start(self) -> None:
        self.t0 = time.time()
        if self.progress:
            from tqdm import tqdm  # type: ignore[import-untyped]

            self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, desc=self.desc, unit="step")

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        n = self.model.num_timesteps
        if n % self.every < self.training_env.num_envs and n > 0:
            self._checkpoint()
        return True

    def _checkpoint(self) -> None:
        n = self.model.num_timesteps
        with atomic_path(self.ckpt_dir / f"step_{n}.zip") as tmp:  # SB3 keeps a ".tmp" suffix as is
            self.model.save(tmp)
        if self.on_save is not None:
            self.on_save(time.time() - self.t0)
        self.t0 = time.time()

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
        self._checkpoint()
