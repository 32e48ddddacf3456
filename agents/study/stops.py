"""Who keeps the ego slow: the shield's bound or the policy's own command (analysis).

A shield that filters a policy's controls can hold the ego back but cannot make it go. After
the shield slowed it, a policy may hold itself slow in the scene the shield made: highway-env's
meta-action policies set their target speed to the grid's lowest value with their own
``SLOWER`` (the roundabout's grid is 0, 8, 16 m/s) and keep it with ``IDLE``. To attribute the
standstill (and so the route timeouts) a shield adds, an episode's simulation frames are split:

* a frame is *slow* when the ego starts it below :data:`SLOW_SPEED` [m/s] (the speeds of
  :class:`envs.factory.SimRecorder`);
* a slow frame is *bound* when the shield's per-frame control changed the policy's acceleration
  in it (:attr:`~shield.filter.contracts.FrameControl.frames_bounded` grew: by more than 0.1
  m/s^2), *for safety* when the binding bound was a safety rule's
  (:attr:`~shield.filter.contracts.FrameControl.frames_bounded_safety` grew), else *for
  comfort* (the modes' caps, the jerk bound, the rate limit);
* every other slow frame is the policy's *own*: it asked for no more than the envelope allowed.

The unshielded baseline has slow frames only. The episodes are the study's
(:func:`agents.study.episode.run_episode`, unchanged: the observer is attached through its
``on_env`` hook), highway-env families only. ``scripts/stop_attribution.py`` runs and reports it.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envs.suite import Scenario

__all__ = ["SLOW_SPEED", "FrameLog", "StopCount", "count_episode", "evaluate", "stop_table"]

#: Below this speed at a frame's start the frame is slow [m/s].
SLOW_SPEED = 2.0


@dataclass(frozen=True)
class StopCount:
    """One episode's slow frames, split by who kept the ego slow (module docstring).

    Attributes:
        scenario_id: ``family/visibility/seed``.
        family: The family.
        condition: The study condition.
        frames: Simulation frames of the episode.
        slow: Slow frames.
        safety: Slow frames a safety rule's bound changed the policy's acceleration in.
        comfort: Slow frames a comfort bound changed it in.
        frame_dt: The simulation frame's period [s].
        collided: Whether the episode had a collision.
        timeout: Whether its route timed out.
    """

    scenario_id: str
    family: str
    condition: str
    frames: int
    slow: int
    safety: int
    comfort: int
    frame_dt: float
    collided: bool
    timeout: bool

    @property
    def own(self) -> int:
        """Slow frames under the policy's own command (``slow - safety - comfort``)."""
        return self.slow - self.safety - self.comfort


class FrameLog:
    """Counts one episode's slow frames and the shield's bounds in them (a recorder observer)."""

    def __init__(self) -> None:
        self.recorder: Any = None
        self.shield: Any = None
        self.frames = self.slow = self.safety = self.comfort = 0
        self._control: Any = None
        self._last = (0, 0)

    def attach(self, env: Any) -> None:
        """Observe ``env``'s :class:`~envs.factory.SimRecorder` (the ``on_env`` hook of an episode)."""
        from envs.factory import SimRecorder
        from shield.wrappers.chain import find_wrapper
        from shield.wrappers.shield import CRIShield

        self.recorder = find_wrapper(env, SimRecorder)
        if self.recorder is None:
            raise ValueError("stop attribution needs a SimRecorder in the stack (a highway-env family)")
        self.shield = find_wrapper(env, CRIShield)
        self.recorder.observers.append(self)

    def __call__(self) -> None:
        """After each simulation frame: was it slow, and did the shield bound it."""
        control = self.shield.frame_control if self.shield is not None else None
        if control is not self._control:  # a new episode's control: its counters start at 0
            self._control, self._last = control, (0, 0)
        now = (control.frames_bounded, control.frames_bounded_safety) if control is not None else (0, 0)
        speeds = self.recorder.speeds
        if len(speeds) >= 2:  # a frame was simulated; speeds[-2] is its start
            self.frames += 1
            if speeds[-2] < SLOW_SPEED:
                self.slow += 1
                if now[1] > self._last[1]:
                    self.safety += 1
                elif now[0] > self._last[0]:
                    self.comfort += 1
        self._last = now


def count_episode(scn: Scenario, condition: str, config: str) -> StopCount:
    """One episode of the study's plain policy under ``condition``, its frames counted."""
    from agents.study.conditions import CONDITIONS
    from agents.study.episode import run_episode
    from agents.study.local_runs import plain_policy_of, shield_config_of

    log = FrameLog()
    row, _ = run_episode(
        scn, CONDITIONS[condition], plain_policy_of(scn.family), shield_config_of(config), on_env=log.attach
    )
    return StopCount(
        scenario_id=scn.id,
        family=scn.family,
        condition=condition,
        frames=log.frames,
        slow=log.slow,
        safety=log.safety,
        comfort=log.comfort,
        frame_dt=float(log.recorder.dt),
        collided=bool(row.vehicle_collisions or row.static_collisions),
        timeout=bool(row.rt),
    )


def _count(job: tuple[Scenario, str, str]) -> StopCount:
    return count_episode(*job)


def evaluate(
    scenarios: Sequence[Scenario],
    conditions: Sequence[str] = ("baseline", "cri_paper"),
    config: str | Path = "configs/shield.yaml",
    jobs: int = 1,
) -> list[StopCount]:
    """Every scenario under every condition, counted (scenario-major order)."""
    work = [(s, c, str(config)) for s in scenarios for c in conditions]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            return list(pool.map(_count, work, chunksize=2))
    return [_count(j) for j in work]


def _row(family: str, label: str, counts: Sequence[StopCount], shielded: bool) -> str:
    """One table row: episodes, slow seconds per episode, and (shielded) the split of the slow frames."""
    slow = sum(c.slow for c in counts)
    secs = float(np.mean([c.slow * c.frame_dt for c in counts])) if counts else 0.0

    def share(n: int) -> str:
        return f"{100.0 * n / slow:.0f} %" if slow else "-"

    split = [share(sum(getattr(c, k) for c in counts)) for k in ("safety", "comfort", "own")]
    cells = [family, label, str(len(counts)), f"{secs:.2f}", *(split if shielded else ["", "", ""])]
    return "| " + " | ".join(cells) + " |"


def stop_table(counts: Sequence[StopCount], baseline: str = "baseline") -> str:
    """Markdown: per family and condition, slow seconds per episode and who kept the ego slow.

    A second table keeps the scenarios where a shielded condition timed out and ``baseline``
    completed its route without a collision (the timeouts the shield added), both conditions.
    """
    head = [
        "| family | condition | episodes | slow [s] per episode | bound for safety | bound for comfort "
        "| policy's own |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    conds = list(dict.fromkeys(c.condition for c in counts))
    fams = sorted({c.family for c in counts})
    every = [
        _row(f, k, [c for c in counts if c.family == f and c.condition == k], k != baseline)
        for f in fams
        for k in conds
    ]
    base = {c.scenario_id: c for c in counts if c.condition == baseline}
    added = []
    for k in (k for k in conds if k != baseline):
        ids = {
            c.scenario_id
            for c in counts
            if c.condition == k
            and c.timeout
            and c.scenario_id in base
            and not base[c.scenario_id].timeout
            and not base[c.scenario_id].collided
        }
        for f in fams:
            for cond in (baseline, k):
                sel = [c for c in counts if c.family == f and c.condition == cond and c.scenario_id in ids]
                if sel:
                    label = cond if cond == k else f"{cond} (the same scenarios)"
                    added.append(_row(f, label, sel, cond == k))
    text = ["All episodes:", "", *head, *every]
    if added:
        text += [
            "",
            "Where the shielded condition timed out and the baseline completed its route:",
            "",
            *head,
            *added,
        ]
    return "\n".join(text)
