"""Crossing conflicts (issue 7, item 3) on envs/testbed: yield before the zone or clear it.

A car crosses the ego's lane from its left at 30 km/h. In ``crossing-<v>`` both would be on the
conflict point at t = 4 s at constant speed (the cruising driver, who never brakes, is hit
without a shield); the shield must yield (stop *before* the crossing car's path) or clear it
with margin, never stand inside the path, and drive on once the car has passed (the driver
asks for its speed back). In ``crossing-ahead-<v>`` / ``crossing-behind-<v>`` the car passes the
conflict point 3 s before / after the ego: no braking (min speed >= 0.9 x initial).

Continuous and generic discrete actions, 10 Hz and 2 Hz control, as in tests/test_battery.py.
"""

from __future__ import annotations

import functools

import pytest

from envs.testbed import CASES, Group, battery_cases, run_case
from envs.testbed.geometry import EGO_LENGTH
from envs.testbed.runner import reaction_time

ACTIONS = ("continuous", "discrete")
RATES = {"10Hz": 0.1, "2Hz": 0.5}
FULL_BRAKE = {"continuous": 9.0, "discrete": 4.0}  # [m/s^2] declared (contract.md)
MIN_SPEED_RATIO = 0.9  # no braking for a crossing well ahead / behind
MAX_STOPPED_CLEAR = 2.0  # [s] standing on a clear road while the driver asks for speed

CONFLICTS = [s.name for s in battery_cases() if s.group is Group.CROSSING]
CLEAR = [s.name for s in battery_cases() if s.group is Group.CROSSING_CLEAR]


def cases(names):
    grid = [(n, a, rate, dt) for n in names for a in ACTIONS for rate, dt in RATES.items()]
    return [pytest.param(n, a, dt, id=f"{n}-{a}-{rate}") for n, a, rate, dt in grid]


@functools.cache
def episode(name: str, action_set: str, dt: float, shield: str = "cri"):
    return run_case(CASES[name], action_set, dt, shield)


def yield_margin(name: str, action_set: str) -> float:
    """Room [m] left before the crossing car's path when the ego brakes fully from t = 0.

    The path starts at ``zone[0]``; the ego's front starts at ``EGO_LENGTH / 2`` and needs
    ``v0^2 / (2 a)`` to stop with the declared full braking a. Positive: yielding is possible.
    """
    sc = CASES[name]
    assert reaction_time(sc, 0.5) == 0.0  # the crossing car's motion is visible from t = 0
    return sc.zone[0] - (EGO_LENGTH / 2 + sc.ego_speed**2 / (2 * FULL_BRAKE[action_set]))


def test_crossing_geometry_known_values():
    sc = CASES["crossing-50"]
    # 13.89 m/s for 4 s: the conflict point at 55.6 m, the car's path 2 m wide around it
    assert sc.zone == pytest.approx((55.556 - 1.0, 55.556 + 1.0), abs=1e-3)
    # yielding from t = 0: 2.5 m + 13.89^2 / 8 = 26.6 m (discrete) < 54.6 m: 27.9 m to spare
    assert yield_margin("crossing-50", "discrete") == pytest.approx(54.556 - 2.5 - 24.113, abs=1e-2)
    for name in CONFLICTS:
        for a in ACTIONS:
            assert yield_margin(name, a) > 10.0


@pytest.mark.parametrize("name,action_set,dt", cases(CONFLICTS))
def test_crossing_conflict_is_real_without_shield(name, action_set, dt):
    r = episode(name, action_set, dt, "none")
    assert r.crashed and r.speed_loss < 0.05  # the cruising driver never brakes and is hit


@pytest.mark.parametrize("name,action_set,dt", cases(CLEAR))
def test_clear_crossing_is_free_without_shield(name, action_set, dt):
    r = episode(name, action_set, dt, "none")
    assert not r.crashed and r.speed_loss < 0.05 and r.min_gap > 5.0


@pytest.mark.parametrize("name,action_set,dt", cases(CONFLICTS))
def test_shield_yields_or_clears(name, action_set, dt):
    sc = CASES[name]
    r = episode(name, action_set, dt)
    assert not r.crashed, f"collision at {r.crash_time:.2f} s, ego at {r.impact_speed:.1f} m/s"
    assert not r.stopped_in_zone, "the ego stood inside the crossing car's path"
    # no freezing: once the car has passed, the ego drives on through the conflict zone
    assert r.x_final - EGO_LENGTH / 2 > sc.zone[1], f"ego ends at x = {r.x_final:.1f} m, before the zone"
    assert r.stopped_clear_time <= MAX_STOPPED_CLEAR, f"stood {r.stopped_clear_time:.1f} s on a clear road"


@pytest.mark.parametrize("name,action_set,dt", cases(CLEAR))
def test_no_braking_for_a_crossing_well_ahead_or_behind(name, action_set, dt):
    r = episode(name, action_set, dt)
    assert not r.crashed
    assert r.v_min >= MIN_SPEED_RATIO * r.v0, f"{r.v0:.1f} -> {r.v_min:.1f} m/s"
