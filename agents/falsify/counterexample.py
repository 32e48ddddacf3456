"""Counterexamples as reproducible YAML, their replay and their figure.

A counterexample file (``format: 1``) holds what replays it exactly: ``target``, ``shield``,
``params`` (every parameter of the target's space), ``seed`` (the episode's: the noise's seed),
and, for the record, ``commit`` (the git commit that found it), ``robustness`` [m] (what the
episode measured then), ``feasible`` and ``oracle_plan`` (the oracle's verdict), ``found_by``
(sampler, search seed, trial number). ``cri-shield rollout --scenario FILE [--record]`` replays
one (:func:`replay`) and, with ``--record``, draws it (:func:`figure`).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from agents.falsify.episode import Evaluation, Trace, evaluate, robustness, rollout
from agents.falsify.space import Target, build, check_params, family_point
from agents.fsutil import atomic_path, atomic_write_text
from shield.cri.checks import integer_at_least
from shield.filter.contracts import ShieldKind

if TYPE_CHECKING:
    from agents.falsify.search import FalsifySettings

FORMAT = 1
REPRODUCED_TOL = 1e-6  # [m] a replay reproduces a counterexample when |rho - rho_recorded| <= this


@dataclass(frozen=True)
class Counterexample:
    """One counterexample (module docstring for the fields)."""

    target: Target
    shield: ShieldKind
    params: Mapping[str, float]
    seed: int
    robustness: float
    feasible: bool | None = None
    oracle_plan: str | None = None
    commit: str = "unknown"
    found_by: Mapping[str, object] = field(default_factory=dict)
    note: str = ""

    def to_yaml(self) -> str:
        """The YAML text of the file."""
        doc = {
            "format": FORMAT,
            "target": self.target.value,
            "shield": self.shield.value,
            "params": {k: float(v) for k, v in self.params.items()},
            "seed": self.seed,
            "robustness": float(self.robustness),
            "feasible": self.feasible,
            "oracle_plan": self.oracle_plan,
            "commit": self.commit,
            "found_by": dict(self.found_by),
            "note": self.note,
        }
        return yaml.safe_dump(doc, sort_keys=False)


def _enum(where: str, enum: Any, value: object) -> Any:
    try:
        return enum(value)
    except ValueError:
        raise ValueError(f"{where} must be one of {[e.value for e in enum]}, got {value!r}") from None


def load(path: str | Path) -> Counterexample:
    """Read a counterexample file, or a one-line ValueError naming the bad field."""
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"--scenario {p}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"--scenario {p}: not YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"--scenario {p}: not a counterexample file (format: {FORMAT} missing)")
    target = _enum(f"{p}: target", Target, doc.get("target"))
    shield = _enum(f"{p}: shield", ShieldKind, doc.get("shield"))  # none: what the driver alone does
    params = doc.get("params")
    if not isinstance(params, dict):
        raise ValueError(f"{p}: params must be a mapping, got {params!r}")
    rho = doc.get("robustness")
    if not isinstance(rho, int | float) or isinstance(rho, bool) or not math.isfinite(rho):
        raise ValueError(f"{p}: robustness must be a finite number, got {rho!r}")
    return Counterexample(
        target=target,
        shield=shield,
        params=check_params(target, params),
        seed=integer_at_least(f"{p}: seed", doc.get("seed"), 0),
        robustness=float(rho),
        feasible=doc.get("feasible"),
        oracle_plan=doc.get("oracle_plan"),
        commit=str(doc.get("commit", "unknown")),
        found_by=dict(doc.get("found_by") or {}),
        note=str(doc.get("note") or ""),
    )


def replay(cx: Counterexample) -> Evaluation:
    """Run the counterexample again (same target, shield, parameters and seed)."""
    return evaluate(cx.target, cx.shield, dict(cx.params), cx.seed)


def reproduces(cx: Counterexample, ev: Evaluation) -> bool:
    """Whether a replay's robustness is the recorded one (within :data:`REPRODUCED_TOL`)."""
    return abs(ev.robustness - cx.robustness) <= REPRODUCED_TOL


def save_collision(
    run: Path, settings: FalsifySettings, number: int, params: dict[str, float], seed: int, ev: Evaluation
) -> Path:
    """Write ``run/counterexamples/NNNN.yaml`` for a collision of trial ``number``."""
    from agents.train.ppo import git_commit

    cx = Counterexample(
        target=Target(settings.target),
        shield=ShieldKind(settings.shield),
        params=params,
        seed=seed,
        robustness=ev.robustness,
        feasible=ev.feasible,
        oracle_plan=ev.oracle_plan,
        commit=git_commit() or "unknown",
        found_by={"sampler": settings.sampler, "search_seed": settings.seed, "trial": number},
    )
    return atomic_write_text(run / "counterexamples" / f"{number:04d}.yaml", cx.to_yaml())


def trace(cx: Counterexample) -> Trace:
    """A battery counterexample's episode trace (for the figure)."""
    case, faults = build(cx.target, dict(cx.params))
    return rollout(case, cx.shield, faults, cx.seed)


@dataclass(frozen=True)
class Drawn:
    """What the figure draws of a replayed episode (either kind of target).

    Attributes:
        ego: The ego's path [m] (n x 2).
        others: Each other road user's records (time [s], x [m], y [m]), k of each.
        times: Time of each ego record [s].
        speeds: The ego's speed [m/s] at each.
        crash: Where and when the ego collided ((x, y, t); None without a collision).
        robustness: The episode's robustness [m].
    """

    ego: list[tuple[float, float]]
    others: list[list[tuple[float, float, float]]]
    times: list[float]
    speeds: list[float]
    crash: tuple[float, float, float] | None
    robustness: float


def drawn(cx: Counterexample) -> Drawn:
    """Replay the counterexample and keep what its figure draws."""
    if cx.target.is_family:
        from agents.falsify import family

        ft = family.rollout(family_point(cx.target, dict(cx.params)), cx.shield, cx.seed)
        ego = [(e[0], e[1]) for e in ft.ego]
        crash = (*ego[ft.times.index(ft.crash_time)], ft.crash_time) if ft.crash_time is not None else None
        others = list(ft.others.values())
        return Drawn(ego, others, ft.times, [e[2] for e in ft.ego], crash, family.robustness(ft))
    tr = trace(cx)
    ego = [(e[0], e[1]) for e in tr.ego]
    others = [
        [(t, *a[i]) for t, a in zip(tr.times, tr.actors, strict=True)] for i in range(len(tr.actors[0]))
    ]
    crash = (*ego[-1], tr.crash_time) if tr.crashed and tr.crash_time is not None else None
    return Drawn(ego, others, tr.times, [e[2] for e in tr.ego], crash, robustness(tr))


def _plane(ax: Any, cx: Counterexample, d: Drawn, style: str = "r--", alpha: float = 1.0) -> None:
    """The paths of the ego and the road users in the road plane, on ``ax``."""
    ax.plot([p[0] for p in d.ego], [p[1] for p in d.ego], "b-", alpha=alpha, label="ego")
    for i, path in enumerate(d.others):
        label = "road users" if i == 0 else None
        ax.plot([p[1] for p in path], [p[2] for p in path], style, lw=0.8, alpha=alpha, label=label)
    if d.crash is not None:
        ax.plot([d.crash[0]], [d.crash[1]], "kx", ms=10, label=f"collision at {d.crash[2]:.1f} s")
    if cx.target.is_family:  # junctions and rings: keep the road's shape
        ax.set_aspect("equal", adjustable="datalim")
    ax.invert_yaxis()  # y is positive to the ego's right
    ax.set(xlabel="x [m]", ylabel="y [m] (right +)", title=f"{cx.target} / {cx.shield}")


def figure(cx: Counterexample, out: str | Path, d: Drawn | None = None) -> Path:
    """Draw the replayed episode: paths in the road plane, and ego speed over time (PNG).

    ``d``: the replay to draw (default: replay it now).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = drawn(cx) if d is None else d
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.6))
    _plane(ax, cx, d)
    ax.legend(fontsize=7)
    bx.plot(d.times, d.speeds, "b-", label="ego speed [m/s]")
    bx.set(xlabel="t [s]", title=f"robustness {d.robustness:.3f} m")
    bx.legend(fontsize=7)
    fig.tight_layout()
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return out


def position_at(
    path: list[tuple[float, float, float]], t: float, tol: float = 0.5
) -> tuple[float, float] | None:
    """A road user's position [m] at ``t`` [s]: its last record at or before ``t``, if within ``tol`` [s].

    None where it has no such record (not on the road then).
    """
    i = bisect.bisect_right([r[0] for r in path], t + 1e-9) - 1
    if i < 0 or t - path[i][0] > tol:
        return None
    return path[i][1], path[i][2]


def animation(cx: Counterexample, out: str | Path, d: Drawn | None = None, frames: int = 60) -> Path:
    """Animate the replayed episode in the road plane at real speed (GIF, at most ``frames`` frames).

    Every road user is a dot over its faint path; the title counts the time and marks the
    collision. ``d``: the replay to draw (default: replay it now).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from PIL import Image

    d = drawn(cx) if d is None else d
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    _plane(ax, cx, d, style="r-", alpha=0.25)
    (ego_dot,) = ax.plot([], [], "bo", ms=7)
    (others_dot,) = ax.plot([], [], "ro", ms=5)
    ax.legend(fontsize=7, loc="upper right")
    idx = sorted({round(x) for x in np.linspace(0, len(d.times) - 1, max(min(frames, len(d.times)), 1))})
    images = []
    for k in idx:
        t = d.times[k]
        ego_dot.set_data([d.ego[k][0]], [d.ego[k][1]])
        seen = [p for p in (position_at(path, t) for path in d.others) if p is not None]
        others_dot.set_data([p[0] for p in seen], [p[1] for p in seen])
        hit = d.crash is not None and t >= d.crash[2] - 1e-9
        ax.set_title(f"{cx.target} / {cx.shield}: t = {t:.1f} s" + (" (collision)" if hit else ""))
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
        images.append(Image.fromarray(rgba).convert("RGB").quantize(64))
    plt.close(fig)
    span = d.times[idx[-1]] - d.times[idx[0]]
    ms = max(int(1000 * span / max(len(idx) - 1, 1)), 20)
    out = Path(out)
    with atomic_path(out) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=ms, loop=0)
    return out
