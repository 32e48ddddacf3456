"""The control-rate shield's behaviour battery on envs/testbed, one Markdown table per scenario group.

Runs every battery scenario (Euro NCAP-like car-to-car rear CCRs / CCRm / CCRb, stop-and-go,
no-threat passes, crossings; on mapped roads: turns across and into the ego's lane at a junction,
a roundabout's entry and exit, oncoming traffic) for each shield kind x action set x control
rate and prints, per group: collisions / runs, collisions where the declared braking could have avoided one
("demanded", by ``envs.testbed.reference_avoidable``), the smallest gap [m], the highest impact
speed (relative) [km/h], the largest speed loss [%] (the groups where nothing conflicts), the
longest time stopped while the road ahead was clear [s], and whether every applied action lay in
the action space with its dtype.

Shield kinds: ``none``; ``cri`` (CRIShield, default decider); ``rule`` (decider
``shield.filter.rule_shield.RuleShield()``); ``floor`` (decider ``shield.filter.deciders.FloorDecider()``).

Usage:
    python scripts/battery.py [--shields none,cri,rule,floor] [--actions continuous,discrete]
        [--rates 10,2] [--scenarios NAME,GROUP,...] [--quick] [--json OUT [--traces]]

``--scenarios`` takes case names and group names (``turn-across``, ``oncoming``, ...) together.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from envs.testbed import ActionSet, Group, battery_cases, reference_avoidable, run_case  # noqa: E402
from envs.testbed.cases import MAP_NO_CONFLICT_GROUPS  # noqa: E402
from shield.cri.checks import is_finite_number  # noqa: E402
from shield.filter.contracts import ShieldKind  # noqa: E402

SPEED_LOSS_GROUPS = (Group.NO_THREAT, Group.CROSSING_CLEAR, *MAP_NO_CONFLICT_GROUPS)
#: --quick: one scenario per group
QUICK = (
    "CCRs-50",
    "CCRm-50",
    "CCRb-12m-6",
    "stop-and-go-50",
    "pass-parked-80",
    "crossing-50",
    "crossing-ahead-50",
)


class BadInput(ValueError):
    """A command-line value is invalid; the message names the option."""


def _choices(option: str, text: str, allowed: list[str]) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in items if t not in allowed]
    if bad or not items:
        raise BadInput(f"{option}: unknown value(s) {bad or [text]}; choose from {','.join(allowed)}")
    return items


def _rates(text: str) -> list[float]:
    try:
        hz = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise BadInput(f"--rates: {text!r} is not a comma-separated list of control rates in Hz") from None
    if not hz or not all(is_finite_number(h) and h > 0 for h in hz):
        raise BadInput(f"--rates: rates must be positive numbers [Hz], got {text!r}")
    return [1.0 / h for h in hz]


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shields", default="none,cri,rule,floor")
    ap.add_argument("--actions", default="continuous,discrete")
    ap.add_argument("--rates", default="10,2", help="control rates [Hz]")
    ap.add_argument("--scenarios", default="", help="names or groups (default: all)")
    ap.add_argument("--quick", action="store_true", help="one scenario per group (smoke run)")
    ap.add_argument("--json", default=None, help="write the rows and settings here")
    ap.add_argument("--traces", action="store_true", help="with --json: speed and position traces too")
    args = ap.parse_args(argv)
    args.shields = _choices("--shields", args.shields, [k.value for k in ShieldKind])
    args.actions = _choices("--actions", args.actions, [ActionSet.CONTINUOUS.value, ActionSet.DISCRETE.value])
    args.dts = _rates(args.rates)
    scenarios = battery_cases()
    if args.quick:
        scenarios = tuple(s for s in scenarios if s.name in QUICK)
    if args.scenarios:
        known = sorted({s.name for s in scenarios} | {s.group.value for s in scenarios})
        wanted = _choices("--scenarios", args.scenarios, known)
        scenarios = tuple(s for s in scenarios if s.name in wanted or s.group.value in wanted)
    args.scenario_list = scenarios
    return args


def run_all(args: argparse.Namespace) -> list[dict[str, Any]]:
    """One row per (shield, action set, rate, scenario)."""
    rows = []
    cases = [(a, dt, s) for a in args.actions for dt in args.dts for s in args.scenario_list]
    avoidable = {(a, dt, s.name): reference_avoidable(s, a, dt) for a, dt, s in cases}
    for kind in args.shields:
        for a, dt, s in cases:
            row = run_case(s, a, dt, kind).to_row(traces=args.traces)
            row["avoidable"] = avoidable[(a, dt, s.name)]
            if not math.isfinite(row["min_gap"]):
                row["min_gap"] = None
            rows.append(row)
    return rows


def _fmt(v: float | None, spec: str = ".1f") -> str:
    return "-" if v is None else format(v, spec)


def table(group: str, rows: list[dict[str, Any]]) -> str:
    head = (
        "| shield | actions | rate | collisions / runs | demanded collisions | min gap [m] "
        "| max impact [km/h] | max speed loss [%] | max stopped on clear road [s] | actions in space |"
    )
    lines = [f"### {group}", "", head, "|" + "---|" * 10]
    order = [k.value for k in ShieldKind]
    keys = sorted(
        {(r["shield"], r["action_set"], r["dt"]) for r in rows}, key=lambda k: (order.index(k[0]), k[1], k[2])
    )
    for shield, act, dt in keys:
        sel = [r for r in rows if (r["shield"], r["action_set"], r["dt"]) == (shield, act, dt)]
        crashes = [r for r in sel if r["crashed"]]
        gaps = [r["min_gap"] for r in sel if r["min_gap"] is not None]
        impacts = [r["impact_relative_speed"] * 3.6 for r in crashes]
        loss = (
            max(r["speed_loss"] for r in sel) * 100 if group in {g.value for g in SPEED_LOSS_GROUPS} else None
        )
        lines.append(
            f"| {shield} | {act} | {1 / dt:g} Hz | {len(crashes)} / {len(sel)} "
            f"| {sum(r['avoidable'] for r in crashes)} | {_fmt(min(gaps, default=None))} "
            f"| {_fmt(max(impacts, default=None))} | {_fmt(loss, '.0f')} "
            f"| {_fmt(max(r['stopped_clear_time'] for r in sel))} "
            f"| {'yes' if all(r['actions_ok'] for r in sel) else 'NO'} |"
        )
    return "\n".join(lines)


def write_json(path: str, data: dict[str, Any]) -> None:
    from agents.fsutil import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=1))


def main(argv: list[str] | None = None) -> int:
    try:
        args = parse(argv)
    except BadInput as e:
        print(f"battery.py: {e}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = run_all(args)
    groups = [g.value for g in Group if any(r["group"] == g.value for r in rows)]
    print(f"# Shield battery ({len(rows)} episodes, {time.perf_counter() - t0:.1f} s)\n")
    for g in groups:
        print(table(g, [r for r in rows if r["group"] == g]) + "\n")
    if args.json:
        settings = {
            "shields": args.shields,
            "actions": args.actions,
            "dts": args.dts,
            "scenarios": [s.name for s in args.scenario_list],
        }
        write_json(args.json, {"settings": settings, "rows": rows})
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
