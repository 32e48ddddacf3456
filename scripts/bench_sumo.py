"""What the CRI shield costs per SUMO step, as a ratio of the step (issue 16's target: <= 10 %).

One shielded episode per (family, seed), the same policy every step (IDLE, the discrete
meta-action that keeps the speed). Each step is timed twice in the same call, interleaved: the
whole shielded step (``CRIShield.step``: the scene from SUMO, the CRI, the decision, then the
env's step) and, inside it, the SUMO env's own step (``SumoEnv.step``: libsumo's
``simulationStep`` and the TraCI reads of the observation and reward), by a timing wrapper
between the two. The shield's cost is the difference. Per episode: the ratio of the summed
shield cost to the summed SUMO step; reported as min / median / max over the episodes of a
family, with the per-step medians in milliseconds.

    python scripts/bench_sumo.py --seeds 5
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from envs.sumo import SumoEnv, SumoFamily, sumo_actions, sumo_scene  # noqa: E402
from shield.wrappers import CRIShield  # noqa: E402

IDLE = 1


class StepTimer(gym.Wrapper):
    """Times the wrapped env's ``step`` [s] (``self.last``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.last = 0.0

    def step(self, action: Any):
        """The inner step, timed."""
        t0 = time.perf_counter()
        out = self.env.step(action)
        self.last = time.perf_counter() - t0
        return out


@dataclass(frozen=True)
class EpisodeCost:
    """One episode's timings.

    Attributes:
        steps: Steps timed.
        sumo_ms: Median SUMO env step [ms].
        shield_ms: Median shield cost per step [ms].
        ratio: Summed shield cost / summed SUMO env step [-].
    """

    steps: int
    sumo_ms: float
    shield_ms: float
    ratio: float


def episode(family: SumoFamily, seed: int) -> EpisodeCost:
    """Time one shielded episode, step by step."""
    base = SumoEnv(family, discrete=True)
    timer = StepTimer(base)
    env = CRIShield(timer, scene_provider=sumo_scene, action_adapter=sumo_actions(base))
    env.reset(seed=seed)
    sumo, shield = [], []
    done = False
    while not done:
        t0 = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(IDLE)
        total = time.perf_counter() - t0
        sumo.append(timer.last)
        shield.append(total - timer.last)
        done = terminated or truncated
    base.close()
    s, c = np.array(sumo), np.array(shield)
    return EpisodeCost(len(s), 1e3 * float(np.median(s)), 1e3 * float(np.median(c)), float(c.sum() / s.sum()))


def main() -> int:
    """The command line: a markdown table on stdout."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="episodes per family (default 5)")
    ap.add_argument("--families", default=",".join(SumoFamily))
    args = ap.parse_args()
    known = [f.value for f in SumoFamily]
    bad = [f for f in args.families.split(",") if f not in known]
    if args.seeds < 1 or bad:  # bad input: one line, exit 2
        what = (
            f"--seeds must be >= 1, got {args.seeds}" if args.seeds < 1 else f"--families: unknown {bad[0]!r}"
        )
        print(f"error: {what}; known families: {', '.join(known)}", file=sys.stderr)
        return 2
    print(f"# python scripts/bench_sumo.py --seeds {args.seeds} --families {args.families}")
    print(
        "| family | episodes | steps | SUMO step [ms] (median) | shield [ms] (median) "
        "| shield / SUMO step min / median / max |"
    )
    print("|---|---:|---:|---:|---:|---|")
    for fam in (SumoFamily(f) for f in args.families.split(",")):
        eps = [episode(fam, seed) for seed in range(args.seeds)]
        r = np.array([e.ratio for e in eps])
        print(
            f"| {fam.value} | {len(eps)} | {sum(e.steps for e in eps)} | "
            f"{np.median([e.sumo_ms for e in eps]):.3f} | {np.median([e.shield_ms for e in eps]):.3f} | "
            f"{r.min():.2f} / {np.median(r):.2f} / {r.max():.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
