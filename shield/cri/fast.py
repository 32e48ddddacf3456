"""Fast CRI assessment: one compiled loop over the objects instead of ~80 numpy calls.

:func:`shield.cri.assess` spends its time in numpy's per-call overhead on tiny arrays, not in
arithmetic (about 100 flops per object). This module computes the same :class:`Assessment`
with scalar code, one object at a time, compiled by numba when the optional extra is installed
(``pip install -e ".[fast]"``). The numpy code in :mod:`shield.cri.assess` stays the reference and
the fallback:

* ``shield.cri.assess`` uses the compiled kernel for scenes of up to :data:`MAX_OBJECTS` objects
  and ``shield.assess_batch`` for every batch, when numba can be imported; otherwise, or with
  the environment variable ``CRI_SHIELD_NO_NUMBA=1`` (read when the kernel is first needed),
  or after ``shield.cri.fast.set_backend("numpy")``, both run the numpy code.
* The kernel repeats the numpy code's arithmetic operation by operation, in the same order.
  It differs only where numpy's own SIMD exp / arccos / arctan2 round differently from the C
  library's (by at most one unit in the last place), in the summation order of R_vector
  (numpy's dot product), and in taking |cos theta| and sin theta of theta = arccos(c) as |c| and
  sqrt((1 - c)(1 + c)) instead of two more libm calls. The tests hold the two paths to 1e-12
  (absolute and relative) on random scenes for every ``ttc_mode`` and option, and the
  booleans and indices (envelope, sector, dominant sector) to exact equality.
* Nothing is imported or compiled when ``shield`` is imported: numba is imported and the
  kernel compiled (or loaded from numba's on-disk cache, ``cache=True``) on the first call.

Without numba the kernels below are plain Python (a "scalar path"); ``scripts/bench_cri.py
--python`` times them: already at 10 objects they are slower than the numpy code, so numpy, not
the scalar Python, is the fallback.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from shield.cri import risk
from shield.cri.enums import StrEnum
from shield.cri.params import CRIParams, TTCMode

if TYPE_CHECKING:  # pragma: no cover
    from shield.cri.assess import Assessment
    from shield.cri.scene import Scene, SceneBatch

#: Environment variable: "1" (or any non-empty value but "0") forces the numpy path.
ENV_NO_NUMBA = "CRI_SHIELD_NO_NUMBA"

#: Largest object count for which ``shield.cri.assess`` uses the kernel: the per-tick case of a
#: control-rate shield (issue 8). The kernel is also faster at 200 objects (``scripts/bench_cri.py``),
#: so raising this module attribute is safe; ``shield.assess_batch`` uses the kernel at any size.
MAX_OBJECTS = 32


class Backend(StrEnum):
    """Which code assesses: ``AUTO`` (numba when importable), ``NUMBA`` or ``NUMPY``."""

    AUTO = "auto"
    NUMBA = "numba"
    NUMPY = "numpy"


# Layout of the packed parameter vector (see _pack): scalars, then three tables of n values.
_ALPHA, _ALPHA_C, _BETA, _BETA_C, _EPS, _T, _K_HALF, _T_A, _TWO_AMIN = range(9)
_MIN_REACH, _CROSSING, _CROSS_RAD, _MODE, _HORIZON, _N_SEC, _SEC_SCALE, _SPEED_REF = range(9, 17)
_LAT_LANES = 17
_TABLES = 18
_MODES: dict[str, float] = {TTCMode.PAPER: 0.0, TTCMode.EXTENT: 1.0, TTCMode.CONFLICT: 2.0}
_BIG = 1e12  # +infinity in interval arithmetic, as in shield.cri.assess
_V_STILL = risk.V_STILL  # [m/s] no motion below it (a global: numba freezes it as a constant)
_ORIENT_SCALE_RAD = 180.0 / 101.25
_ORIENT_SHIFT = np.pi / 10.0
_HALF_PI = 0.5 * np.pi
_N_ROWS = 13  # float rows of the per-object output, in the order of _ROW_NAMES
_ROW_NAMES = (
    "f_orientation",
    "f_lon",
    "f_lat",
    "f_spatial",
    "cri_objects",
    "d_rss",
    "bearing",
    "lon",
    "lat",
    "v_lon",
    "v_lat",
    "gap_lon",
    "gap_lat",
)


# ---- scalar kernels (plain Python; compiled by numba in _compile) ------------------------------


def _f_dir(dp, v, eps):
    """risk.f_dir for one value: exp(-|dp| / (|v| + eps)) if dp * v < 0 and |v| > V_STILL, else 0."""
    f = math.exp(-(abs(dp) / (abs(v) + eps)))  # computed either way: a select, not a branch
    return f if (dp * v < 0.0) & (abs(v) > _V_STILL) else 0.0


def _interval(dp, v, s):
    """shield.cri.assess.contact_interval for one value: (enter, exit) of |dp + v t| < s [s]."""
    if abs(v) > _V_STILL:
        t1 = (-s - dp) / v
        t2 = (s - dp) / v
        return min(t1, t2), max(t1, t2)
    if abs(dp) < s:
        return -_BIG, _BIG
    return _BIG, -_BIG


def _d_rss(v_rear, v_front, q):
    """risk.d_rss with the packed parameters, the same operations in the same order."""
    w = v_rear + q[_T_A]
    return v_rear * q[_T] + q[_K_HALF] + (w * w - v_front * v_front) / q[_TWO_AMIN]


def _inside(lon, lat, v_obj_lon, v_lat, theta, gap_lon, gap_lat, ev_pos, lat_reach, q):
    """Safety-envelope test of one object (see shield.cri.assess); returns (d_rss, inside)."""
    vo_pos = max(v_obj_lon, 0.0)
    ahead = 1.0 if lon >= 0.0 else 0.0
    v_rear = vo_pos + ahead * (ev_pos - vo_pos)
    v_front = (ev_pos + vo_pos) - v_rear
    d = _d_rss(v_rear, v_front, q)
    in_lon = gap_lon <= max(d, q[_MIN_REACH])
    in_lat = abs(lat) <= lat_reach
    # crossing traffic, evaluated without branches (random headings mispredict them)
    sign = 1.0 if lat > 0.0 else (-1.0 if lat < 0.0 else 0.0)
    closing = max(-sign * v_lat, 0.0)
    crossing = (q[_CROSSING] > 0.0) & (abs(theta - _HALF_PI) <= q[_CROSS_RAD])
    in_cross = gap_lat <= max(_d_rss(closing, 0.0, q), q[_MIN_REACH])
    return d, in_lon & (in_lat | (crossing & in_cross))


def _factors(lon, lat, v_lon, v_lat, gap_lon, gap_lat, half_lon, half_lat, f_or, q):
    """(f_orientation, f_lon, f_lat) of one object for the packed ttc_mode."""
    eps = q[_EPS]
    mode = q[_MODE]
    if mode == 0.0:  # paper
        return f_or, _f_dir(lon, v_lon, eps), _f_dir(lat, v_lat, eps)
    if mode == 1.0:  # extent
        ov_lon, ov_lat = gap_lon < 0.0, gap_lat < 0.0
        if ov_lon and ov_lat:
            return f_or, 1.0, 1.0
        f_lon = 0.0 if ov_lon else _f_dir(math.copysign(max(gap_lon, 0.0), lon), v_lon, eps)
        f_lat = 0.0 if ov_lat else _f_dir(math.copysign(max(gap_lat, 0.0), lat), v_lat, eps)
        return f_or, f_lon, f_lat
    en_lon, ex_lon = _interval(lon, v_lon, half_lon)  # conflict
    en_lat, ex_lat = _interval(lat, v_lat, half_lat)
    enter = max(en_lon, en_lat)
    leave = min(ex_lon, ex_lat)
    if not (enter <= leave and leave >= 0.0 and enter <= q[_HORIZON]):
        return 0.0, 0.0, 0.0
    f_hit = math.exp(-max(enter, 0.0))
    if en_lon >= en_lat:
        return f_or, f_hit, 0.0
    return f_or, 0.0, f_hit


def _scene(ego, lat_reach, mod, state, lo, hi, mask, out, in_env, sec, sectors, q, pk):
    """Assess objects lo..hi-1 of ``state`` (7, M) around one ego; fills out/in_env/sec/sectors.

    Returns (r_vector, r_max, cri_final, dominant_sector, dominant_angle) of the scene.
    """
    ex, ey, eh, ev, el, ew = ego[0], ego[1], ego[2], ego[3], ego[4], ego[5]
    c, s = math.cos(eh), math.sin(eh)
    ev_pos = max(ev, 0.0)
    n = sectors.shape[0]
    for k in range(n):
        sectors[k] = 0.0
    for i in range(lo, hi):
        dx, dy = state[0, i] - ex, state[1, i] - ey
        vx, vy, length, width = state[3, i], state[4, i], state[5, i], state[6, i]
        lon = c * dx + s * dy
        lat = c * dy - s * dx
        v_obj_lon = c * vx + s * vy
        v_lon = v_obj_lon - ev
        v_lat = c * vy - s * vx
        cos_h = math.cos(state[2, i] - eh)
        theta = math.acos(cos_h)
        # |cos theta| and sin theta of theta = acos(cos_h) without two more libm calls (within
        # 1 ulp of numpy's np.cos(theta) and np.sin(theta); (1 - x)(1 + x) keeps 1 - x^2 exact)
        cos_t, sin_t = abs(cos_h), math.sqrt((1.0 - cos_h) * (1.0 + cos_h))
        half_lon = 0.5 * (length * cos_t + width * sin_t + el)
        half_lat = 0.5 * (length * sin_t + width * cos_t + ew)
        gap_lon = abs(lon) - half_lon
        gap_lat = abs(lat) - half_lat
        d, inside = _inside(lon, lat, v_obj_lon, v_lat, theta, gap_lon, gap_lat, ev_pos, lat_reach, q)
        inside = inside & mask[i]
        f_or = 0.5 - 0.5 * math.cos(theta * _ORIENT_SCALE_RAD + _ORIENT_SHIFT)
        f_or, f_lon, f_lat = _factors(lon, lat, v_lon, v_lat, gap_lon, gap_lat, half_lon, half_lat, f_or, q)
        spatial = 1.0 - (1.0 - f_or) * (1.0 - f_lon) * (1.0 - f_lat)
        cri = (q[_ALPHA] * spatial + q[_ALPHA_C] * max(max(f_or, f_lon), f_lat)) * mod
        bearing = math.atan2(lat, lon)
        # risk.sector_index: floor(bearing n / 2 pi + 1/2) mod n, the value being in (-n, n)
        k = int(math.floor(bearing * q[_SEC_SCALE] + 0.5))
        k = k + n if k < 0 else (k - n if k >= n else k)
        sectors[k] = max(sectors[k], cri if inside else 0.0)
        in_env[i], sec[i] = inside, k
        out[0, i], out[1, i], out[2, i], out[3, i], out[4, i] = f_or, f_lon, f_lat, spatial, cri
        out[5, i], out[6, i], out[7, i], out[8, i], out[9, i] = d, bearing, lon, lat, v_lon
        out[10, i], out[11, i], out[12, i] = v_lat, gap_lon, gap_lat
    return _fuse(sectors, q, pk)


def _fuse(sectors, q, pk):
    """(R_vector, R_max, CRI_final, dominant sector, its angle) of one scene's sector risks."""
    n = sectors.shape[0]
    rx, ry, r_max, dom = 0.0, 0.0, 0.0, -1
    for k in range(n):
        rx += sectors[k] * pk[_TABLES + k]
        ry += sectors[k] * pk[_TABLES + n + k]
        if sectors[k] > r_max:
            r_max, dom = sectors[k], k
    r_vector = math.hypot(rx, ry)
    angle = pk[_TABLES + 2 * n + dom] if dom >= 0 else 0.0
    final = q[_BETA] * r_vector + q[_BETA_C] * r_max
    return float(r_vector), float(r_max), float(final), dom, float(angle)  # floats in plain Python too


def _scalars(pk):
    """The packed scalar parameters as a tuple (registers in the compiled loop, not reloads)."""
    return (
        pk[0],
        pk[1],
        pk[2],
        pk[3],
        pk[4],
        pk[5],
        pk[6],
        pk[7],
        pk[8],
        pk[9],
        pk[10],
        pk[11],
        pk[12],
        pk[13],
        pk[14],
        pk[15],
        pk[16],
        pk[17],
    )


def _single(ex, ey, eh, ev, el, ew, limit, lanes, lane_w, state, pk):
    """One scene: allocates the outputs, returns them with the scene values."""
    lat_reach = lane_w * min(pk[_LAT_LANES], lanes - 0.5)
    m = state.shape[1]
    n = int(pk[_N_SEC])
    out = np.empty((_N_ROWS, m))
    in_env = np.empty(m, dtype=np.bool_)
    sec = np.empty(m, dtype=np.int64)
    sectors = np.empty(n)
    z = 5.0 * (ev - limit) / limit + 1.5 * lanes - 2.0  # risk.f_speed_scalar
    fs = 0.5 * (1.0 + math.tanh(0.5 * z))
    mod = float(math.exp(fs - pk[_SPEED_REF]) / math.exp(pk[_SPEED_REF]))
    ego = (ex, ey, eh, ev, el, ew)
    mask = np.ones(m, dtype=np.bool_)
    r_vector, r_max, final, dom, angle = _scene(
        ego, lat_reach, mod, state, 0, m, mask, out, in_env, sec, sectors, _scalars(pk), pk
    )
    return out, in_env, sec, sectors, r_vector, r_max, final, dom, angle, fs, mod


def _batch(ego, lat_reach, mod, state, mask, pk):
    """B scenes of N objects: ego (6, B), state (7, B * N), mask (B * N,).

    Its loop over the scenes is ``prange``: plain ``range`` here and in :func:`_compile`'s
    serial kernel; :func:`_batch_threads` compiles it again with ``parallel=True``, the scenes
    then shared among threads (each writes only its own slices, so the values are the same).
    """
    b = ego.shape[1]
    m = state.shape[1]
    per = m // b if b > 0 else 0
    n = int(pk[_N_SEC])
    out = np.empty((_N_ROWS, m))
    in_env = np.empty(m, dtype=np.bool_)
    sec = np.empty(m, dtype=np.int64)
    sectors = np.empty((b, n))
    scal = np.empty((4, b))
    dom = np.empty(b, dtype=np.int64)
    q = _scalars(pk)
    for j in prange(b):
        e = (ego[0, j], ego[1, j], ego[2, j], ego[3, j], ego[4, j], ego[5, j])
        lo = j * per
        rv, rm, final, d, angle = _scene(
            e, lat_reach[j], mod[j], state, lo, lo + per, mask, out, in_env, sec, sectors[j], q, pk
        )
        scal[0, j], scal[1, j], scal[2, j], scal[3, j], dom[j] = rv, rm, final, angle, d
    return out, in_env, sec, sectors, scal, dom


prange = range  # numba.prange in the threaded kernel (_batch_threads)
_ENTRY_POINTS = ("_single", "_batch")
_HELPERS = ("_f_dir", "_interval", "_d_rss", "_inside", "_factors", "_fuse", "_scene", "_scalars")
_KERNELS = (*_HELPERS, *_ENTRY_POINTS)  # callees first
#: The plain-Python kernels, kept before _compile replaces the module's names by compiled ones.
PYTHON_KERNELS = {name: globals()[name] for name in _KERNELS}


# ---- parameters, backend choice, compilation ----------------------------------------------------


def _pack(p: CRIParams) -> np.ndarray:
    """The parameters as one float vector (layout: the _ALPHA ... _TABLES indices)."""
    n = p.n_sectors
    centres = 2.0 * np.pi * np.arange(n) / n  # as shield.cri.assess._sector_tables
    head = [0.0] * _TABLES
    head[_ALPHA], head[_ALPHA_C] = p.alpha, 1.0 - p.alpha
    head[_BETA], head[_BETA_C] = p.beta, 1.0 - p.beta
    head[_EPS], head[_T] = p.epsilon, p.t_reaction
    head[_K_HALF] = 0.5 * p.a_max * p.t_reaction**2
    head[_T_A], head[_TWO_AMIN] = p.t_reaction * p.a_max, 2.0 * p.a_min
    head[_MIN_REACH] = p.min_reach
    head[_CROSSING] = 1.0 if p.crossing_envelope else 0.0
    head[_CROSS_RAD] = math.radians(p.crossing_angle)
    head[_MODE], head[_HORIZON] = _MODES[p.ttc_mode], p.conflict_horizon
    head[_N_SEC], head[_SEC_SCALE] = float(n), n / (2.0 * np.pi)
    head[_SPEED_REF], head[_LAT_LANES] = p.speed_ref, p.lateral_lanes
    packed = np.concatenate([head, np.cos(centres), np.sin(centres), risk.wrap_angle(centres)])
    packed.setflags(write=False)
    return packed


_PACKED: dict[int, tuple[CRIParams, np.ndarray]] = {}  # id(params) -> (params, packed)


def _packed(p: CRIParams) -> np.ndarray:
    # keyed by identity: hashing a 14-field dataclass costs more than the whole assessment
    hit = _PACKED.get(id(p))
    if hit is not None and hit[0] is p:
        return hit[1]
    if len(_PACKED) >= 64:
        _PACKED.clear()
    arr = _pack(p)
    _PACKED[id(p)] = (p, arr)
    return arr


class _State:
    backend: Backend = Backend.AUTO
    active: bool | None = None  # resolved on first use: whether the compiled kernel runs
    reason: str = "not loaded yet"


def _env_forces_numpy() -> bool:
    return os.environ.get(ENV_NO_NUMBA, "").strip() not in ("", "0")


def _compile() -> None:
    """Import numba and compile the kernels (from numba's cache when it has them)."""
    import numba

    g = globals()
    for name in _KERNELS:  # callees first: a kernel's callees must be compiled when it is typed
        inline: Literal["never", "always"] = "never" if name in _ENTRY_POINTS else "always"
        g[name] = numba.njit(cache=True, nogil=True, inline=inline)(PYTHON_KERNELS[name])
    try:  # compile (or load) the single-scene kernel now, with the argument types assess uses
        state = np.zeros((7, 1))
        state.setflags(write=False)
        _single(0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, state, _pack(_default_params()))
    except Exception:
        g.update(PYTHON_KERNELS)
        raise
    global _ASSESSMENT
    from shield.cri.assess import Assessment

    _ASSESSMENT = Assessment


def compile_kernels(kernels: dict[str, Any], inline: tuple[str, ...] = ()) -> dict[str, Any]:
    """Compile plain-Python kernels with numba's ``njit(cache=True, nogil=True)``.

    Shared with ``shield.filter.fast``: the numba import lives here, the filter imports none.
    ``inline``: the names compiled with ``inline="always"`` (small callees); the kernels in
    order, callees first. Raises ImportError without numba.
    """
    import numba

    out: dict[str, Any] = {}
    for name, fn in kernels.items():
        how: Literal["never", "always"] = "always" if name in inline else "never"
        out[name] = numba.njit(cache=True, nogil=True, inline=how)(fn)
    return out


class KernelModule:
    """The kernels of a ``shield.filter`` module, compiled on the first need, once a process.

    For the decision's and the track memory's kernels, which follow this module's switch
    (:func:`compiled`). Callees are looked up in the module's globals when numba types a
    caller, so the compiled kernels replace the plain ones there (``namespace``: the module's
    ``globals()``, the plain kernels in order, callees first). On any failure the plain ones are
    put back, a RuntimeWarning says why, and the module's numpy path runs.

    Args:
        namespace: The module's ``globals()``.
        kernels: Its plain-Python kernels by name, callees first.
        inline: The names compiled with ``inline="always"`` (small callees).
        warm_up: Name of the module's function that calls every entry point once (compiling
            them, or loading them from numba's cache, with the argument types it uses).
    """

    def __init__(
        self, namespace: dict[str, Any], kernels: dict[str, Any], inline: tuple[str, ...], warm_up: str
    ) -> None:
        self.namespace, self.kernels, self.inline, self.warm_up = namespace, kernels, inline, warm_up
        self.compiled: bool | None = None  # None: not tried yet
        self.reason = "not loaded yet"

    def active(self) -> bool:
        """Whether the compiled kernels run now (the assessment's backend; compiles once)."""
        if not compiled():
            return False
        if self.compiled is None:
            try:
                self.namespace.update(compile_kernels(self.kernels, inline=self.inline))
                self.namespace[self.warm_up]()
                self.compiled, self.reason = True, "numba kernels"
            except Exception as exc:  # a numba that imports but cannot compile: keep working
                self.namespace.update(self.kernels)
                self.compiled = False
                self.reason = f"{self.namespace['__name__']}: kernels failed to compile ({exc!r})"
                warnings.warn(f"{self.reason}; using numpy", RuntimeWarning, stacklevel=3)
        return self.compiled


def _default_params() -> CRIParams:
    from shield.cri.params import CRIParams

    return CRIParams()


def _resolve() -> bool:
    """Decide (once) whether the compiled kernel runs; import and compile it if so."""
    if _State.backend is Backend.NUMPY or (_State.backend is Backend.AUTO and _env_forces_numpy()):
        _State.active, _State.reason = False, "numpy path forced"
        return False
    if _ASSESSMENT is None:
        try:
            _compile()
        except ImportError as exc:
            _State.active, _State.reason = False, f"numba not available ({exc})"
        except Exception as exc:  # a numba that imports but cannot compile: keep working
            _State.active, _State.reason = False, f"numba kernel failed to compile ({exc!r})"
            warnings.warn(
                f"shield.cri.fast: {_State.reason}; using the numpy path", RuntimeWarning, stacklevel=3
            )
        if _ASSESSMENT is None:
            if _State.backend is Backend.NUMBA:
                raise RuntimeError(f"shield.cri.fast: backend 'numba' asked for, but {_State.reason}")
            return False
    _State.active, _State.reason = True, "numba kernel"
    return True


_ASSESSMENT = None  # shield.cri.assess.Assessment once the kernels are compiled


def set_backend(backend: Backend | str) -> None:
    """Choose the code behind ``shield.cri.assess`` / ``assess_batch`` for this process.

    Args:
        backend: ``"auto"`` (numba when importable, unless ``CRI_SHIELD_NO_NUMBA`` is set),
            ``"numba"`` (raise RuntimeError now if numba cannot be imported) or ``"numpy"``.

    Raises:
        ValueError: For an unknown name.
        RuntimeError: For ``"numba"`` when numba cannot be imported.
    """
    try:
        b = Backend(backend)
    except ValueError:
        names = ", ".join(repr(x.value) for x in Backend)
        raise ValueError(
            f"shield.cri.fast.set_backend: backend must be one of {names}, got {backend!r}"
        ) from None
    previous = _State.backend
    _State.backend, _State.active = b, None
    if b is Backend.NUMBA:
        try:
            _resolve()
        except RuntimeError:
            _State.backend, _State.active = previous, None
            raise


@contextmanager
def use_backend(backend: Backend | str) -> Iterator[None]:
    """Context manager: :func:`set_backend` inside the block, the previous choice after it."""
    previous = _State.backend
    set_backend(backend)
    try:
        yield
    finally:
        set_backend(previous)


def active_backend() -> Backend:
    """The code that runs now: ``Backend.NUMBA`` or ``Backend.NUMPY`` (loads numba if needed)."""
    on = _State.active if _State.active is not None else _resolve()
    return Backend.NUMBA if on else Backend.NUMPY


def compiled() -> bool:
    """Whether the compiled kernels run now (cheap after the first call; loads numba if needed).

    The switch that ``shield.filter.fast``'s decision kernels follow too.
    """
    on = _State.active
    return _resolve() if on is None else on


def backend_reason() -> str:
    """Why :func:`active_backend` is what it is (for logs and benchmarks)."""
    active_backend()
    return _State.reason


# ---- entry points used by shield.cri.assess --------------------------------------------------------


def single(scene: Scene, params: CRIParams) -> Assessment | None:
    """The kernel's assessment of one scene, or None when the numpy path should run.

    None: the numpy path is chosen (numba missing, ``CRI_SHIELD_NO_NUMBA``, ``set_backend``), or
    the scene has more than :data:`MAX_OBJECTS` objects.
    """
    on = _State.active
    if on is None:
        on = _resolve()
    state = scene.objects.state
    if not on or state.shape[1] > MAX_OBJECTS:
        return None
    return kernel_single(scene, params)


def kernel_single(scene: Scene, params: CRIParams) -> Assessment:
    """Assess one scene with the kernel (compiled, or plain Python without numba)."""
    e, r = scene.ego, scene.road
    out, in_env, sec, sectors, rv, rm, final, dom, angle, fs, mod = _single(
        e.x,
        e.y,
        e.heading,
        e.speed,
        e.length,
        e.width,
        r.speed_limit,
        float(r.lanes),
        r.lane_width,
        scene.objects.state,
        _packed(params),
    )
    f_or, f_lon, f_lat, spatial, cri, d, bearing, lon, lat, v_lon, v_lat, gap_lon, gap_lat = out
    return _assessment_class()(
        f_orientation=f_or,
        f_lon=f_lon,
        f_lat=f_lat,
        f_spatial=spatial,
        cri_objects=cri,
        in_envelope=in_env,
        d_rss=d,
        sector=sec,
        bearing=bearing,
        lon=lon,
        lat=lat,
        v_lon=v_lon,
        v_lat=v_lat,
        gap_lon=gap_lon,
        gap_lat=gap_lat,
        sectors=sectors,
        r_vector=rv,
        r_max=rm,
        cri=final,
        dominant_sector=dom,
        dominant_angle=angle,
        f_speed=fs,
        modulation=mod,
        mask=None,
    )


def batch(scenes: SceneBatch, params: CRIParams, threads: int = 1) -> Assessment | None:
    """The kernel's assessment of a batch (on ``threads`` threads), or None for the numpy path."""
    on = _State.active
    if on is None:
        on = _resolve()
    return kernel_batch(scenes, params, threads) if on else None


class _Threads:
    kernel: Any = None  # the parallel batch kernel once compiled


def _batch_threads(threads: int) -> Any:
    """The batch kernel compiled with ``parallel=True`` (once a process), numba set to ``threads``.

    A separate compilation of :func:`_batch`'s plain-Python source with ``prange`` bound to
    ``numba.prange`` (not cached on disk: numba's cache keys a function by its source, which
    the serial kernel shares); its callees are the compiled helpers.
    """
    import numba

    if _Threads.kernel is None:
        fn = PYTHON_KERNELS["_batch"]
        namespace = dict(globals(), prange=numba.prange)
        copy = type(fn)(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
        _Threads.kernel = numba.njit(parallel=True, nogil=True)(copy)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined, unused-ignore]
    return _Threads.kernel


def check_threads(threads: Any) -> int:
    """``threads`` as an int >= 1, or ValueError naming it."""
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise ValueError(f"assess_batch: threads must be an integer >= 1, got {threads!r}")
    return int(threads)


def kernel_batch(scenes: SceneBatch, params: CRIParams, threads: int = 1) -> Assessment:
    """Assess a batch with the kernel (compiled, or plain Python without numba).

    ``threads`` > 1 runs the compiled kernel's scenes on that many threads (numba's threading
    layer; at most ``numba.config.NUMBA_NUM_THREADS``), with the same values.
    """
    b = scenes
    nb, n = b.mask.shape
    ego = np.stack([b.ego_x, b.ego_y, b.ego_heading, b.ego_speed, b.ego_length, b.ego_width])
    # scene values with the numpy path's own calls, so that they are bit-identical
    lat_reach = b.lane_width * np.minimum(params.lateral_lanes, b.lanes - 0.5)
    fs = risk.f_speed(b.ego_speed, b.speed_limit, b.lanes)
    mod = risk.speed_modulation(fs, params.speed_ref)
    state = b.state.reshape(7, nb * n)
    mask = np.ascontiguousarray(b.mask).reshape(nb * n)
    kernel = _batch_threads(threads) if threads > 1 and _ASSESSMENT is not None else _batch
    out, in_env, sec, sectors, scal, dom = kernel(ego, lat_reach, mod, state, mask, _packed(params))
    rows = out.reshape(_N_ROWS, nb, n)
    fields = dict(zip(_ROW_NAMES, rows))
    return _assessment_class()(
        **fields,
        in_envelope=in_env.reshape(nb, n),
        sector=sec.reshape(nb, n),
        sectors=sectors,
        r_vector=scal[0],
        r_max=scal[1],
        cri=scal[2],
        dominant_sector=dom,
        dominant_angle=scal[3],
        f_speed=fs,
        modulation=mod,
        mask=b.mask,
    )


def _assessment_class():
    if _ASSESSMENT is not None:
        return _ASSESSMENT
    from shield.cri.assess import Assessment  # imported late: shield.cri.assess imports this module

    return Assessment
