"""The fast assessment path (shield.cri.fast) against the numpy reference.

The kernel tests run with and without numba: without it ``fast.kernel_single`` and
``fast.kernel_batch`` run the kernels as plain Python, so their arithmetic is checked in every
CI stage. Tests that need the compiled kernel skip without numba; the fallback to the numpy
path is always tested (numba blocked in a subprocess).
"""

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shield import Assessment, CRIParams, Ego, Objects, Road, Scene, SceneBatch, assess, assess_batch
from shield.cri import fast

ROOT = Path(__file__).resolve().parents[1]
TOL = 1e-12

coord = st.floats(-150, 150, allow_nan=False)
angle = st.floats(-10, 10, allow_nan=False)
speed = st.floats(-40, 60, allow_nan=False)
size = st.floats(0.5, 20, allow_nan=False)
lane_y = st.sampled_from([-8.0, -4.0, 0.0, 4.0, 8.0])

# random objects anywhere, and highway-like ones (in lanes, nearly co-directional) so that the
# envelope, the approach checks and every ttc_mode branch are exercised
anywhere = st.tuples(coord, coord, angle, speed, speed, size, size)
in_lane = st.tuples(
    st.floats(-60, 60), lane_y, st.floats(-0.2, 0.2), st.floats(0, 35), st.floats(-2, 2), size, size
)


@st.composite
def scenes(draw, max_objects=32):
    objs = draw(st.lists(st.one_of(anywhere, in_lane), max_size=max_objects))
    arr = np.array(objs, dtype=float).reshape(-1, 7)
    ego = Ego(
        draw(st.floats(-5, 5)),
        draw(st.floats(-5, 5)),
        draw(angle),
        draw(st.floats(-5, 60)),
        draw(size),
        draw(size),
    )
    road = Road(draw(st.floats(0.5, 50)), draw(st.integers(1, 8)), draw(st.floats(2, 6)))
    return Scene(ego, road, Objects(*arr.T))


params = st.builds(
    CRIParams,
    alpha=st.floats(0, 1),
    beta=st.floats(0, 1),
    speed_ref=st.floats(0.5, 2),
    epsilon=st.floats(1e-6, 1),
    t_reaction=st.floats(0, 2),
    a_max=st.floats(0, 8),
    a_min=st.floats(0.5, 10),
    n_sectors=st.sampled_from([1, 2, 3, 4, 6, 8, 12, 16]),
    min_reach=st.floats(0, 20),
    lateral_lanes=st.floats(0, 3),
    crossing_envelope=st.booleans(),
    crossing_angle=st.floats(0, 90),
    ttc_mode=st.sampled_from(["paper", "extent", "conflict"]),
    conflict_horizon=st.floats(0.1, 20),
)


def numpy_assess(scene, p):
    with fast.use_backend("numpy"):
        return assess(scene, p)


def numpy_assess_batch(batch, p):
    with fast.use_backend("numpy"):
        return assess_batch(batch, p)


def assert_same(a: Assessment, b: Assessment, where=()):
    """Every field: same type, dtype and shape; floats to 1e-12, integers and booleans exactly."""
    for f in dataclasses.fields(Assessment):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if where and x is not None and np.ndim(x) > 0:
            x, y = x[where], y[where]
        assert type(x) is type(y), (f.name, type(x), type(y))
        if x is None:
            continue
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape, (f.name, x.dtype, y.dtype, x.shape, y.shape)
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, rtol=TOL, atol=TOL, err_msg=f.name)
        else:
            np.testing.assert_array_equal(x, y, err_msg=f.name)


@settings(max_examples=300, deadline=None)
@given(scenes(), params)
def test_kernel_equals_numpy_single_path(s, p):
    assert_same(fast.kernel_single(s, p), numpy_assess(s, p))


@settings(max_examples=100, deadline=None)
@given(scenes(), st.sampled_from(["paper", "extent", "conflict"]), st.booleans())
def test_kernel_equals_numpy_for_each_mode_and_envelope(s, mode, crossing):
    p = CRIParams(ttc_mode=mode, crossing_envelope=crossing)
    assert_same(fast.kernel_single(s, p), numpy_assess(s, p))


@settings(max_examples=100, deadline=None)
@given(st.lists(scenes(max_objects=12), min_size=1, max_size=5), params)
def test_kernel_batch_equals_numpy_batch_and_single(scene_list, p):
    batch = SceneBatch.from_scenes(scene_list)
    kernel = fast.kernel_batch(batch, p)
    assert_same(kernel, numpy_assess_batch(batch, p))
    for i, s in enumerate(scene_list):
        one = fast.kernel_single(s, p)
        n = len(s.objects)
        for name in ("f_orientation", "f_lon", "f_lat", "f_spatial", "cri_objects", "d_rss", "bearing"):
            np.testing.assert_allclose(getattr(kernel, name)[i, :n], getattr(one, name), rtol=TOL, atol=TOL)
        assert kernel.in_envelope[i, :n].tolist() == one.in_envelope.tolist()
        assert kernel.sector[i, :n].tolist() == one.sector.tolist()
        np.testing.assert_allclose(kernel.sectors[i], one.sectors, rtol=TOL, atol=TOL)
        assert math.isclose(kernel.cri[i], one.cri, rel_tol=TOL, abs_tol=TOL)
        assert kernel.dominant_sector[i] == one.dominant_sector
        assert not kernel.in_envelope[i, n:].any()  # padding never counts


@settings(max_examples=100, deadline=None)
@given(scenes(), params)
def test_assess_dispatch_equals_batch_path(s, p):
    # whatever assess runs here (the compiled kernel with numba, numpy without) equals the batch path
    a = assess(s, p)
    b = numpy_assess_batch(SceneBatch.from_scenes([s]), p)
    n = len(s.objects)
    for name in ("f_orientation", "f_lon", "f_lat", "f_spatial", "cri_objects", "d_rss", "lon", "gap_lat"):
        np.testing.assert_allclose(
            getattr(a, name), getattr(b, name)[0, :n], rtol=TOL, atol=TOL, err_msg=name
        )
    assert a.in_envelope.tolist() == b.in_envelope[0, :n].tolist()
    assert a.sector.tolist() == b.sector[0, :n].tolist()
    assert math.isclose(a.cri, b.cri[0], rel_tol=TOL, abs_tol=TOL)
    assert a.dominant_sector == b.dominant_sector[0]


def test_known_scene_values_through_the_kernel():
    # tests/test_formulas.py::test_following_slower_car, through the kernel
    s = Scene(
        Ego(0.0, 0.0, 0.0, 25.0),
        Road(30.0, 3, 4.0),
        Objects.from_records([dict(x=30, y=0, heading=0, vx=15, vy=0)]),
    )
    a = fast.kernel_single(s, CRIParams())
    assert a.f_lon[0] == pytest.approx(math.exp(-30.0 / 10.001))
    assert a.cri_objects[0] == pytest.approx(0.05637261460851539)
    assert a.d_rss[0] == pytest.approx(72.53125)
    assert a.in_envelope[0] and a.sector[0] == 0 and a.dominant_sector == 0


def test_lateral_rounding_noise_scores_no_lateral_risk_on_both_paths():
    # a lead 4 mm off the ego's lane centre, its lateral speed the rounding noise of a heading of
    # 4e-17 rad (highway-env on an AVX-512 CPU): f_lat is 0 whatever the noise's sign
    for vy in (-7.8e-16, 0.0, 7.8e-16):
        s = Scene(
            Ego(0.0, 0.0, 0.0, 20.0),
            Road(30.0, 3, 4.0),
            Objects.from_records([dict(x=10.9, y=0.004, heading=0, vx=18.7, vy=vy)]),
        )
        for a in (fast.kernel_single(s, CRIParams()), numpy_assess(s, CRIParams())):
            assert a.f_lat[0] == 0.0, vy
            assert a.f_lon[0] == pytest.approx(math.exp(-10.9 / (1.3 + 1e-3)))


def test_empty_scene_and_empty_batch():
    s = Scene(Ego(0.0, 0.0, 0.0, 10.0), Road(30.0, 3))
    assert_same(fast.kernel_single(s, CRIParams()), numpy_assess(s, CRIParams()))
    a = fast.kernel_single(s, CRIParams())
    assert a.cri == 0.0 and a.dominant_sector == -1 and a.sectors.tolist() == [0.0] * 8
    batch = SceneBatch.from_scenes([s, s])
    assert_same(fast.kernel_batch(batch, CRIParams()), numpy_assess_batch(batch, CRIParams()))


def test_numpy_backend_is_the_reference_code():
    s = Scene(
        Ego(0.0, 0.0, 0.0, 25.0),
        Road(30.0, 3),
        Objects.from_records([dict(x=20, y=1, heading=0, vx=20, vy=0)]),
    )
    with fast.use_backend("numpy"):
        assert fast.active_backend() is fast.Backend.NUMPY
        assert fast.single(s, CRIParams()) is None
        assert fast.batch(SceneBatch.from_scenes([s]), CRIParams()) is None
        a = assess(s)
    from shield.cri.assess import _core

    e, r = s.ego, s.road
    ref = _core(
        (e.x, e.y, e.heading, e.speed, e.length, e.width),
        (r.speed_limit, 3.0, r.lane_width),
        s.objects.state,
        None,
        CRIParams(),
        batch=False,
    )
    for f in dataclasses.fields(Assessment):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(ref, f.name))


def test_large_scene_uses_numpy_path():
    rng = np.random.default_rng(0)
    n = fast.MAX_OBJECTS + 1
    s = Scene(Ego(0, 0, 0, 20), Road(30, 3), Objects(*rng.uniform(1, 30, (7, n))))
    assert fast.single(s, CRIParams()) is None
    assert_same(assess(s), numpy_assess(s, CRIParams()))


def test_set_backend_rejects_unknown_name():
    with pytest.raises(ValueError, match="backend must be one of"):
        fast.set_backend("cuda")


def _run(code, env_extra=None):
    env = {k: v for k, v in os.environ.items() if k != fast.ENV_NO_NUMBA}
    env.update(env_extra or {})
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=240
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


_PROBE = """
import json, sys
{prelude}
import shield
from shield.cri import fast
imported = "numba" in sys.modules
s = shield.Scene(shield.Ego(0, 0, 0, 25), shield.Road(30, 3),
                 shield.Objects.from_records([dict(x=20, y=1, heading=0, vx=20, vy=0)]))
a = shield.cri.assess(s)
backend, reason = fast.active_backend().value, fast.backend_reason()
try:
    fast.set_backend("numba")
    forced = "ok"
except RuntimeError as exc:
    forced = str(exc)
print(json.dumps(dict(numba_at_import=imported, backend=backend, reason=reason, cri=a.cri,
                      forced=forced)))
"""


def test_fallback_without_numba():
    # numba blocked: import shield and assess work, on the numpy path; asking for numba is a clear error
    res = _run(_PROBE.format(prelude="sys.modules['numba'] = None"))
    assert res["backend"] == "numpy" and "numba not available" in res["reason"]
    assert "backend 'numba' asked for" in res["forced"]
    s = Scene(Ego(0, 0, 0, 25), Road(30, 3), Objects.from_records([dict(x=20, y=1, heading=0, vx=20, vy=0)]))
    assert res["cri"] == numpy_assess(s, CRIParams()).cri


def test_env_var_forces_numpy_and_import_loads_no_numba():
    res = _run(_PROBE.format(prelude=""), {fast.ENV_NO_NUMBA: "1"})
    assert res["numba_at_import"] is False  # compiled (or loaded) on first use only
    assert res["backend"] == "numpy" and res["reason"] == "numpy path forced"


# ---- the compiled kernel (needs numba) -------------------------------------------------------


def test_numba_backend_dispatches_to_the_kernel():
    pytest.importorskip("numba")
    s = Scene(Ego(0, 0, 0, 25), Road(30, 3), Objects.from_records([dict(x=20, y=1, heading=0, vx=20, vy=0)]))
    with fast.use_backend("numba"):
        assert fast.active_backend() is fast.Backend.NUMBA
        assert fast.single(s, CRIParams()) is not None
        assert hasattr(fast._single, "signatures")  # a numba dispatcher, not the Python function
        assert_same(assess(s), numpy_assess(s, CRIParams()))


@settings(max_examples=20, deadline=None)
@given(st.lists(scenes(max_objects=12), min_size=1, max_size=40), params, st.integers(2, 4))
def test_threaded_batch_equals_the_serial_batch_exactly(scene_list, p, threads):
    pytest.importorskip("numba")
    batch = SceneBatch.from_scenes(scene_list)
    with fast.use_backend("numba"):
        serial, threaded = assess_batch(batch, p), assess_batch(batch, p, threads=threads)
    for f in dataclasses.fields(serial):
        x, y = getattr(serial, f.name), getattr(threaded, f.name)
        assert (x is None and y is None) or np.array_equal(x, y), f.name


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2"])
def test_batch_threads_must_be_a_positive_integer(threads):
    batch = SceneBatch.from_scenes([Scene(Ego(0, 0, 0, 25), Road(30, 3), Objects.empty())])
    with pytest.raises(ValueError, match=f"threads must be an integer >= 1, got {threads!r}"):
        assess_batch(batch, threads=threads)


def test_compiled_kernel_is_cached_for_new_processes():
    pytest.importorskip("numba")
    code = """
import json, shield
from shield.cri import fast
fast.set_backend("numba")
shield.cri.assess(shield.Scene(shield.Ego(0, 0, 0, 1), shield.Road(30, 3)))
print(json.dumps(dict(hits=sum(fast._single.stats.cache_hits.values()))))
"""
    _run(code)  # compiles and writes the cache if it is not there yet
    assert _run(code)["hits"] >= 1


def test_bench_cri_prints_both_paths_the_scalar_path_and_the_scene_cut():
    from helpers import run_ok

    out = run_ok(
        "scripts/bench_cri.py", "--repeats", "20", "--batch", "8", "--runs", "1", "--python", "--scene"
    )
    assert "numpy highway" in out and "M objects/s" in out and "start-up (fresh process)" in out
    if fast.active_backend() is fast.Backend.NUMBA:
        assert "fast, 2 threads:" in out
    assert "python kernel,   10 objects" in out
    assert "200 vehicles" in out and "with the cut" in out
