"""Learning curves of training runs, read from their TensorBoard logs (``RUN/tb``).

:func:`read_curve` returns one scalar of a run over its steps (SB3's ``rollout/ep_rew_mean``,
or :class:`agents.train.callbacks.SafetyCallback`'s ``safety/collision_rate``: the share of the
training episodes that ended in a collision, per rollout); :func:`smoothed` is its running mean
over a window of rollouts, and :func:`curves_figure` plots several runs side by side.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

COLLISION_RATE = "safety/collision_rate"
EPISODE_REWARD = "rollout/ep_rew_mean"


def read_curve(run_dir: Path, tag: str = COLLISION_RATE) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of ``tag`` over every event file of ``run_dir/tb`` (resumes included).

    Raises:
        FileNotFoundError: The run has no TensorBoard log.
    """
    from tensorboard.backend.event_processing.event_accumulator import (  # type: ignore[import-untyped]
        EventAccumulator,
    )

    files = sorted((run_dir / "tb").rglob("events.out.tfevents.*"))
    if not files:
        raise FileNotFoundError(f"{run_dir}: no TensorBoard log under tb/")
    points: dict[int, float] = {}
    for f in files:
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            points.update((e.step, e.value) for e in acc.Scalars(tag))
    steps = np.array(sorted(points), dtype=float)
    return steps, np.array([points[int(s)] for s in steps], dtype=float)


def smoothed(values: np.ndarray, window: int = 10) -> np.ndarray:
    """Running mean over the last ``window`` points (fewer at the start)."""
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    c = np.cumsum(np.insert(np.asarray(values, dtype=float), 0, 0.0))
    n = np.arange(1, len(values) + 1)
    lo = np.maximum(n - window, 0)
    return (c[n] - c[lo]) / (n - lo)


def curves_figure(
    runs: Mapping[str, Path], path: Path, marks: Mapping[str, list[int]] | None = None, window: int = 10
) -> Path:
    """Each run's smoothed training collision rate and episode reward over its steps (PNG).

    Args:
        runs: Label -> run folder.
        path: The PNG to write.
        marks: Label -> steps to mark with a vertical line (the competence levels).
        window: Rollouts in the running mean.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for label, run in runs.items():
        for ax, tag in zip(axes, (COLLISION_RATE, EPISODE_REWARD)):
            steps, values = read_curve(run, tag)
            if len(steps):
                (line,) = ax.plot(steps / 1000, smoothed(values, window), label=label)
                for m in (marks or {}).get(label, []):
                    ax.axvline(m / 1000, color=line.get_color(), lw=0.5, ls=":")
    axes[0].set_title(f"training collision rate (running mean of {window} rollouts)")
    axes[1].set_title(f"training episode reward (running mean of {window} rollouts)")
    for ax in axes:
        ax.set_xlabel("training steps [k]")
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
