"""The compiled track memory (shield.filter.fast_tracks.SlotStore) against the reference store.

The slot store runs its kernels as plain Python (``fast_tracks.PYTHON_KERNELS``) in every CI
stage and compiled where numba is installed (the ``[fast]`` stage); every comparison is exact
(``np.array_equal``: the same bits), not to a tolerance, since both stores do the same
arithmetic operation by operation (the module docstring says how).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shield import Ego, Objects, Road, Scene
from shield.cri import fast as cri_fast
from shield.cri.checks import SceneError
from shield.filter import fast_tracks
from shield.filter.fast_tracks import SlotStore, _pairwise
from shield.filter.params import TrackParams
from shield.filter.tracks import DequeStore, TrackMemory

try:
    import numba  # noqa: F401

    HAS_NUMBA = True
except ImportError:  # pragma: no cover - the [fast] stage has it
    HAS_NUMBA = False
needs_numba = pytest.mark.skipif(not HAS_NUMBA, reason="needs the [fast] extra (numba)")
PY = fast_tracks.PYTHON_KERNELS
EGO = Ego(0.0, 0.0, 0.0, 20.0)
ROAD = Road(30.0, 3, 4.0)


def _scenes(seed: int, ticks: int, objects: int, dt: tuple[float, float]) -> list[Scene]:
    """A random sequence of scenes: objects that brake, turn, wrap their heading past pi, vanish
    for a while and come back, and new ones; ticks ``dt`` apart (uniform in the range)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-60, 60, objects)
    y = rng.uniform(-12, 12, objects)
    h = rng.uniform(-math.pi, math.pi, objects)
    v = rng.uniform(0, 25, objects)
    a = rng.normal(0, 3, objects)
    w = rng.normal(0, 0.4, objects)
    size = rng.uniform(1, 6, (2, objects))
    away = np.zeros(objects, int)
    t, out = rng.uniform(0, 100), []
    for _ in range(ticks):
        step = rng.uniform(*dt)
        t += step
        v = np.maximum(v + a * step, 0.0)
        h = h + w * step
        x, y = x + v * np.cos(h) * step, y + v * np.sin(h) * step
        gone = np.where(rng.random(objects) < 0.08, rng.integers(1, 40, objects), 0)
        away = np.where(away > 0, away - 1, gone)
        shown = np.flatnonzero(away == 0)
        heading = (h[shown] + math.pi) % (2 * math.pi) - math.pi  # the wrap the unwrap undoes
        noise = rng.normal(0, 0.3, (4, shown.size))
        objs = Objects(
            x[shown] + noise[0],
            y[shown] + noise[1],
            heading,
            v[shown] * np.cos(h[shown]) + noise[2],
            v[shown] * np.sin(h[shown]) + noise[3],
            size[0, shown],
            size[1, shown],
            tuple(f"car{i}" for i in shown),
        )
        out.append(Scene(EGO, ROAD, objs, time=t))
    return out


def _params(draw_bits: int, brake: float, noise_k: float) -> TrackParams:
    flags = [bool(draw_bits >> k & 1) for k in range(5)]
    return TrackParams(
        horizon=1.5,
        window=0.4,
        coast_accel=flags[0],
        smooth_coast=flags[1],
        smooth_seen=flags[2],
        coast_others=flags[3],
        coast_brake=brake if flags[4] else 0.0,
        noise_k=noise_k,
    )


def _assert_same(scenes: list[Scene], params: TrackParams, kernels) -> int:
    """Both stores through the scenes, tick by tick: the same bits. Returns the kept objects seen."""
    ref, got = DequeStore(params), SlotStore(params, kernels)
    kept = 0
    for s in scenes:
        (rs, re), (gs, ge) = ref.update(s, float(s.time)), got.update(s, float(s.time))
        assert gs.objects.ids == rs.objects.ids
        assert np.array_equal(gs.objects.state, rs.objects.state)
        for name in ("accel", "yaw_rate", "velocity_std"):
            assert np.array_equal(getattr(ge, name), getattr(re, name), equal_nan=True), name
        kept += len(rs.objects) - len(s.objects)
    return kept


@settings(max_examples=25, deadline=None)
@given(
    st.integers(0, 2**31),
    st.integers(0, 31),
    st.sampled_from([(0.05, 0.1), (1 / 15, 1 / 15), (0.2, 0.25), (0.01, 0.03)]),
    st.sampled_from([0.0, 2.0, 8.0]),
    st.sampled_from([0.0, 1.0, 2.0]),
)
def test_python_kernels_equal_the_reference_store_to_the_bit(seed, bits, dt, brake, noise_k):
    # (0.01, 0.03) s: windows of 16 samples and more, which the store leaves to the reference
    scenes = _scenes(seed, 60, 12, dt)
    assert _assert_same(scenes, _params(bits, brake, noise_k), PY) > 0  # objects were kept


def test_the_store_grows_past_its_slots_and_samples():
    # 40 objects (16 slots to start with) at 200 Hz (80 samples in a 0.4 s window; 16 to start)
    scenes = _scenes(7, 120, 40, (0.005, 0.005))
    store = SlotStore(TrackParams(), PY)
    for s in scenes[:5]:
        store.update(s, float(s.time))
    assert store._samples.shape[0] >= 40
    assert _assert_same(scenes, TrackParams(), PY) > 0


@pytest.mark.parametrize("n", [1, 5, 7, 8, 9, 15, 16, 17, 24, 100, 128])
def test_pairwise_sum_is_numpys(n):
    a = np.random.default_rng(n).normal(size=n) * 10.0 ** np.arange(n) % 7
    assert _pairwise(a, n) == np.sum(a)


def test_duplicate_ids_are_refused_naming_the_id():
    one = np.ones(2)
    s = Scene(EGO, ROAD, Objects(one, one, one * 0, one, one, one, one, ("a", "a")), time=0.0)
    with pytest.raises(SceneError, match="objects.id.*'a' twice"):
        TrackMemory().update(s)


def test_objects_from_state_equal_the_constructor():
    s = _scenes(3, 1, 5, (0.1, 0.1))[0].objects
    got = Objects.from_state(s.state, s.ids)
    assert got.ids == s.ids and np.array_equal(got.state, s.state) and not got.state.flags.writeable
    assert all(np.array_equal(getattr(got, k), getattr(s, k)) for k in ("x", "vy", "width"))
    bad = s.state.copy()
    bad[5, 2] = 0.0
    with pytest.raises(SceneError, match=r"objects\[2\].length"):
        Objects.from_state(bad, s.ids)
    bad[5, 2] = math.nan
    with pytest.raises(SceneError, match=r"objects\[2\].length"):
        Objects.from_state(bad, s.ids)
    with pytest.raises(SceneError, match="objects.state"):
        Objects.from_state(s.state[:5], s.ids)


def test_the_estimates_follow_the_returned_scene():
    m = TrackMemory()
    for s in _scenes(5, 30, 8, (0.1, 0.1)):
        out = m.update(s)
        est = m.estimates
        assert est.accel.shape == est.yaw_rate.shape == est.velocity_std.shape == (len(out.objects),)
        assert m.accel == dict(zip(out.objects.ids, est.accel.tolist(), strict=True))
    m.reset()
    assert m.accel == {} and len(m.estimates.accel) == 0


def test_the_reference_store_runs_on_the_numpy_backend():
    with cri_fast.use_backend("numpy"):
        m = TrackMemory()
        m.update(_scenes(1, 1, 3, (0.1, 0.1))[0])
    assert isinstance(m._store, DequeStore)


@needs_numba
def test_compiled_kernels_equal_the_reference_store_to_the_bit():
    with cri_fast.use_backend("numba"):
        assert fast_tracks.active()
        m = TrackMemory()
        m.update(_scenes(1, 1, 3, (0.1, 0.1))[0])
        assert isinstance(m._store, SlotStore)
        for seed, dt in ((11, (1 / 15, 1 / 15)), (12, (0.2, 0.2)), (13, (0.01, 0.03)), (14, (0.05, 0.1))):
            for bits in (0, 31, 7, 21):
                assert _assert_same(_scenes(seed, 80, 14, dt), _params(bits, 2.0, 2.0), None) > 0


@needs_numba
@pytest.mark.parametrize(("env_id", "seed"), [("highway-fast-v0", 0), ("roundabout-v0", 102000)])
def test_a_shielded_episode_is_the_same_with_either_store(env_id, seed):
    from envs.factory import StackSpec, make_env

    def run(backend: str) -> list:
        with cri_fast.use_backend(backend):
            env = make_env(env_id, StackSpec(shield="cri"))
            env.reset(seed=seed)
            rng = np.random.default_rng(seed)
            rows = []
            for _ in range(12):
                obs, r, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
                rows.append((np.asarray(obs).tobytes(), r, info.get("cri"), info.get("shield")))
                if term or trunc:
                    break
            env.close()
            return rows

    assert run("numba") == run("numpy")
