"""Competence levels: a training run's kept checkpoints exported as evaluable policy folders.

A run trained with ``checkpoint_every`` dividing its budget keeps a full SB3 checkpoint
(``checkpoints/step_<n>.zip``) at every multiple; the checkpoint at a fraction ``f`` of the
budget is the run's competence level ``f`` (issue 19: 10, 25, 50 and 100 %). :func:`export_level`
writes one as ``OUT/l<pct>/<family policy name>/`` (``policy.pth`` + ``manifest.json``), so that
``cri-shield evaluate --models OUT/l<pct>`` drives every family with that level's policies
through the study's usual model lookup (the folder is named as the family's plain policy).

The weights are stored in float16 (:data:`WEIGHT_DTYPE`), which halves the shipped size; SB3's
``ActorCriticPolicy.load`` copies them into its float32 parameters, so the evaluated policy is
the stored one, rounded from the trained float32 weights to about 3 significant digits. The
manifest records the source checkpoint, its step and SHA-256, and the rounding.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from agents.fsutil import atomic_path, atomic_write_text

#: The dtype of the exported weights (see the module docstring).
WEIGHT_DTYPE = "float16"


@dataclass(frozen=True)
class Level:
    """One competence level of a run: the fraction of its budget and the checkpoint there."""

    fraction: float
    step: int
    checkpoint: Path

    @property
    def name(self) -> str:
        """``l<percent>``: the level's folder name (``l10``, ``l25``, ``l50``, ``l100``)."""
        return f"l{round(self.fraction * 100)}"


def find_level(run_dir: Path, total: int, fraction: float) -> Level:
    """The checkpoint of ``run_dir`` at ``fraction`` of its ``total`` steps.

    Raises:
        ValueError: ``fraction`` not in (0, 1], or no checkpoint at exactly that step (the run
            is unfinished, or its ``checkpoint_every`` does not divide the step).
    """
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    step = round(total * fraction)
    ckpt = run_dir / "checkpoints" / f"step_{step}.zip"
    if not ckpt.is_file():
        raise ValueError(f"{run_dir}: no checkpoint at step {step} ({fraction:g} of {total}): {ckpt.name}")
    return Level(fraction, step, ckpt)


def export_level(level: Level, out_dir: Path, manifest: dict[str, object]) -> Path:
    """Write the level's policy (float16 weights) and manifest to ``out_dir``; returns it.

    Args:
        level: The level (:func:`find_level`).
        out_dir: The policy folder to write (``OUT/l<pct>/<family policy name>``).
        manifest: The run's ``manifest.json`` content (its config and versions are kept).
    """
    import torch
    from stable_baselines3 import PPO

    model = PPO.load(level.checkpoint, device="cpu")
    state = {k: v.to(getattr(torch, WEIGHT_DTYPE)) for k, v in model.policy.state_dict().items()}
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / "policy.pth") as tmp:
        torch.save({"state_dict": state, "data": model.policy._get_constructor_parameters()}, tmp)
    digest = hashlib.sha256(level.checkpoint.read_bytes()).hexdigest()
    out = {
        **manifest,
        "steps": level.step,
        "level": level.name,
        "fraction": level.fraction,
        "checkpoint": level.checkpoint.name,
        "checkpoint_sha256": digest,
        "weights": f"{WEIGHT_DTYPE} (rounded from the checkpoint's float32)",
    }
    atomic_write_text(out_dir / "manifest.json", json.dumps(out, indent=2, default=str) + "\n")
    return out_dir
