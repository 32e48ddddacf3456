"""shield.filter.kinematics on hand-built scenes: the required deceleration and crossing conflicts.

Every expected value is computed by hand in the test from the formulas of the module docstring.
Geometry used throughout: the ego at the origin heading along +x (so ``lon = x``, ``lat = y``),
5 m x 2 m like every object. For an object with the ego's heading (or the opposite one) the
summed half lengths are ``(5 + 5) / 2 = 5 m`` and the summed half widths ``(2 + 2) / 2 = 2 m``,
so the bumper gap is ``x - 5``. For a crossing object (heading +-90 deg) both sums are
``(2 + 5) / 2 = 3.5 m``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shield import Ego, Objects, Road, Scene
from shield.filter.kinematics import (
    arrival_spread,
    arrival_window,
    crossing_conflicts,
    kinematics,
    required_decel,
)
from shield.filter.params import ShieldParams
from shield.filter.prediction import predict

P = ShieldParams()  # standstill_gap 2 m, lead_brake 6 m/s^2, path_margin 0.3 m, conflict_margin 1 s
MAX_BRAKE = 9.0  # [m/s^2]


def car(x, y, vx=0.0, vy=0.0, heading=0.0):
    """One 5 m x 2 m object (world frame = ego frame here)."""
    return {"x": x, "y": y, "vx": vx, "vy": vy, "heading": heading}


def kin(objs, v, curvature=0.0, params=P):
    s = Scene(Ego(0.0, 0.0, 0.0, v), Road(30.0, 3, 4.0), Objects.from_records(objs))
    hyp = predict(s, None, params)  # no map, no yaw rate: one constant-velocity hypothesis each
    assert len(hyp) == len(objs)
    return kinematics(s, hyp, params, curvature, MAX_BRAKE)


def a_req(objs, v, observed=None, max_brake=MAX_BRAKE, curvature=0.0):
    k = kin(objs, v, curvature)
    acc = None if observed is None else np.asarray(observed, dtype=float)
    return required_decel(k, P, max_brake, acc)


# --- required deceleration ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("gap", "v", "expected"),
    [
        (40.0, 20.0, 400.0 / (2 * 38.0)),  # 20^2 / (2 (40 - 2)) = 5.263 m/s^2
        (60.0, 20.0, 400.0 / (2 * 58.0)),  # 3.448 m/s^2
        (27.0, 20.0, 8.0),  # 400 / (2 * 25) = 8
        (12.0, 10.0, 100.0 / (2 * 10.0)),  # 5 m/s^2
    ],
)
def test_stopped_car_ahead(gap, v, expected):
    # a_req = v^2 / (2 (g - d_0 + 0)): a stopped object has v_o = 0
    need = a_req([car(gap + 5.0, 0.0)], v)
    assert need[0] == pytest.approx(expected, rel=1e-12)


def test_moving_lead_with_assumed_lead_brake():
    # lead at 10 m/s, gap 20 m, ego 20 m/s: room = 20 - 2 + 10^2 / (2 * 6) = 26.333 m
    # a_req = 400 / (2 * 26.333) = 7.595 m/s^2
    room = 20.0 - 2.0 + 100.0 / 12.0
    assert a_req([car(25.0, 0.0, vx=10.0)], 20.0)[0] == pytest.approx(400.0 / (2 * room), rel=1e-12)


def test_observed_harder_deceleration_replaces_lead_brake():
    # observed -8 m/s^2 (harder than lead_brake 6): room = 18 + 100 / 16 = 24.25 m
    room8 = 18.0 + 100.0 / 16.0
    assert a_req([car(25.0, 0.0, vx=10.0)], 20.0, [-8.0])[0] == pytest.approx(400.0 / (2 * room8))
    # observed -3 m/s^2 (milder) does not replace it: room 26.333 m as with no observation
    room6 = 18.0 + 100.0 / 12.0
    assert a_req([car(25.0, 0.0, vx=10.0)], 20.0, [-3.0])[0] == pytest.approx(400.0 / (2 * room6))
    # an implausible -20 m/s^2 is bounded at 12: room = 18 + 100 / 24 = 22.167 m
    room12 = 18.0 + 100.0 / 24.0
    assert a_req([car(25.0, 0.0, vx=10.0)], 20.0, [-20.0])[0] == pytest.approx(400.0 / (2 * room12))


def test_oncoming_object_in_path():
    # oncoming at 10 m/s, gap 80 m, ego 20 m/s, b_ego = 8: its travel while the ego stops is
    # 10 * 20 / 8 = 25 m; room = 80 - 2 - 25 = 53 m; a_req = 400 / 106 = 3.774 m/s^2
    objs = [car(85.0, 0.0, vx=-10.0, heading=math.pi)]
    assert a_req(objs, 20.0, max_brake=8.0)[0] == pytest.approx(400.0 / 106.0, rel=1e-12)


def test_used_up_gap_full_braking_while_moving_zero_at_standstill():
    # gap 1.5 m < standstill_gap 2 m: room < 0
    assert a_req([car(6.5, 0.0)], 5.0)[0] == MAX_BRAKE
    assert a_req([car(6.5, 0.0)], 0.0)[0] == 0.0


def test_objects_not_in_path_need_nothing():
    # next lane (lat 4 m: lateral gap 4 - 2 = 2 m > path_margin), behind, far to the side
    objs = [car(20.0, 4.0), car(20.0, -4.0), car(-20.0, 0.0, vx=25.0), car(30.0, 12.0)]
    k = kin(objs, 20.0)
    assert not k.in_path.any() and not k.entering.any()
    assert a_req(objs, 20.0).tolist() == [0.0, 0.0, 0.0, 0.0]


def test_entering_object_counts():
    # next lane, closing sideways at 2 m/s: lateral gap 2 m, t_enter = (2 - 0.3) / 2 = 0.85 s
    # <= entering_horizon 1.5 s; along the heading at 15 m/s: v_o = 15, gap 25 m
    # room = 25 - 2 + 15^2 / 12 = 41.75 m; a_req = 400 / 83.5 = 4.790 m/s^2
    objs = [car(30.0, 4.0, vx=15.0, vy=-2.0)]
    k = kin(objs, 20.0)
    assert k.entering[0] and not k.in_path[0]
    assert a_req(objs, 20.0)[0] == pytest.approx(400.0 / (2 * 41.75), rel=1e-12)
    # the same object moving away from the path is not entering
    assert a_req([car(30.0, 4.0, vx=15.0, vy=2.0)], 20.0)[0] == 0.0


def test_crossing_object_that_leaves_before_the_ego_arrives_is_not_a_leader():
    # crossing at 10 m/s, in the path now, 40 m ahead (gap 40 - 3.5 = 36.5 m), ego 10 m/s:
    # it leaves the path in (3.5 + 0.3) / 10 = 0.38 s; the ego arrives in 3.65 s > 0.38 + 1
    far = [car(40.0, 0.0, vy=10.0, heading=math.pi / 2)]
    assert not kin(far, 10.0).in_path[0]
    assert a_req(far, 10.0)[0] == 0.0
    # 10 m ahead (gap 6.5 m): the ego arrives in 0.65 s < 0.38 + 1: a leader, v_o = 0 along
    # the heading: a_req = 100 / (2 * (6.5 - 2)) = 11.11 m/s^2
    near = [car(10.0, 0.0, vy=10.0, heading=math.pi / 2)]
    assert kin(near, 10.0).in_path[0]
    assert a_req(near, 10.0)[0] == pytest.approx(100.0 / 9.0, rel=1e-12)


def test_curvature_puts_a_car_on_the_arc_in_the_path():
    # kappa 0.01 1/m: the path is the circle of radius 100 m; 40 m along it the car sits at
    # (sin(0.4), 1 - cos(0.4)) * 100 m = (38.94, 7.89) m, heading along the arc (0.4 rad)
    on_arc = [car(100.0 * math.sin(0.4), 100.0 * (1.0 - math.cos(0.4)), heading=0.4)]
    k = kin(on_arc, 20.0, curvature=0.01)
    assert k.lat_p[0] == pytest.approx(0.0, abs=1e-9) and k.in_path[0]
    # gap along the arc 40 - 5 = 35 m: a_req = 400 / (2 * 33) = 6.061 m/s^2 (the path is a
    # polyline of about 4 m chords, a little shorter than the arc: within 0.1 %)
    assert a_req(on_arc, 20.0, curvature=0.01)[0] == pytest.approx(400.0 / 66.0, rel=1e-3)
    # driving straight, the same car is two lanes over: nothing
    assert not kin(on_arc, 20.0).in_path[0]
    assert a_req(on_arc, 20.0)[0] == 0.0


def test_required_decel_empty_scene():
    assert a_req([], 20.0).shape == (0,)


# --- crossing conflicts -------------------------------------------------------------------


def crossing(lon, lat, u_lat, v=10.0, accel=1.0, within_horizon=True):
    """A crossing car at (lon, lat) moving sideways at u_lat [m/s]."""
    k = kin([car(lon, lat, vy=u_lat, heading=math.copysign(math.pi / 2, u_lat))], v)
    assert k.crossing[0] == within_horizon  # it reaches the path within predict_horizon
    return crossing_conflicts(k, P, accel)


def test_conflict_let_pass_branch():
    # car 20 m to the left, 30 m ahead, crossing at 10 m/s; ego at 10 m/s.
    # the car occupies the path (its body within path_margin 0.3 m of the ego's corridor)
    # t_in = (20 - 3.5 - 0.3) / 10 = 1.62 s to t_out = 23.8 / 10 = 2.38 s; the conflict point
    # x_c = 30 m; the ego occupies it (26.5 .. 33.5 m) 2.65 .. 3.35 s: overlap within 1 s ->
    # conflict. Clearing at 1 m/s^2: 33.5 m take (-10 + sqrt(100 + 67)) = 2.923 s, + 1 s >
    # 1.62 s: not clear -> yield. Let pass: arrive at front - yield_gap = 26.5 - 2 = 24.5 m
    # exactly at t_out + 1 = 3.38 s: a = 2 (v t - d) / t^2 = 2 (33.8 - 24.5) / 3.38^2 = 1.628
    # m/s^2 (still moving then: 10 - 1.628 * 3.38 = 4.50 m/s > 0), less than stopping
    # (100 / 49 = 2.04 m/s^2).
    c = crossing(30.0, -20.0, 10.0)
    assert c.conflict[0] and not c.inside[0] and not c.clear[0]
    assert c.t_object[0] == pytest.approx(1.62)
    assert c.a_yield[0] == pytest.approx(2 * (33.8 - 24.5) / 3.38**2, rel=1e-9)


def test_conflict_stop_before_zone_branch():
    # car 10 m to the left, 20 m ahead, crossing at 4 m/s; ego 10 m/s.
    # t_in = (10 - 3.5) / 4 = 1.625 s, t_out = 13.5 / 4 = 3.375 s; ego 1.65 .. 2.35 s: conflict.
    # Let pass would need 2 (10 * 4.375 - 14.5) / 4.375^2 = 3.06 m/s^2 but the ego would stop
    # before 4.375 s (10 - 3.06 * 4.375 < 0): so stop 2 m before the zone (16.5 m):
    # a = 10^2 / (2 * 14.5) = 3.448 m/s^2
    c = crossing(20.0, -10.0, 4.0)
    assert c.conflict[0] and not c.inside[0] and not c.clear[0]
    assert c.a_yield[0] == pytest.approx(100.0 / 29.0, rel=1e-9)


def test_car_passing_well_ahead_is_no_conflict():
    # t_in 0.15 s, t_out 0.85 s; the ego reaches the point (56.5 m) at 5.65 s > 0.85 + 1
    c = crossing(60.0, -5.0, 10.0)
    assert not c.conflict[0] and c.a_yield[0] == 0.0


def test_car_passing_well_behind_is_no_conflict():
    # the ego leaves the point (13.5 m) at 1.35 s; the car arrives at (60 - 3.5) / 10 = 5.65 s,
    # beyond the prediction horizon (4 s)
    c = crossing(10.0, -60.0, 10.0, within_horizon=False)
    assert not c.conflict[0] and c.a_yield[0] == 0.0


def test_car_moving_away_from_the_path_is_no_conflict():
    c = crossing(20.0, -10.0, -4.0, within_horizon=False)  # left of the path, moving further left
    assert not c.conflict[0]


def test_ego_inside_the_zone():
    # conflict point 2 m ahead: the ego's body spans it (front = 2 - 3.5 < 0 < back = 5.5)
    # and the car arrives at 0.65 s, before the ego (5.5 m at 10 m/s: 0.55 s) leaves + 1 s
    c = crossing(2.0, -10.0, 10.0)
    assert c.conflict[0] and c.inside[0] and not c.clear[0] and c.a_yield[0] == 0.0


def test_clearing_with_acceleration():
    # car 26.5 m to the left, 10 m ahead, at 10 m/s: arrives t_in = (26.5 - 3.5) / 10 = 2.3 s.
    # Keeping 10 m/s the ego leaves the zone (13.5 m) at 1.35 s, + 1 s = 2.35 s > 2.3 s: a
    # conflict. With 1 m/s^2: 13.5 m in -10 + sqrt(100 + 27) = 1.269 s, + 1 = 2.269 <= 2.3: clear.
    c = crossing(10.0, -26.5, 10.0, accel=1.0)
    assert c.conflict[0] and c.clear[0] and c.a_yield[0] == 0.0
    # from the other side, mirrored: the same
    c = crossing(10.0, 26.5, -10.0, accel=1.0)
    assert c.conflict[0] and c.clear[0]
    # without acceleration it cannot clear: yield; letting it pass first is impossible
    # (the ego would stop first), so stop 2 m before the zone (6.5 m): 100 / (2 * 4.5) m/s^2
    c = crossing(10.0, -26.5, 10.0, accel=0.0)
    assert c.conflict[0] and not c.clear[0]
    assert c.a_yield[0] == pytest.approx(100.0 / 9.0, rel=1e-9)


def test_conflicts_beyond_the_horizon_are_ignored():
    # arrives after (80 - 3.5) / 10 = 7.65 s > conflict_horizon 6 s (and predict_horizon)
    c = crossing(80.0, -80.0, 10.0, within_horizon=False)
    assert not c.conflict[0]


def test_no_crossing_traffic():
    k = kin([car(30.0, 0.0), car(20.0, 4.0, vx=20.0)], 20.0)
    c = crossing_conflicts(k, P, 1.0)
    assert not c.conflict.any() and c.a_yield.tolist() == [0.0, 0.0]
    assert np.isinf(c.t_object).all()


def test_arrival_spread_by_hand():
    # r = k sigma / max(|v|, 1 m/s), at most 1; conflict_std_k 2 by default
    speed, sigma = np.array([5.0, 0.5, 10.0]), np.array([0.5, 0.5, 20.0])
    assert arrival_spread(speed, sigma, P).tolist() == pytest.approx([0.2, 1.0, 1.0])
    p1 = dataclasses.replace(P, conflict_std_k=1.0)
    assert arrival_spread(speed, sigma, p1).tolist() == pytest.approx([0.1, 0.5, 1.0])
    assert arrival_spread(speed, None, P) is None
    assert arrival_spread(speed, sigma, dataclasses.replace(P, conflict_std_k=0.0)) is None


def test_arrival_window_widens_the_occupancy_by_hand():
    # the let-pass car above: occupies the path 1.62 .. 2.38 s; r = 0.1 -> 1.458 .. 2.618 s
    k = kin([car(30.0, -20.0, vy=10.0, heading=math.pi / 2)], 10.0)
    t_in, t_out = arrival_window(k, P, np.array([0.1]))
    assert (t_in[0], t_out[0]) == pytest.approx((1.62 * 0.9, 2.38 * 1.1))
    assert arrival_window(k, P, None)[0][0] == pytest.approx(1.62)


def test_an_uncertain_arrival_turns_a_pass_ahead_into_a_clear_or_a_yield():
    # ego at 15 m/s; a car 38.8 m to the right crossing at 10 m/s, 30 m ahead. The ego occupies
    # the zone (26.5 .. 33.5 m) 1.767 .. 2.233 s; the car enters the path at (38.8 - 3.8) / 10 =
    # 3.5 s, later than 2.233 + 1 s: no conflict. Accelerating at 1 m/s^2 the ego leaves the zone
    # after (-15 + sqrt(225 + 67)) / 1 = 2.088 s. A velocity uncertainty of 0.5 m/s (r = 0.1 at
    # k = 2): the car may enter at 3.15 s, within the margin, and 2.088 + 1 <= 3.15: clear it.
    # 1 m/s (r = 0.2): at 2.8 s, too soon to clear: a yield
    k = kin([car(30.0, -38.8, vy=10.0, heading=math.pi / 2)], 15.0)
    assert not crossing_conflicts(k, P, 1.0).conflict[0]
    c = crossing_conflicts(k, P, 1.0, arrival_spread(np.array([10.0]), np.array([0.5]), P))
    assert c.conflict[0] and c.clear[0] and c.t_object[0] == pytest.approx(3.15)
    c = crossing_conflicts(k, P, 1.0, arrival_spread(np.array([10.0]), np.array([1.0]), P))
    assert c.conflict[0] and not c.clear[0] and c.a_yield[0] > 0.0
