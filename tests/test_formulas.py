"""Known values of the paper's formulas, computed by hand (the arithmetic is in the comments)."""

import math

import numpy as np
import pytest

from shield import CRIParams, Ego, Objects, Road, Scene, assess
from shield.cri import risk

P = CRIParams()


def scene(objs, speed=25.0, heading=0.0, limit=30.0, lanes=3, lane_width=4.0):
    return Scene(Ego(0.0, 0.0, heading, speed), Road(limit, lanes, lane_width), Objects.from_records(objs))


def car(x, y, heading=0.0, vx=0.0, vy=0.0, **kw):
    return {"x": x, "y": y, "heading": heading, "vx": vx, "vy": vy, **kw}


# ---- single formulas --------------------------------------------------------------------------


def test_d_rss_following():
    # 20*0.5 + 0.5*3*0.5^2 + ((20 + 0.5*3)^2 - 15^2) / (2*4)
    # = 10 + 0.375 + (462.25 - 225) / 8 = 10.375 + 29.65625 = 40.03125
    assert risk.d_rss(20.0, 15.0, 0.5, 3.0, 4.0) == pytest.approx(40.03125)


def test_d_rss_standstill_and_faster_front():
    # v_rear = 0: 0 + 0.375 + (1.5^2 - 0) / 8 = 0.375 + 0.28125 = 0.65625
    assert risk.d_rss(0.0, 0.0, 0.5, 3.0, 4.0) == pytest.approx(0.65625)
    # front much faster: 5 + 0.375 + (11.5^2 - 30^2)/8 = 5.375 + (132.25 - 900)/8 = -90.59375
    assert risk.d_rss(10.0, 30.0, 0.5, 3.0, 4.0) == pytest.approx(-90.59375)


@pytest.mark.parametrize(
    "theta,expected",
    [
        (0.0, 0.024471741852423234),  # 0.5 * (1 - cos(pi/10)) = 0.5 * (1 - 0.9510565163)
        (45.0, 0.5695865504800327),  # 0.5 * (1 - cos(45 pi / 101.25 + pi/10)) = 0.5*(1+0.139173)
        (90.0, 0.9996954135095479),  # 0.5 * (1 - cos(2.7925268 + 0.3141593)) = 0.5*(1+0.999391)
        (91.125, 1.0),  # the argument is exactly pi
        (180.0, 0.03640807271660634),  # 0.5 * (1 - cos(5.5850536 + 0.3141593)) = 0.5*(1-0.927184)
    ],
)
def test_f_orientation(theta, expected):
    assert risk.f_orientation(theta) == pytest.approx(expected, abs=1e-12)
    assert risk.f_orientation_rad(math.radians(theta)) == pytest.approx(expected, abs=1e-12)


def test_relative_heading_wraps():
    assert risk.relative_heading_deg(math.radians(350), math.radians(10)) == pytest.approx(20.0)
    assert risk.relative_heading_deg(-math.pi, math.pi) == pytest.approx(0.0, abs=1e-6)
    assert risk.relative_heading_deg(math.pi, 0.0) == pytest.approx(180.0)


def test_f_dir_approach_and_receding():
    # approaching: TTC = 30 / (5 + 0.001) = 5.998800; exp(-5.998800) = 0.0024817279
    assert risk.f_dir(30.0, -5.0, 1e-3) == pytest.approx(0.0024817278691983595)
    assert risk.f_dir(-30.0, 5.0, 1e-3) == pytest.approx(0.0024817278691983595)
    assert risk.f_dir(30.0, 5.0, 1e-3) == 0.0  # receding: p_dir > 0
    assert risk.f_dir(0.0, -5.0, 1e-3) == 0.0  # p_dir = 0 counts as non-approaching
    assert risk.f_dir(30.0, 0.0, 1e-3) == 0.0  # parallel


def test_f_dir_rounding_noise_is_no_approach():
    # a car in the ego's lane 4 mm off its centre line, lateral speed -7.8e-16 m/s: the rounding
    # noise of a heading of 4e-17 rad (measured, highway-env on an AVX-512 CPU); before V_STILL it
    # scored exp(-0.004 / 0.001) = 0.0183 or 0 by the noise's sign
    assert risk.f_dir(0.004, -7.8e-16, 1e-3) == 0.0
    assert risk.f_dir(-0.004, 7.8e-16, 1e-3) == 0.0
    assert risk.f_dir(0.004, -risk.V_STILL, 1e-3) == 0.0  # at the threshold: still
    # just above it the paper's value: TTC = 0.004 / (1e-6 + 1e-3) = 3.996004; exp(-3.996004) = 0.0183890
    assert risk.f_dir(0.004, -1e-6, 1e-3) == pytest.approx(0.018388975, rel=1e-6)
    assert risk.V_STILL == 1e-9


def test_f_speed():
    # z = 5 * (25 - 30) / 30 + 1.5 * 3 - 2 = -0.833333 + 2.5 = 1.666667; 1/(1+e^-z) = 0.8411309
    assert risk.f_speed(25.0, 30.0, 3) == pytest.approx(0.8411308951190849)
    assert risk.f_speed_scalar(25.0, 30.0, 3) == pytest.approx(0.8411308951190849)
    # at the limit on one lane: z = -0.5, 1/(1+e^0.5) = 0.3775407
    assert risk.f_speed(30.0, 30.0, 1) == pytest.approx(0.3775406687981454)
    assert risk.f_speed(1e6, 1.0, 100) == pytest.approx(1.0)  # no overflow


def test_fusion_and_modulation():
    # f = (0.2, 0.5, 0.1): spatial = 1 - 0.8*0.5*0.9 = 0.64; fused = 0.7*0.64 + 0.3*0.5 = 0.598
    assert risk.f_spatial(0.2, 0.5, 0.1) == pytest.approx(0.64)
    # speed_ref = 0.5, f_speed = 1: exp(0.5)/exp(0.5) = 1; f_speed = 0: exp(-1) = 0.367879
    assert risk.speed_modulation(1.0, 0.5) == pytest.approx(1.0)
    assert risk.speed_modulation(0.0, 0.5) == pytest.approx(math.exp(-1.0))
    assert risk.object_cri(0.64, 0.5, 1.0, 0.7) == pytest.approx(0.598)


def test_sector_index_boundaries():
    n = 8
    w = 2 * math.pi / n
    b = np.array([0.0, w / 2 - 1e-9, w / 2, -w / 2, -w / 2 - 1e-9, math.pi, -math.pi, math.pi / 2])
    assert risk.sector_index(b, n).tolist() == [0, 0, 1, 0, 7, 4, 4, 2]


def test_vector_max_fusion():
    centres = np.array(CRIParams().sector_centres)
    r = np.zeros(8)
    r[0], r[2] = 0.3, 0.4  # ahead and +90 deg: |(0.3, 0.4)| = 0.5
    rv, rm, final = risk.vector_max_fusion(r, centres, 0.7)
    assert rv == pytest.approx(0.5)
    assert rm == pytest.approx(0.4)
    assert final == pytest.approx(0.7 * 0.5 + 0.3 * 0.4)  # 0.47
    r = np.zeros(8)
    r[0] = r[4] = 0.5  # opposite sectors cancel in the vector
    rv, rm, final = risk.vector_max_fusion(r, centres, 0.7)
    assert rv == pytest.approx(0.0, abs=1e-12)
    assert final == pytest.approx(0.15)


def test_cri_final_bound():
    # eight sectors, four adjacent ones at 1, viewed from half-way between the middle two:
    # 2 * (cos 22.5 + cos 67.5) = 2 * (0.9238795 + 0.3826834) = 2.6131259;
    # 0.7 * 2.6131259 + 0.3 = 2.1291881
    assert CRIParams().cri_final_bound == pytest.approx(2.1291881508269275)
    r = np.array([1.0, 1.0, 1.0, 1.0, 0, 0, 0, 0])
    _, _, final = risk.vector_max_fusion(r, np.array(CRIParams().sector_centres), 0.7)
    assert final == pytest.approx(2.1291881508269275)


# ---- whole scenes ------------------------------------------------------------------------------

F0 = 0.024471741852423234  # f_orientation(0)
FS3 = 0.8411308951190849  # f_speed(25, 30, 3 lanes)
MOD3 = math.exp(FS3 - 0.5) / math.exp(0.5)  # 0.8531080


def test_following_slower_car():
    a = assess(scene([car(30.0, 0.0, vx=15.0)]))
    # lon = 30, v_lon = 15 - 25 = -10: TTC = 30/10.001 = 2.9997; f_lon = exp(-2.9997) = 0.049802
    f_lon = math.exp(-30.0 / 10.001)
    assert a.f_lon[0] == pytest.approx(f_lon)
    assert a.f_lat[0] == 0.0
    spatial = 1 - (1 - F0) * (1 - f_lon)  # 0.073055
    cri = (0.7 * spatial + 0.3 * f_lon) * MOD3  # 0.0660791 * 0.8531080 = 0.0563726
    assert a.cri_objects[0] == pytest.approx(cri)
    assert a.cri_objects[0] == pytest.approx(0.05637261460851539)
    assert a.in_envelope[0]
    assert a.sector[0] == 0 and a.dominant_sector == 0 and a.dominant_angle == 0.0
    # one sector: r_vector = r_max = R_0, CRI_final = R_0
    assert a.cri == pytest.approx(cri)
    # d_rss: 25*0.5 + 0.375 + ((26.5)^2 - 15^2)/8 = 12.875 + 477.25/8 = 12.875 + 59.65625
    assert a.d_rss[0] == pytest.approx(72.53125)


def test_head_on():
    a = assess(scene([car(60.0, 0.0, heading=math.pi, vx=-20.0)]))
    # theta = 180: f_or = 0.0364081; v_lon = -20 - 25 = -45: TTC = 60/45.001 = 1.333304
    f_lon = math.exp(-60.0 / 45.001)  # 0.263610
    f_or = 0.03640807271660634
    spatial = 1 - (1 - f_or) * (1 - f_lon)
    assert a.f_orientation[0] == pytest.approx(f_or)
    assert a.cri_objects[0] == pytest.approx((0.7 * spatial + 0.3 * f_lon) * MOD3)
    # oncoming counts as a stopped front: d_rss = 12.875 + 26.5^2/8 = 100.65625 >= 55 m gap
    assert a.d_rss[0] == pytest.approx(100.65625)
    assert a.in_envelope[0]


def test_cut_in_from_the_side():
    # highway-env: y < 0 is left. A car 12 m ahead, 3 m left, moving right at 3 m/s
    a = assess(scene([car(12.0, -3.0, heading=0.0, vx=22.0, vy=3.0)]))
    f_lon = math.exp(-12.0 / 3.001)  # v_lon = -3: TTC = 3.998667
    f_lat = math.exp(-3.0 / 3.001)  # lat = -3, v_lat = +3: approaching, TTC = 0.999667
    assert a.f_lon[0] == pytest.approx(f_lon)
    assert a.f_lat[0] == pytest.approx(f_lat)
    spatial = 1 - (1 - F0) * (1 - f_lon) * (1 - f_lat)
    assert a.cri_objects[0] == pytest.approx((0.7 * spatial + 0.3 * f_lat) * MOD3)
    # bearing atan2(-3, 12) = -14.04 deg: sector 0 (covers [-22.5, 22.5))
    assert a.sector[0] == 0


def test_crossing_car_uses_crossing_envelope():
    # ego at 8 m/s on a 1-lane road (lateral reach 2 m); crosser 15 m ahead, 12 m left, at 9 m/s
    s = Scene(
        Ego(0.0, 0.0, 0.0, 8.0),
        Road(10.0, 1, 4.0),
        Objects.from_records([car(15.0, -12.0, heading=math.pi / 2, vx=0.0, vy=9.0)]),
    )
    a = assess(s)
    # theta = 90: f_or = 0.9996954; v_lat = 9 toward the ego, TTC_lat = 12/9.001
    f_lat = math.exp(-12.0 / 9.001)
    f_lon = math.exp(-15.0 / 8.001)
    assert a.f_orientation[0] == pytest.approx(0.9996954135095479)
    assert a.f_lat[0] == pytest.approx(f_lat)
    assert a.f_lon[0] == pytest.approx(f_lon)
    # crossing stopping distance: 9*0.5 + 0.375 + (10.5^2)/8 = 4.875 + 13.78125 = 18.65625 m;
    # lateral gap = 12 - (5/2 + 2/2) = 8.5 m <= 18.66 -> inside
    assert a.in_envelope[0]
    assert not assess(s, CRIParams(crossing_envelope=False)).in_envelope[0]
    # bearing atan2(-12, 15) = -38.66 deg: sector 7 (front-left in highway-env)
    assert a.sector[0] == 7 and a.dominant_sector == 7
    assert a.dominant_angle == pytest.approx(-math.pi / 4)


def test_receding_and_parallel_cars():
    a = assess(scene([car(20.0, 0.0, vx=30.0), car(0.0, 4.0, vx=25.0)]))
    # receding ahead: p_lon = 20 * 5 > 0 -> f_lon = 0; parallel (same speed): no approach
    assert a.f_lon.tolist() == [0.0, 0.0]
    assert a.f_lat.tolist() == [0.0, 0.0]
    assert a.f_orientation == pytest.approx([F0, F0])
    # only orientation remains: (0.7*F0 + 0.3*F0) * MOD3 = F0 * MOD3
    assert a.cri_objects == pytest.approx([F0 * MOD3, F0 * MOD3])
    # the parallel car at lat +4 (right in highway-env) is in sector 2
    assert a.sector.tolist() == [0, 2]
    # the receding car is outside the envelope: d_rss = 12.875 + (26.5^2 - 30^2)/8 = -11.84 m,
    # so the reach is min_reach = 5 m < its 15 m bumper gap
    assert a.d_rss[0] == pytest.approx(12.875 + (26.5**2 - 900) / 8)
    assert a.in_envelope.tolist() == [False, True]
    # one sector: CRI_final = 0.7 * r + 0.3 * r = r
    assert a.cri == pytest.approx(F0 * MOD3)


def test_envelope_excludes_far_and_two_lanes_away():
    a = assess(scene([car(200.0, 0.0, vx=25.0), car(10.0, 8.0, vx=25.0), car(10.0, 4.0, vx=25.0)]))
    # 200 m ahead at the same speed: d_rss = 12.875 + (26.5^2 - 25^2)/8 = 22.53; far outside
    # two lanes away (8 m > 1.5 * 4 = 6 m): outside; the neighbour at 4 m: inside
    assert a.in_envelope.tolist() == [False, False, True]
    # every object's factors are still reported
    assert (a.cri_objects > 0).all()
    # only the neighbour (bearing atan2(4, 10) = 21.8 deg, sector 0) enters the sectors
    assert a.sectors[0] == pytest.approx(a.cri_objects[2])
    assert a.sectors[1:].tolist() == [0.0] * 7


def test_min_reach_at_standstill():
    s = scene([car(9.0, 0.0), car(11.0, 0.0)], speed=0.0)
    a = assess(s)
    # d_rss(0, 0) = 0.65625 < min_reach 5 m: bumper gaps 9 - 5 = 4 m (in), 11 - 5 = 6 m (out)
    assert a.in_envelope.tolist() == [True, False]


def test_no_objects():
    a = assess(scene([]))
    assert a.cri == 0.0 and a.dominant_sector == -1 and a.dominant_angle == 0.0
    assert a.sectors.tolist() == [0.0] * 8


def test_extent_variant_ignores_lateral_jitter_in_lane():
    # same lane, 40 m ahead, tiny lateral drift toward the ego: the paper's TTC_lat ~ 0
    objs = [car(40.0, 0.05, vx=25.0, vy=-0.5)]
    paper = assess(scene(objs))
    extent = assess(scene(objs), CRIParams(ttc_mode="extent"))
    # paper: TTC_lat = 0.05 / 0.501 = 0.0998, f_lat = 0.905 -> high risk from jitter
    assert paper.f_lat[0] == pytest.approx(math.exp(-0.05 / 0.501))
    # extent: the bodies already overlap laterally (|0.05| < 1 + 1), so that axis carries 0
    assert extent.f_lat[0] == 0.0
    assert extent.cri_objects[0] < 0.1 < paper.cri_objects[0]


def test_extent_variant_uses_gaps():
    # 30 m ahead, closing at 10 m/s: gap = 30 - (5/2 + 5/2) = 25 m, TTC = 25 / 10.001
    a = assess(scene([car(30.0, 0.0, vx=15.0)]), CRIParams(ttc_mode="extent"))
    assert a.f_lon[0] == pytest.approx(math.exp(-25.0 / 10.001))
    # contact (overlap on both axes) is factor 1
    b = assess(scene([car(3.0, 1.0, vx=25.0)]), CRIParams(ttc_mode="extent"))
    assert b.f_lon[0] == 1.0 and b.f_lat[0] == 1.0


def test_conflict_variant_separates_paths():
    p = CRIParams(ttc_mode="conflict")
    ego = Ego(0.0, 0.0, 0.0, 8.0)
    road = Road(10.0, 1, 4.0)
    # crossing car that reaches the ego's path together with the ego: contact
    hit = Objects.from_records([car(16.0, -16.0, heading=math.pi / 2, vy=8.0)])
    # crossing car that passes long after the ego: no contact, f_orientation gated to 0
    miss = Objects.from_records([car(16.0, -60.0, heading=math.pi / 2, vy=4.0)])
    a_hit = assess(Scene(ego, road, hit), p)
    a_miss = assess(Scene(ego, road, miss), p)
    # boxes: lon interval |16 - 8 t| < 3.5 -> t in (1.5625, 2.4375); lat |-16 + 8t| < 3.5 ->
    # t in (1.5625, 2.4375): first contact at t = 1.5625 s; lat enters last (ties go to lon)
    assert a_hit.f_lon[0] + a_hit.f_lat[0] == pytest.approx(math.exp(-1.5625))
    assert a_hit.f_orientation[0] == pytest.approx(0.9996954135095479)
    assert a_miss.f_orientation[0] == 0.0 and a_miss.cri_objects[0] == 0.0
    # the paper's index scores both crossing cars near 1 from orientation alone
    assert assess(Scene(ego, road, miss)).f_orientation[0] > 0.99


def test_dominant_ties_pick_lowest_index():
    a = assess(scene([car(0.0, 4.0, vx=25.0), car(0.0, -4.0, vx=25.0)]))
    assert a.sectors[2] == a.sectors[6] > 0
    assert a.dominant_sector == 2


def test_ttc_properties():
    a = assess(scene([car(30.0, 0.0, vx=15.0), car(30.0, 0.0, vx=35.0)]))
    assert a.ttc_lon[0] == pytest.approx(30.0 / 10.001)
    assert a.ttc_lon[1] == np.inf
