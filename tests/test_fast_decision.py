"""The compiled decision layer (shield.filter.fast) against the numpy reference.

The kernel tests run with and without numba: the plain-Python kernels
(``fast.PYTHON_KERNELS``) go through the same entry points as the compiled ones, so their
arithmetic is checked in every CI stage. The whole-path tests (``predict``, ``kinematics``,
``decide`` with the ``numba`` backend against ``numpy``) skip without numba. Floats to 1e-12,
flags, indices and shapes exactly (the two paths are in fact bit-identical: every
transcendental function stays a numpy call).
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shield import Ego, Objects, Road, Scene
from shield.cri import fast as cri_fast
from shield.cri.lanes import Lane, LaneMap
from shield.filter import fast
from shield.filter import kinematics as kin
from shield.filter import prediction as pred
from shield.filter.params import ShieldParams

TOL = 1e-12
PY = fast.PYTHON_KERNELS
P = ShieldParams()

try:
    import numba  # noqa: F401

    HAS_NUMBA = True
except ImportError:  # pragma: no cover - the [fast] stage has it
    HAS_NUMBA = False
needs_numba = pytest.mark.skipif(not HAS_NUMBA, reason="needs the [fast] extra (numba)")


def junction() -> LaneMap:
    """A straight approach ``a`` with two successors (straight on, a left quarter circle) and
    an oncoming lane ``b`` (as tests/test_prediction.py's, plus the oncoming lane)."""
    phi = np.linspace(-math.pi / 2, 0.0, 25)
    arc = np.stack([20.0 * np.cos(phi), 20.0 + 20.0 * np.sin(phi)], axis=1)
    left = np.vstack([arc, [[20.0, 100.0]]])
    return LaneMap.of(
        [
            Lane("a", np.array([[-100.0, 0.0], [0.0, 0.0]]), 4.0, ("straight", "left")),
            Lane("straight", np.array([[0.0, 0.0], [100.0, 0.0]]), 4.0),
            Lane("left", left, 4.0),
            Lane("b", np.array([[100.0, 4.0], [-100.0, 4.0]]), 4.0),
        ]
    )


MAP = junction()

# objects on the map's lanes (nearly aligned) and anywhere, so that every hypothesis kind, the
# off-road ends and every conflict flag are exercised
on_lane = st.tuples(
    st.floats(-90, 90), st.sampled_from([0.0, 4.0, 0.8, -1.0]), st.floats(-0.3, 0.3), st.floats(0, 20)
).map(lambda r: (r[0], r[1], r[2] + (math.pi if r[1] == 4.0 else 0.0), r[3]))
anywhere = st.tuples(st.floats(-80, 80), st.floats(-40, 40), st.floats(-4, 4), st.floats(0, 20))


@st.composite
def ticks(draw, max_objects=12):
    objs = draw(st.lists(st.one_of(on_lane, anywhere), max_size=max_objects))
    recs = [
        {
            "x": x,
            "y": y,
            "heading": h,
            "vx": v * math.cos(h),
            "vy": v * math.sin(h),
            "length": 5.0,
            "width": 2.0,
        }
        for x, y, h, v in objs
    ]
    n = len(recs)
    route = draw(st.sampled_from([(), ("a", "straight"), ("a", "left")]))
    lane_map = draw(st.sampled_from([None, MAP.with_route(route)]))
    ego = Ego(
        draw(st.floats(-60, -5)), draw(st.floats(-1, 1)), draw(st.floats(-0.2, 0.2)), draw(st.floats(0, 20))
    )
    yaw = np.array(draw(st.lists(st.floats(-0.6, 0.6), min_size=n, max_size=n)), dtype=float)
    acc = np.array(draw(st.lists(st.floats(-6, 2), min_size=n, max_size=n)), dtype=float)
    curvature = draw(st.sampled_from([0.0, 0.02, -0.05]))
    return Scene(ego, Road(15.0, 2, 4.0), Objects.from_records(recs), lane_map=lane_map), yaw, acc, curvature


def assert_same(a, b, where: str = "") -> None:
    """Floats to 1e-12 (absolute and relative), everything else exactly."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, where
    if a.dtype.kind == "f":
        np.testing.assert_allclose(b, a, rtol=TOL, atol=TOL, err_msg=where)
    else:
        np.testing.assert_array_equal(b, a, err_msg=where)


def assert_same_fields(ref, got) -> None:
    for f in dataclasses.fields(ref):
        if not f.compare:  # a cache (EgoPath.segments)
            continue
        a, b = getattr(ref, f.name), getattr(got, f.name)
        if dataclasses.is_dataclass(a):
            assert_same_fields(a, b)
        elif isinstance(a, np.ndarray):
            assert_same(a, b, f.name)
        else:
            assert a == b, f.name


def _reference(scene, yaw, acc, curvature):
    with cri_fast.use_backend("numpy"):
        hyp = pred.predict(scene, yaw, P, acc)
        hyp = hyp.select(hyp.plausibility >= P.plausibility_min)
        return hyp, kin.kinematics(scene, hyp, P, curvature)


# ---- the plain-Python kernels against numpy (every CI stage) ----------------------------------


@settings(max_examples=40, deadline=None)
@given(ticks())
def test_python_kernels_kinematics_equal_numpy(case):
    scene, yaw, acc, curvature = case
    hyp, ref = _reference(scene, yaw, acc, curvature)
    got = kin.compiled_kinematics(scene, hyp, P, ref.v, ref.path, kernels=PY)
    assert_same_fields(ref, got)
    spread = np.linspace(0.0, 0.5, len(scene.objects))  # occupancy windows widened per object
    with cri_fast.use_backend("numpy"):  # the floor's and the crossing rule's arithmetic
        need = [kin.required_decel(ref, P, 8.0, a) for a in (acc, None)]
        conflicts = [kin.crossing_conflicts(ref, P, a, r) for a in (0.0, 2.5) for r in (None, spread)]
    for a, want in zip((acc, None), need, strict=True):
        assert_same(want, kin.compiled_required_decel(ref, P, 8.0, a, kernels=PY), "a_req")
    cases = [(a, r) for a in (0.0, 2.5) for r in (None, spread)]
    for (a, r), want in zip(cases, conflicts, strict=True):
        assert_same_fields(want, kin.compiled_crossing_conflicts(ref, P, a, kernels=PY, spread=r))


@settings(max_examples=40, deadline=None)
@given(ticks())
def test_python_kernels_prediction_equal_numpy(case):
    scene, yaw, acc, _ = case
    g = pred.map_geometry(MAP)
    o = scene.objects
    v = np.hypot(o.vx, o.vy)
    h = np.where(v > 0.1, np.arctan2(o.vy, o.vx), o.heading)
    with cri_fast.use_backend("numpy"):
        on_ref = pred._on_lanes(g, o.x, o.y, h, P)
        hyp = pred.predict(scene, yaw, P, acc)
        ref = pred._off_road_ends(g, hyp, P)
    on_got = pred.compiled_on_lanes(g, o.x, o.y, h, P, kernels=PY)
    assert [r[:2] for r in on_got] == [r[:2] for r in on_ref]
    if on_ref:
        assert_same([r[2:] for r in on_ref], [r[2:] for r in on_got], "s0, d0")
        t = pred._times(P)
        with cri_fast.use_backend("numpy"):
            lane_ref = pred._lane_hypotheses(g, on_ref, v, acc, t, P)
        lane_got = pred.compiled_lane_hypotheses(g, on_ref, v, acc, t, P, kernels=PY)
        for name, a, b in zip(("obj", "x", "y", "heading", "member"), lane_ref, lane_got, strict=True):
            assert_same(a, b, name)
    # the kernel of _off_road_ends on the rows the numpy code checks (CV / CTRV of laned objects)
    free = hyp.kind != 2
    rows = np.flatnonzero(free & np.isin(hyp.obj, hyp.obj[~free]))
    checks = pred._check_times(hyp.t.shape[0], 4)
    got = pred.compiled_off_road(g, hyp, rows, checks, P, kernels=PY)
    assert_same(ref.x, got.x, "x")
    assert_same(ref.y, got.y, "y")


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.1, 30), min_size=2, max_size=20),
    st.lists(st.floats(-20, 600), min_size=1, max_size=30),
)
def test_python_interp_equals_numpy_interp(steps, xs):
    xp = np.concatenate([[0.0], np.cumsum(steps)])
    fx, fy = np.sin(xp) * 7.0, xp * 0.3 - 2.0
    q = np.asarray(xs, dtype=float)[None, :]
    for x in (q, xp[None, :]):  # arbitrary points, and exactly on the table's abscissae
        back = x - 0.25
        out = fast.interp(x, back, xp, fx, fy, kernels=PY)
        for i, (at, f) in enumerate([(x, fx), (x, fy), (x + 0.5, fx), (x + 0.5, fy), (back, fx), (back, fy)]):
            np.testing.assert_array_equal(out[i], np.interp(at, xp, f))


@settings(max_examples=60, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.integers(0, 2**31))
def test_python_nearest_equals_project(x, y, seed):
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(-10, 10, size=(int(rng.integers(2, 9)), 2)), axis=0)
    pts = pts[np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-3])]
    if len(pts) < 2:
        return
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    u = seg / seg_len[:, None]
    along, side, dist2 = pred.project(np.array([x]), np.array([y]), pts[:-1], u, seg_len)
    k = int(np.argmin(dist2[0]))
    c = np.ascontiguousarray
    got = fast.nearest(x, y, c(pts[:-1, 0]), c(pts[:-1, 1]), c(u[:, 0]), c(u[:, 1]), seg_len, kernels=PY)
    assert got == (k, float(along[0, k]), float(side[0, k]), float(dist2[0, k]))


def test_numpy_path_runs_without_the_kernels():
    lead = {"x": -20.0, "y": 0.0, "heading": 0.0, "vx": 5.0, "vy": 0.0}
    scene = Scene(Ego(-40.0, 0.0, 0.0, 10.0), Road(15.0, 2, 4.0), Objects.from_records([lead]), lane_map=MAP)
    with cri_fast.use_backend("numpy"):
        assert not fast.active()
        _, k = _reference(scene, None, None, 0.0)
    assert k.in_path.any()


# ---- the compiled path against numpy (the [fast] stage) ---------------------------------------


@needs_numba
@settings(max_examples=80, deadline=None)
@given(ticks())
def test_compiled_prediction_and_kinematics_equal_numpy(case):
    scene, yaw, acc, curvature = case
    hyp_ref, ref = _reference(scene, yaw, acc, curvature)
    with cri_fast.use_backend("numba"):
        assert fast.active(), fast.KERNELS.reason
        hyp = pred.predict(scene, yaw, P, acc)
        hyp = hyp.select(hyp.plausibility >= P.plausibility_min)
        got = kin.kinematics(scene, hyp, P, curvature)
    assert_same_fields(hyp_ref, hyp)
    assert_same_fields(ref, got)
    with cri_fast.use_backend("numba"):
        need, conflicts = kin.required_decel(got, P, 8.0, acc), kin.crossing_conflicts(got, P, 2.5)
    with cri_fast.use_backend("numpy"):
        assert_same(kin.required_decel(ref, P, 8.0, acc), need, "a_req")
        assert_same_fields(kin.crossing_conflicts(ref, P, 2.5), conflicts)


def _recorded(env_id: str, steps: int, seed: int):
    """The CRI shield's ticks of a short shielded episode (random meta-actions)."""
    from envs.factory import StackSpec, make_env
    from shield.wrappers import CRIShield
    from shield.wrappers.chain import find_wrapper

    env = make_env(env_id, StackSpec(shield="cri"))
    shield = find_wrapper(env, CRIShield)
    pristine = copy.deepcopy(shield.decider)
    seen = []
    real = shield.decider.decide
    shield.decider.decide = lambda t: (seen.append(t), real(t))[1]
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        if term or trunc:
            break
    env.close()
    return pristine, seen


@needs_numba
@pytest.mark.parametrize(
    ("env_id", "seed"), [("highway-fast-v0", 0), ("intersection-v0", 103000), ("roundabout-v0", 102000)]
)
def test_compiled_decisions_equal_numpy_on_recorded_scenes(env_id, seed):
    decider, seen = _recorded(env_id, 8, seed)
    assert seen
    envelopes = {}
    for backend in ("numpy", "numba"):
        d = copy.deepcopy(decider)
        d.reset()
        with cri_fast.use_backend(backend):
            envelopes[backend] = [d.decide(t) for t in seen]
    for a, b in zip(envelopes["numpy"], envelopes["numba"], strict=True):
        assert a == b
    for t in seen[::3]:
        acc = t.object_accel if t.object_accel is not None else np.zeros(len(t.scene.objects))
        hyp_ref, ref = _reference(t.scene, t.object_yaw_rate, acc, 0.01)
        with cri_fast.use_backend("numba"):
            hyp = pred.predict(t.scene, t.object_yaw_rate, P, acc)
            got = kin.kinematics(t.scene, hyp.select(hyp.plausibility >= P.plausibility_min), P, 0.01)
        assert_same_fields(ref, got)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**31))
def test_python_plausibility_equals_assemble(n, seed):
    rng = np.random.default_rng(seed)
    k = n + int(rng.integers(0, 3 * n))
    obj = np.concatenate([np.arange(n), rng.integers(0, n, k - n)])
    member = np.where(rng.random(k) < 0.3, 1.0, rng.random(k))
    w, a_obs = rng.normal(0, 0.3, n), rng.normal(0, 2, n)
    w_hyp, a_hyp = rng.normal(0, 0.3, k), np.minimum(rng.normal(0, 2, k), 0.0)
    parts = [
        (obj, np.zeros(k, int), np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3)), member, w_hyp, a_hyp)
    ]
    t = np.arange(3.0)
    with cri_fast.use_backend("numpy"):
        ref = pred._assemble(parts, w, None, a_obs, t, n, P)
    log_m = np.log(np.maximum(member, 1e-300))
    sigmas = (P.yaw_rate_sigma, P.accel_sigma)
    got = np.exp(fast.relative_log_q(log_m, obj, w, a_obs, w_hyp, a_hyp, sigmas, n, kernels=PY))
    assert_same(ref.plausibility, got, "plausibility")


def test_an_unknown_exit_is_handled_alike_in_both_paths():
    # a car crossing 40 m ahead at 2 m/s, still in the ego's path at the 4 s horizon: its exit
    # is unknown (exit_times: inf); the kernels and numpy give the same conflicts, a stop
    # before the zone (front 36.5 m, yield_gap 2 m: 10^2 / (2 * 34.5) m/s^2)
    rec = {"x": 40.0, "y": -6.0, "heading": math.pi / 2, "vx": 0.0, "vy": 2.0, "length": 5.0, "width": 2.0}
    scene = Scene(Ego(0.0, 0.0, 0.0, 10.0), Road(15.0, 2, 4.0), Objects.from_records([rec]))
    _, ref = _reference(scene, np.zeros(1), np.zeros(1), 0.0)
    assert ref.t_out[0] == pytest.approx(4.0) and kin.exit_times(ref, P)[0] == math.inf
    with cri_fast.use_backend("numpy"):
        want = kin.crossing_conflicts(ref, P, 1.0)
    assert want.a_yield[0] == pytest.approx(100.0 / 69.0, rel=1e-3)
    assert_same_fields(want, kin.compiled_crossing_conflicts(ref, P, 1.0, kernels=PY))
