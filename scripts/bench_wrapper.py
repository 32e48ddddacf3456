"""Cost of the control-rate CRI shield on highway-env: per tick by component, and the full stack.

Per tick (the shield runs every simulation frame: 5 per step in highway-fast-v0, 15 in
highway-v0), on scenes captured from real episodes of the shielded env (random meta-actions,
seeds ``--seed`` ...): the same calls the shield makes, timed one by one with
``time.perf_counter``:

* scene extraction: ``envs.highway.provider.highway_scene(env)`` on the live env in every frame
  (median of ``--calls`` calls a tick);
* track memory update: ``TrackMemory.update`` (with its estimates' arrays, as
  ``shield.wrappers.state.CRIState.get`` reads them), the captured provider scenes replayed in
  order through a fresh track memory (``--calls`` replays), on both backends (the compiled
  ``shield.filter.fast_tracks.SlotStore`` and the reference ``DequeStore``);
* assessment: ``shield.cri.assess`` of every tick's scene (median of ``--calls`` calls a tick), with
  the compiled kernel (numba) and with the numpy path (``shield.cri.fast.use_backend``); also on the
  captured scenes cut to their 10 nearest objects (the 10-object target);
* decision: ``decider.decide(tick)`` of a fresh copy of the shield's decider, the captured ticks
  replayed in order (the decider keeps memory), on both backends, their replays alternating
  (a lane change asked for assesses a prospective scene); inside it, timed in the same replays,
  its two compiled parts
  (issue 18): the prediction (``shield.filter.prediction.predict``) and the conflict test
  (``shield.filter.kinematics.kinematics``), the rest being the rules;
* adaptation: the per-frame hook's own work (``envs.highway.actions._EgoFrameHook`` on a stand-in
  vehicle whose controller does nothing: the lane-change check, the clip, the jerk bound, the
  standstill stop), the captured envelopes replayed in order.

Each component row: median over ticks (and the 90th percentile) of the per-tick median, with
the compiled kernels (numba: ``shield.cri.fast`` and ``shield.filter.fast``) and with the numpy
reference path, and their ratio (numpy / numba, the speed-up of the kernels in the same run);
these are warm-cache figures (the same call repeated). In situ, where the shield really runs, between
simulation frames of highway-env that leave the caches cold: the shield's frame tick (scene +
track + assessment + decision, the ticks that decide anew) as timed inside the full-stack runs,
and, in a separate pass of ``--capture-steps / 2`` steps per seed, each component timed where it
runs (a timer around the provider, ``TrackMemory.update``, ``assess``, ``decide`` and, inside it,
``predict`` and ``kinematics``).

Full stack: the plain env and ``make_env(env_id, StackSpec(shield="cri", reward=True,
observation=True))`` stepped INTERLEAVED, step by step (the order alternating), on the same seeds
with the same random actions, ``--steps`` steps over ``--seeds`` seeds (episodes that end are
reset with the next seed of that env's own sequence; resets are not timed); the overhead is
(full - plain) / plain of the mean step times. Repeated ``--repeats`` times, alternating the
numba kernel and the numpy path; each figure is min / median / max over the runs. No
wall-clock assertion anywhere: the targets of issue 18 (issue 8's for the 10-object assessment)
are printed beside the figures.

Usage:
    python scripts/bench_wrapper.py [--steps 300] [--seeds 3] [--repeats 3] [--env highway-fast-v0]
        [--capture-steps 40] [--calls 15] [--quick]
"""

from __future__ import annotations

import argparse
import copy
import os
import platform
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

warnings.filterwarnings("ignore")

ENVS = ("highway-fast-v0", "highway-v0")
BACKENDS = ("numba", "numpy")
#: Issue 18's targets (issue 8's for the 10-object assessment); benchmarks, not timed tests.
TARGET_ASSESS_10_US = 10.0
TARGET_TICK_US = 40.0
TARGET_TICK_REACH_US = 20.0
TARGET_TICK_IN_SITU_US = 80.0
TARGET_STACK_PCT = {
    "highway-fast-v0": "<= 3 % (issue 18; issue 8's: <= 2 % (at most 5 %))",
    "highway-v0": "<= 2 % (issue 18; issue 8's: <= 5 %)",
}
#: The decision's parts timed inside decide (shield.filter.deciders' names), with their labels.
DECISION_PARTS = {"predict": "prediction (predict)", "kinematics": "conflict test (kinematics)"}

perf = time.perf_counter


# ---- capture: scenes, ticks and envelopes of real shielded episodes ----------------------------


@dataclass
class Episode:
    """What one shielded episode's shield saw, tick by tick."""

    raw: list = field(default_factory=list)  # provider scenes, in call order
    scene_us: list = field(default_factory=list)  # median highway_scene time of each call [us]
    ticks: list = field(default_factory=list)  # the decider's Tick objects, in order
    envelopes: list = field(default_factory=list)  # the decider's envelopes
    ego: list = field(default_factory=list)  # (acceleration, speed, lane, target lane) per call


@dataclass
class Capture:
    """The captured episodes of one env id and the shield's own objects (for fresh copies)."""

    env_id: str
    frames: int
    episodes: list
    decider: Any
    track_params: Any
    cri_params: Any
    frame_dt: float
    step_us: list  # action spec + lane side + apply, once per env step [us]


class _RecordingDecider:
    """Wraps the shield's decider: records every tick and envelope."""

    def __init__(self, inner: Any, sink: Callable[[], Episode]) -> None:
        self.inner, self.sink = inner, sink

    def reset(self) -> None:
        self.inner.reset()

    def decide(self, tick):
        env = self.inner.decide(tick)
        ep = self.sink()
        ep.ticks.append(tick)
        ep.envelopes.append(env)
        return env


def _median_call_us(fn: Callable[[], Any], calls: int) -> float:
    ts = []
    for _ in range(calls):
        t0 = perf()
        fn()
        ts.append(perf() - t0)
    return statistics.median(ts) * 1e6


def _frames_per_step(env) -> int:
    cfg = env.unwrapped.config
    return int(cfg["simulation_frequency"] // cfg["policy_frequency"])


def capture(env_id: str, seeds: list[int], steps: int, calls: int) -> Capture:
    """Run the shielded env ``steps`` steps per seed with random actions; record every tick."""
    from envs.factory import StackSpec, make_env
    from envs.highway.provider import highway_scene
    from shield.wrappers import CRIShield
    from shield.wrappers.chain import find_wrapper

    episodes: list[Episode] = []

    def provider(env):
        scene_us = _median_call_us(lambda: highway_scene(env), calls)
        scene = highway_scene(env)
        ep = episodes[-1]
        ep.raw.append(scene)
        ep.scene_us.append(scene_us)
        v = env.unwrapped.vehicle
        ep.ego.append((float(v.action["acceleration"]), float(v.speed), v.lane_index, v.target_lane_index))
        return scene

    env = make_env(env_id, StackSpec(shield="cri"), scene_provider=provider)
    shield = find_wrapper(env, CRIShield)
    pristine = copy.deepcopy(shield.decider)
    shield.decider = _RecordingDecider(shield.decider, lambda: episodes[-1])
    frames = 0
    rng = np.random.default_rng(seeds[0])
    step_us: list[float] = []
    for seed in seeds:
        episodes.append(Episode())
        env.reset(seed=seed)
        frames = _frames_per_step(env)
        for _ in range(steps):
            a = int(rng.integers(env.action_space.n))
            step_us.append(_median_call_us(lambda a=a: _step_work(shield, a), calls))
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                episodes.append(Episode())
                env.reset(seed=int(rng.integers(1 << 30)))
    frame_dt = shield.actions.control_dt(env) or 1.0 / 15.0
    out = Capture(
        env_id,
        frames,
        [e for e in episodes if e.ticks],
        pristine,
        shield.tracker.params,
        shield.cri_state.params,
        frame_dt,
        step_us,
    )
    env.close()
    return out


def _step_work(shield, action: int) -> None:
    """The shield's once-a-step work around the decision: the action spec, the side, the apply."""
    spec = shield.actions.spec(shield.env)
    lane = shield.actions.lane_change_of(action, spec)
    if shield._last is not None:
        shield.actions.apply(shield.env, action, shield._last[1], spec)
    return lane


# ---- per-component timings on the captured ticks -----------------------------------------------


def time_scene(cap: Capture) -> list[float]:
    return [t for ep in cap.episodes for t in ep.scene_us]


def time_tracks(cap: Capture, calls: int, backend: str) -> list[float]:
    """Per provider call: median over ``calls`` replays of TrackMemory.update on ``backend``.

    The store follows the backend (``shield.filter.fast_tracks.SlotStore`` with the kernels,
    the reference ``DequeStore`` with numpy); the estimates' arrays come with the update.
    """
    from shield.cri import fast
    from shield.filter.tracks import TrackMemory

    per_call: list[list[float]] = []
    with fast.use_backend(backend):
        for ep in cap.episodes:
            runs = []
            for _ in range(calls):
                tm = TrackMemory(cap.track_params)
                ts = []
                for scene in ep.raw:
                    t0 = perf()
                    tm.update(scene)
                    ts.append(perf() - t0)
                runs.append(ts)
            per_call += [list(x) for x in zip(*runs)]
    return [statistics.median(x) * 1e6 for x in per_call]


def time_assess(cap: Capture, calls: int, backend: str, nearest: int | None = None) -> list[float]:
    """Per tick: median of ``calls`` calls of shield.cri.assess on the tick's scene."""
    from shield import assess
    from shield.cri import fast

    scenes = [t.scene for ep in cap.episodes for t in ep.ticks]
    if nearest is not None:
        scenes = [_nearest(s, nearest) for s in scenes if len(s.objects) >= nearest]
    p = cap.cri_params
    with fast.use_backend(backend):
        if scenes:
            assess(scenes[0], p)  # load the kernel outside the timing
        return [_median_call_us(lambda s=s: assess(s, p), calls) for s in scenes]


def _nearest(scene, n: int):
    """The scene with only its ``n`` objects nearest to the ego."""
    from shield.cri.scene import Objects, Scene

    o = scene.objects
    d = np.hypot(o.x - scene.ego.x, o.y - scene.ego.y)
    keep = np.sort(np.argsort(d, kind="stable")[:n])
    cut = Objects(*(o.state[:, keep]), ids=tuple(o.ids[i] for i in keep))
    return Scene(scene.ego, scene.road, cut, time=scene.time)


def _replay(cap: Capture, ep: Episode, sinks: dict[str, list[float]]) -> dict[str, list[float]]:
    """One in-order replay of an episode's ticks through a fresh decider: per-tick times [s]."""
    d = copy.deepcopy(cap.decider)
    d.reset()
    for sink in sinks.values():
        sink.clear()
    ts = []
    for tick in ep.ticks:
        t0 = perf()
        d.decide(tick)
        ts.append(perf() - t0)
    out = {"decide": ts, **{k: list(sinks[k]) for k in DECISION_PARTS}}
    out["rules"] = [t - sum(sinks[k][i] for k in DECISION_PARTS) for i, t in enumerate(ts)]
    return out


def time_decide(cap: Capture, calls: int) -> dict[str, dict[str, list[float]]]:
    """Per backend and tick: median over ``calls`` in-order replays (a fresh decider each) of decide.

    The backends' replays alternate (numba, numpy, numpy, numba, ...), so that both see the same
    machine. Per backend: the decision's per-tick times under ``"decide"`` and, timed inside the
    same calls, those of its parts (:data:`DECISION_PARTS`) and the rest (``"rules"``) [us].
    """
    import shield.filter.deciders as deciders_mod
    from shield.cri import fast

    keys = ("decide", *DECISION_PARTS, "rules")
    per_tick = {b: {k: [] for k in keys} for b in BACKENDS}
    sinks: dict[str, list[float]] = {k: [] for k in DECISION_PARTS}
    originals = {k: getattr(deciders_mod, k) for k in DECISION_PARTS}
    for k, fn in originals.items():
        setattr(deciders_mod, k, _Timed(fn, sinks[k], scale=1.0))
    try:
        for ep in cap.episodes:
            runs: dict[str, dict[str, list]] = {b: {k: [] for k in keys} for b in BACKENDS}
            for c in range(calls):
                for b in BACKENDS if c % 2 == 0 else BACKENDS[::-1]:
                    with fast.use_backend(b):
                        for k, v in _replay(cap, ep, sinks).items():
                            runs[b][k].append(v)
            for b in BACKENDS:
                for k in keys:
                    per_tick[b][k] += [list(x) for x in zip(*runs[b][k])]
    finally:
        for k, fn in originals.items():
            setattr(deciders_mod, k, fn)
    return {b: {k: [statistics.median(x) * 1e6 for x in v] for k, v in per_tick[b].items()} for b in BACKENDS}


class _StandIn:
    """A vehicle whose own controller does nothing: only the hook's work is timed."""

    speed_control = True  # highway-env's controlled vehicle (the hook's meta-action path)
    crashed = False

    def __init__(self) -> None:
        self.action = {"acceleration": 0.0, "steering": 0.0}
        self.speed = 0.0
        self.lane_index = self.target_lane_index = None

    def act(self, action=None) -> None:
        return None


class _Feed:
    """The hook's frame_tick: returns the captured envelope set before the call."""

    envelope: Any = None

    def __call__(self, lane_sides=()):
        return self.envelope


def time_adapt(cap: Capture, calls: int) -> list[float]:
    """Per tick: median over ``calls`` in-order replays of the frame hook's clip work."""
    from envs.highway.actions import _EgoFrameHook

    per_tick: list[list[float]] = []
    for ep in cap.episodes:
        # the ego's state at each decided tick: the provider call of the same tick
        ego = ep.ego[: len(ep.envelopes)]  # provider call i is the scene of decision i
        runs = []
        for _ in range(calls):
            v, feed = _StandIn(), _Feed()
            hook = _EgoFrameHook(v, feed, cap.frame_dt)
            ts = []
            for env, (acc, speed, lane, target) in zip(ep.envelopes, ego):
                v.action["acceleration"], v.speed = acc, speed
                v.lane_index, v.target_lane_index = lane, target
                feed.envelope = env
                t0 = perf()
                hook(None)
                ts.append(perf() - t0)
            runs.append(ts)
        per_tick += [list(x) for x in zip(*runs)]
    return [statistics.median(x) * 1e6 for x in per_tick]


# ---- full stack, interleaved with the plain env ------------------------------------------------


@dataclass
class StackRun:
    """One interleaved run of the plain env and the full stack."""

    plain_ms: float
    full_ms: float
    tick_us: list  # in situ: the shield's frame ticks that decided anew [us]
    ticks_per_step: float
    tick_ms: float  # time in those frame ticks, per step [ms]

    @property
    def overhead_pct(self) -> float:
        """(full - plain) / plain of the mean step times [%]."""
        return (self.full_ms - self.plain_ms) / self.plain_ms * 100.0


class _TimedFrameTick:
    """Times the shield's frame tick (only the calls that decide anew are kept)."""

    def __init__(self, shield) -> None:
        self.shield, self.inner = shield, shield._frame_tick
        self.times: list[float] = []

    def __call__(self, lane_sides=()):
        before = self.shield._last
        t0 = perf()
        env = self.inner(lane_sides)
        dt = perf() - t0
        if self.shield._last is not before:
            self.times.append(dt * 1e6)
        return env


def make_pair(env_id: str):
    from envs.factory import StackSpec, make_env
    from shield.wrappers import CRIShield
    from shield.wrappers.chain import find_wrapper

    plain = make_env(env_id)
    full = make_env(env_id, StackSpec(shield="cri", reward=True, observation=True))
    shield = find_wrapper(full, CRIShield)
    timer = _TimedFrameTick(shield)
    shield._frame_tick = timer  # the hook is attached at reset, with this instance attribute
    return plain, full, timer


def interleaved(pair, seeds: list[int], steps: int, backend: str, rng_seed: int) -> StackRun:
    """One interleaved run: ``steps`` steps of each env over ``seeds`` (same actions, same seeds)."""
    from shield.cri import fast

    plain, full, timer = pair
    timer.times = []
    per_seed = max(steps // len(seeds), 1)
    t = {"plain": 0.0, "full": 0.0}
    n = 0
    with fast.use_backend(backend):
        for seed in seeds:
            rng = np.random.default_rng(rng_seed + seed)
            actions = rng.integers(plain.action_space.n, size=per_seed)
            nxt = {"plain": seed, "full": seed}
            envs = {"plain": plain, "full": full}
            for name in envs:
                envs[name].reset(seed=seed)
            for k, a in enumerate(actions):
                order = ("plain", "full") if k % 2 == 0 else ("full", "plain")
                for name in order:
                    e = envs[name]
                    t0 = perf()
                    _, _, term, trunc, _ = e.step(int(a))
                    t[name] += perf() - t0
                    if term or trunc:
                        nxt[name] += 1000
                        e.reset(seed=nxt[name])
                n += 1
    ticks = list(timer.times)
    return StackRun(t["plain"] / n * 1e3, t["full"] / n * 1e3, ticks, len(ticks) / n, sum(ticks) / n / 1e3)


class _Timed:
    """Calls ``fn`` and appends its time to ``sink`` (times ``scale``: 1e6 for microseconds)."""

    def __init__(self, fn: Callable, sink: list, scale: float = 1e6) -> None:
        self.fn, self.sink, self.scale = fn, sink, scale

    def __call__(self, *args, **kwargs):
        t0 = perf()
        out = self.fn(*args, **kwargs)
        self.sink.append((perf() - t0) * self.scale)
        return out


class _TimedDecider:
    """The shield's decider with ``decide`` timed."""

    def __init__(self, inner: Any, sink: list) -> None:
        self.inner, self.sink = inner, sink

    def reset(self) -> None:
        self.inner.reset()

    def decide(self, tick):
        t0 = perf()
        out = self.inner.decide(tick)
        self.sink.append((perf() - t0) * 1e6)
        return out


#: Labels of the in-situ timings, in the order printed.
IN_SITU_LABELS = {
    "scene": "scene extraction",
    "track": "track memory update",
    "assess": "assessment",
    "decide": "decision",
    "predict": "decision: prediction",
    "kinematics": "decision: conflict test",
    "tick": "frame tick (the four + glue)",
}


IN_SITU = tuple(IN_SITU_LABELS)


def in_situ(env_id: str, seeds: list[int], steps: int, backend: str, rng_seed: int) -> dict[str, list[float]]:
    """Each component timed where it runs: inside the full stack's env steps (cold caches).

    The scene provider, ``TrackMemory.update``, ``shield.wrappers.state``'s ``assess``, the decider and
    the frame tick are wrapped by timers (about 0.2 us each) for ``steps`` steps per seed; a
    separate pass, so that the overhead runs carry no timers but the frame tick's.
    """
    import shield.filter.deciders as deciders_mod
    import shield.wrappers.state as state_mod
    from envs.factory import StackSpec, make_env
    from shield.cri import fast
    from shield.wrappers import CRIShield
    from shield.wrappers.chain import find_wrapper

    t: dict[str, list[float]] = {k: [] for k in IN_SITU}
    env = make_env(env_id, StackSpec(shield="cri", reward=True, observation=True))
    shield = find_wrapper(env, CRIShield)
    shield.cri_state.provider = _Timed(shield.cri_state.provider, t["scene"])
    shield.tracker.update = _Timed(shield.tracker.update, t["track"])
    shield.decider = _TimedDecider(shield.decider, t["decide"])
    timer = _TimedFrameTick(shield)
    shield._frame_tick = timer
    original = state_mod.assess
    state_mod.assess = _Timed(original, t["assess"])
    parts = {k: getattr(deciders_mod, k) for k in DECISION_PARTS}
    for k, fn in parts.items():
        setattr(deciders_mod, k, _Timed(fn, t[k]))
    try:
        with fast.use_backend(backend):
            for seed in seeds:
                rng = np.random.default_rng(rng_seed + seed)
                env.reset(seed=seed)
                for a in rng.integers(env.action_space.n, size=steps):
                    _, _, term, trunc, _ = env.step(int(a))
                    if term or trunc:
                        env.reset(seed=int(rng.integers(1 << 30)))
    finally:
        state_mod.assess = original
        for k, fn in parts.items():
            setattr(deciders_mod, k, fn)
        env.close()
    t["tick"] = timer.times
    return t


# ---- report ------------------------------------------------------------------------------------


def _q(xs: list[float], q: float) -> float:
    return float(np.quantile(np.asarray(xs, dtype=float), q)) if xs else float("nan")


def _cell(xs: list[float]) -> str:
    return f"{_q(xs, 0.5):7.1f} {_q(xs, 0.9):7.1f}" if xs else f"{'-':>7} {'-':>7}"


def _spread(xs: list[float], fmt: str = "{:.2f}") -> str:
    v = sorted(xs)
    return " / ".join(fmt.format(x) for x in (v[0], statistics.median(v), v[-1]))


def _print_capture_summary(cap: Capture) -> None:
    """How many ticks and episodes were captured, objects per scene, ticks asking for a lane change."""
    n_obj = [len(t.scene.objects) for ep in cap.episodes for t in ep.ticks]
    n_ticks = len(n_obj)
    lane = sum(1 for ep in cap.episodes for t in ep.ticks if t.lane_change)
    print(
        f"  captured {n_ticks} ticks in {len(cap.episodes)} episodes; objects per scene (remembered "
        f"ones included): median {statistics.median(n_obj):.0f}, min {min(n_obj)}, max {max(n_obj)}; "
        f"{lane} ticks with a lane change asked for"
    )


def _time_backend_components(cap: Capture, calls: int) -> dict[str, dict[str, list[float]]]:
    """Per backend: the track memory, the assessment (all objects, the 10 nearest), the decision [us]."""
    rows: dict[str, dict[str, list[float]]] = {}
    for b in BACKENDS:
        rows[b] = {
            "tracks": time_tracks(cap, calls, b),
            "assess": time_assess(cap, calls, b),
            "assess10": time_assess(cap, calls, b, nearest=10),
        }
    for b, times in time_decide(cap, calls).items():
        rows[b].update(times)
    return rows


def _ratio(a: list[float], b: list[float]) -> str:
    """The ratio numpy / numba of the medians: the kernels' speed-up in the same run."""
    if not a or not b or _q(a, 0.5) <= 0:
        return f"{'-':>6}"
    return f"{_q(b, 0.5) / _q(a, 0.5):5.2f}x"


def _row(label: str, a: list[float], b: list[float], target: str = "") -> None:
    """One table row: the numba column, the numpy column, their ratio, the target."""
    print(f"  {label:44s} {_cell(a)}   {_cell(b)}   {_ratio(a, b)}   {target}")


def _print_tick_total(
    scene: list[float], adapt: list[float], rows: dict[str, dict[str, list[float]]]
) -> None:
    """The per-tick sum of the components' medians, per backend, against the target."""
    tot = {
        b: statistics.median(scene)
        + statistics.median(rows[b]["tracks"])
        + statistics.median(rows[b]["assess"])
        + statistics.median(rows[b]["decide"])
        + statistics.median(adapt)
        for b in BACKENDS
    }
    print(
        f"  {'per tick: sum of the medians above':44s} {tot['numba']:7.1f} {'':7}   "
        f"{tot['numpy']:7.1f} {'':7}   {tot['numpy'] / tot['numba']:5.2f}x   "
        f"<= {TARGET_TICK_US:.0f} us (reach for {TARGET_TICK_REACH_US:.0f})"
    )


def _print_in_situ(situ: dict[str, dict[str, list[float]]]) -> None:
    """Each component timed inside the full stack's env steps, per backend."""
    print("  in situ: each call timed inside the full stack's env steps (caches cold after the simulation):")
    for key, label in IN_SITU_LABELS.items():
        _row(f"in situ: {label}", situ["numba"][key], situ["numpy"][key])


def report_components(
    cap: Capture,
    calls: int,
    runs: dict[str, list[StackRun]] | None,
    situ: dict[str, dict[str, list[float]]] | None = None,
) -> None:
    """The per-tick rows: each component on the captured ticks, then in situ."""
    _print_capture_summary(cap)
    scene, adapt = time_scene(cap), time_adapt(cap, calls)
    rows = _time_backend_components(cap, calls)
    head = f"{'numba':>7} {'(p90)':>7}   {'numpy':>7} {'(p90)':>7}   {'ratio':>6}"
    print(f"  {'per tick [us]':44s} {head}   target (issue 18)")
    _row("scene extraction (highway_scene)", scene, scene)
    _row("track memory update (TrackMemory.update)", rows["numba"]["tracks"], rows["numpy"]["tracks"])
    _row("assessment (shield.cri.assess)", rows["numba"]["assess"], rows["numpy"]["assess"])
    _row(
        "assessment, 10 nearest objects",
        rows["numba"]["assess10"],
        rows["numpy"]["assess10"],
        f"<= {TARGET_ASSESS_10_US:.0f} us",
    )
    _row("decision (decider.decide)", rows["numba"]["decide"], rows["numpy"]["decide"])
    for key, label in (*DECISION_PARTS.items(), ("rules", "rules and the rest (less both)")):
        _row(f"  decision: {label}", rows["numba"][key], rows["numpy"][key])
    _row("adaptation (frame hook's clip work)", adapt, adapt)
    _print_tick_total(scene, adapt, rows)
    if runs:
        ticks = {b: [x for r in runs[b] for x in r.tick_us] for b in BACKENDS}
        _row(
            "per tick in situ (frame tick, full-stack runs)",
            ticks["numba"],
            ticks["numpy"],
            f"<= {TARGET_TICK_IN_SITU_US:.0f} us (no adaptation)",
        )
    _row("per step, once: action spec + side + apply", cap.step_us, cap.step_us)
    if situ:
        _print_in_situ(situ)


def report_stack(env_id: str, runs: dict[str, list[StackRun]], steps: int, seeds: list[int]) -> None:
    """The full-stack rows: step times, overhead and the frame ticks' share, per backend."""
    k = len(next(iter(runs.values())))
    print(
        f"  full stack (CRIShield at control rate + CRIReward + CRIObservation) vs plain, interleaved; "
        f"{steps} steps over seeds {seeds}, {k} runs: min / median / max"
    )
    target = TARGET_STACK_PCT.get(env_id, "")
    for b in BACKENDS:
        rs = runs[b]
        plain, full = _spread([r.plain_ms for r in rs]), _spread([r.full_ms for r in rs])
        ticks = _spread([r.ticks_per_step for r in rs], "{:.1f}")
        print(f"    {b}: plain step {plain} ms, full step {full} ms, {ticks} decided frame ticks a step")
        pct = _spread([r.overhead_pct for r in rs])
        extra = _spread([(r.full_ms - r.plain_ms) * 1e3 for r in rs], "{:.0f}")
        print(f"    overhead {b}: {pct} % of a plain step ({extra} us a step)   target {target}")
        share = _spread([r.tick_ms / r.plain_ms * 100.0 for r in rs])
        print(f"      of it in the decided frame ticks inside the env step: {share} % of a plain step")


def _machine() -> str:
    try:
        load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - not on every OS
        load = "n/a"
    import numba

    return (
        f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, "
        f"{os.cpu_count()} CPUs, load average {load}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", action="append", choices=ENVS, help="env id (repeatable; default: both)")
    ap.add_argument("--steps", type=int, default=300, help="steps of each env per run, over all seeds")
    ap.add_argument("--seeds", type=int, default=3, help="number of seeds (seed, seed + 1, ...)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3, help="interleaved runs per backend")
    ap.add_argument(
        "--capture-steps", type=int, default=40, help="steps per seed captured for the components"
    )
    ap.add_argument("--calls", type=int, default=15, help="timed calls (or replays) per tick and component")
    ap.add_argument("--quick", action="store_true", help="a few steps of everything (smoke test)")
    args = ap.parse_args(argv)
    if args.quick:
        args.steps, args.seeds, args.repeats, args.capture_steps, args.calls = 4, 1, 1, 2, 3
    for name in ("steps", "seeds", "repeats", "capture_steps", "calls"):
        if getattr(args, name) < 1:
            print(
                f"error: --{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}", file=sys.stderr
            )
            return 2
    from shield.cri import fast

    try:
        import numba  # noqa: F401
    except ImportError:
        print(
            'error: bench_wrapper compares the compiled kernel: pip install -e ".[fast]" (numba)',
            file=sys.stderr,
        )
        return 2
    envs = args.env or list(ENVS)
    seeds = [args.seed + i for i in range(args.seeds)]
    print(f"bench_wrapper: {_machine()}")
    print(f"  compiled kernel: {fast.backend_reason()}; timer time.perf_counter")
    for env_id in envs:
        cap = capture(env_id, seeds, args.capture_steps, args.calls)
        print(f"== {env_id}: {cap.frames} simulation frames (control ticks) per step")
        pair = make_pair(env_id)
        interleaved(pair, seeds[:1], 2, "numba", args.seed)  # warm up (kernel, caches)
        runs: dict[str, list[StackRun]] = {b: [] for b in BACKENDS}
        for r in range(args.repeats):
            for b in BACKENDS if r % 2 == 0 else BACKENDS[::-1]:
                runs[b].append(interleaved(pair, seeds, args.steps, b, args.seed))
        steps = max(args.capture_steps // 2, 1)
        situ = {b: in_situ(env_id, seeds, steps, b, args.seed) for b in BACKENDS}
        report_components(cap, args.calls, runs, situ)
        report_stack(env_id, runs, max(args.steps // len(seeds), 1) * len(seeds), seeds)
        for e in pair[:2]:
            e.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
