"""Which meta-actions a policy takes, unshielded, on the suite's scenarios: a check for degenerate policies.

A policy that takes one action in nearly every decision (for example highway-env's SLOWER,
which only holds the lowest target speed) drives like a constant controller, however long it
was trained; its evaluation rows can then equal another such policy's row for row. For each
model folder and family this runs the unshielded baseline (the study's env, perception and
deterministic ``predict``) on the chosen split and prints one Markdown table: decisions, the
share of each meta-action and the share of the most frequent one.

    python scripts/policy_actions.py models/competent/l10 models/competent/l25 --families highway
        --split calibration --seeds 3                                      (one line)

A model folder holds the family policies (``ppo_plain_highway`` ...), as ``models/`` and
``models/competent/<level>`` do. Exit 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
warnings.filterwarnings("ignore")


class _Counting:
    """A policy that counts each meta-action it takes, by the name the bound episode's env gives it.

    :func:`~agents.study.episode.run_episode` binds it to each episode's env after ``reset``
    (it is an :class:`~agents.study.ego_driver.EnvBound`), so the episode is the study's own.
    """

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.counts: Counter = Counter()
        self.names: list[str] = []

    def bind(self, env: Any) -> None:
        """Read the env's meta-action names (families differ: the intersection's are SLOWER, IDLE, FASTER)."""
        self.names = [str(a) for a in env.unwrapped.action_type.actions.values()]

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, Any]:
        """The policy's action, counted."""
        action, state = self.policy.predict(observation, deterministic=deterministic)
        self.counts[self.names[int(np.asarray(action).reshape(-1)[0])]] += 1
        return action, state


def count_actions(models: Path, family: str, split: str, seeds: int) -> tuple[Counter, list[str]]:
    """The meta-actions of ``models``' policy for ``family`` over the split's scenarios.

    Each scenario is the study's unshielded episode, run as a study worker runs it (highway-env's
    vehicle class constants restored first, so the counts do not depend on the families before).

    Returns:
        The count of each action by name and the env's action names in index order.
    """
    from agents.study.conditions import Condition
    from agents.study.episode import run_episode
    from agents.train.ppo import load_policy
    from envs.highway.patches import restore_vehicle_classes
    from envs.suite import build_suite
    from shield.wrappers.config import ShieldConfig

    cond = Condition("baseline")
    counting = _Counting(load_policy(cond.policy_dir(models, family)))
    for scn in build_suite(seeds_per_cell=seeds, families=(family,), split=split):
        restore_vehicle_classes()
        run_episode(scn, cond, counting, ShieldConfig())
    return counting.counts, counting.names


def action_table(rows: list[tuple[str, str, Counter, list[str]]]) -> str:
    """One Markdown table: model, family, decisions, each action's share, the modal share.

    The columns are the actions of all rows by name, in the order the rows' envs list them;
    an action a family's env does not have reads ``-``.
    """
    names = list(dict.fromkeys(n for r in rows for n in r[3]))
    head = ["model", "family", "decisions", *names, "modal share"]
    out = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    for model, family, counts, own in rows:
        n = sum(counts.values())
        shares = [f"{counts.get(a, 0) / n:.2f}" if a in own else "-" for a in names]
        modal = max(counts.values()) / n
        out.append("| " + " | ".join([model, family, str(n), *shares, f"{modal:.2f}"]) + " |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The CLI: count the actions of each model folder's policies and print the table."""
    from envs.suite import FAMILIES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", type=Path, help="model folders holding the family policies")
    ap.add_argument("--families", default="highway", help="comma-separated highway-env families")
    ap.add_argument("--split", default="calibration", choices=("calibration", "evaluation"))
    ap.add_argument("--seeds", type=int, default=3, help="seeds per (family, visibility) cell")
    args = ap.parse_args(argv)
    families = [f for f in args.families.split(",") if f]
    for f in families:
        if f not in FAMILIES:
            ap.error(f"--families: unknown family {f!r}; known: {', '.join(FAMILIES)}")
    if args.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {args.seeds}")
    for m in args.models:
        if not m.is_dir():
            ap.error(f"models: no folder {m}")
    rows = []
    for m in args.models:
        for f in families:
            counts, names = count_actions(m, f, args.split, args.seeds)
            rows.append((str(m), f, counts, names))
    print(action_table(rows), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
