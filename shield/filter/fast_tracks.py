"""Compiled track memory: :mod:`shield.filter.tracks`' update over slot arrays.

:class:`~shield.filter.tracks.TrackMemory`'s reference store keeps a Python object and a deque
of samples per tracked object; its cost is per-object Python and numpy calls on arrays of a few
samples (about 200 us a tick for 15 objects). :class:`SlotStore` keeps the same state in arrays,
one slot per tracked object (its samples in a (slots, samples, 8) array), and folds a tick's
sighted objects in and coasts its vanished ones in two kernels, compiled by numba with the
``[fast]`` extra as :mod:`shield.filter.fast`'s are; the Python around them only maps ids to
slots. The arithmetic is the reference's, operation by operation, so the two stores give the
same values to the bit:

* a reduction over a window numpy sums along its contiguous axis (the means of a sample
  column, the sums of squares ``(tc * tc).sum(axis=1)`` and ``(r * r).sum(axis=(1, 2))``) is
  numpy's pairwise sum (:func:`_pairwise`: eight partial sums from 8 terms on); one it sums
  across rows (the per-axis means and cross products of (M, n, 2) arrays) and the dot products
  of ``tracks._rowdot`` are sums in order;
* ``numpy.unwrap``'s remainder is Python's (``%``), as numpy's ``mod`` is;
* ``cos`` and ``sin`` are the C library's in both (``math.cos`` in the reference); the speeds'
  ``math.hypot`` (CPython's own algorithm, not the C library's) is computed in Python and passed in;
* a window of ``tracks.SEQUENTIAL_DOT`` samples or more (a tick rate above about 40 Hz with
  the 0.4 s window) is fitted by the reference's own functions (BLAS sums those in blocks).

Without numba the kernels are plain Python (:data:`PYTHON_KERNELS`, run by the tests in every
CI stage); :class:`~shield.filter.tracks.TrackMemory` then keeps its reference store.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from shield.cri import fast as cri_fast
from shield.cri.scene import Ego, Objects, Road, Scene
from shield.filter.params import TrackParams
from shield.filter.tracks import SEQUENTIAL_DOT, Folded, TrackEstimates, ahead_its_way, batch_fits

__all__ = ["PYTHON_KERNELS", "SlotStore", "active"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
#: Windows of at least this many samples are fitted by the reference (BLAS sums those in blocks).
LONG_WINDOW = SEQUENTIAL_DOT

# the sample columns (tracks._Track.samples): t, speed, heading, along, x, y, vx, vy
C_T, C_SPEED, C_HEAD, C_ALONG, C_X, C_Y, C_VX, C_VY = range(8)
# fold's packed parameters
P_WINDOW, P_NOISE_K, P_SMOOTH = range(3)
# coast's packed parameters
P_COAST_ACCEL, P_COAST_OTHERS, P_SMOOTH_COAST, P_COAST_BRAKE = range(4)


# ---- scalar helpers ----------------------------------------------------------------------------


def _pairwise(a, n):
    """The pairwise sum numpy takes of ``a[:n]`` (``DOUBLE_pairwise_sum``, n <= 128)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
    r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
    i = 8
    while i < n - (n % 8):
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


def _col_mean(w, n, c, buf):
    """The mean of column ``c`` of the window ``w[:n]`` as numpy's ``mean(axis=1)`` sums it."""
    for j in range(n):
        buf[j] = w[j, c]
    return _pairwise(buf, n) / n


def _slope(tc, w, n, c, sxx, noise_k, buf):
    """tracks._slopes of one row, column ``c`` over the centred times: (plain, shrunk)."""
    qm = _col_mean(w, n, c, buf)
    acc = tc[0] * (w[0, c] - qm)
    for j in range(1, n):
        acc = acc + tc[j] * (w[j, c] - qm)
    b = acc / sxx
    if n <= 2 or noise_k == 0.0:
        return b, b
    r = (w[0, c] - qm) - b * tc[0]
    rr = r * r
    for j in range(1, n):
        r = (w[j, c] - qm) - b * tc[j]
        rr = rr + r * r
    se = math.sqrt(rr / (n - 2) / sxx)
    m = abs(b) - noise_k * se
    return b, math.copysign(m if m >= 0.0 else 0.0, b)


def _unwrapped(w, n, out):
    """numpy.unwrap of the heading column of ``w[:n]`` into ``out[:n]``."""
    out[0] = w[0, C_HEAD]
    cum = 0.0
    for j in range(1, n):
        dd = w[j, C_HEAD] - w[j - 1, C_HEAD]
        ddmod = (dd + _PI) % _TWO_PI - _PI
        if ddmod == -_PI and dd > 0.0:
            ddmod = _PI
        ph = ddmod - dd
        if abs(dd) < _PI:
            ph = 0.0
        cum = ph if j == 1 else cum + ph
        out[j] = w[j, C_HEAD] + cum


def _centred(w, n, tc, buf):
    """The window's centred times into ``tc[:n]``: (their mean, their sum of squares in order)."""
    tm = _col_mean(w, n, C_T, buf)
    for j in range(n):
        tc[j] = w[j, C_T] - tm
    sxx = tc[0] * tc[0]
    for j in range(1, n):
        sxx = sxx + tc[j] * tc[j]
    return tm, sxx


def _rates(w, n, noise_k, tc, sxx, buf, head):
    """tracks._rates of a window (n < LONG_WINDOW): (acceleration, its plain slope, yaw rate).

    ``tc``, ``sxx``: :func:`_centred`'s.
    """
    raw, accel = _slope(tc, w, n, C_SPEED, sxx, noise_k, buf)
    _unwrapped(w, n, head)
    um = _pairwise(head, n) / n
    acc = tc[0] * (head[0] - um)
    for j in range(1, n):
        acc = acc + tc[j] * (head[j] - um)
    return accel, raw, acc / sxx


def _smoothed(w, n, t, noise_k, tm, tc, sxx, buf, out, i):
    """tracks._group_smoothed of one window: x, y, vx, vy at ``t`` into ``out[[0, 1, 3, 4], i]``.

    ``tm``, ``tc``, ``sxx``: :func:`_centred`'s.
    """
    for axis in range(2):
        pc = C_X + axis
        vc = C_VX + axis
        a = _slope(tc, w, n, vc, sxx, noise_k, buf)[1]
        v = _col_mean(w, n, vc, buf) + a * (t - tm)
        for j in range(n):
            lag = t - w[j, C_T]
            buf[j] = (w[j, pc] + v * lag) - 0.5 * a * lag * lag
        out[axis, i] = _pairwise(buf, n) / n
        out[3 + axis, i] = v


def _velocity_std(w, n, t, tm, tc, buf):
    """tracks._group_velocity_std of one window [m/s] (0 for n <= 2).

    ``tm``, ``tc``: :func:`_centred`'s; the sum of squares is numpy's pairwise one here.
    """
    if n <= 2:
        return 0.0
    for j in range(n):
        buf[j] = tc[j] * tc[j]
    sxx = _pairwise(buf, n)
    for axis in range(2):
        c = C_VX + axis
        qm = 0.0
        for j in range(n):
            qm += w[j, c]
        qm = qm / n
        cross = 0.0
        for j in range(n):
            cross += tc[j] * (w[j, c] - qm)
        b = cross / sxx
        for j in range(n):
            r = (w[j, c] - qm) - b * tc[j]
            buf[2 * j + axis] = r * r
    var = _pairwise(buf, 2 * n) / (n - 2)
    d = t - tm
    return math.sqrt(0.5 * var * (1.0 / n + d * d / sxx))


# ---- kernels -----------------------------------------------------------------------------------


def _fold(
    table,
    slots,
    state,
    speed,
    t,
    q,
    out,
    accel,
    yaw,
    std,
    deferred,
):
    """Fold one tick's sighted objects into their slots (tracks.TrackMemory.update's first loop).

    ``table``: the store's slot arrays (``SlotStore._table``); ``state`` (7, N) as seen,
    ``speed`` (N,) their ``math.hypot`` speeds; ``out`` (7, N) their states (smoothed where
    fitted), ``accel``, ``yaw``, ``std`` (N,) their estimates; ``deferred`` (N,) marks the
    fitted windows of LONG_WINDOW samples or more, left to the reference.
    Returns the number of fitted windows.
    """
    samples, count, kept, seen, coast, v_along, v_std, lead = table
    window, noise_k, smooth = q[P_WINDOW], q[P_NOISE_K], q[P_SMOOTH] != 0.0
    cap = samples.shape[1]
    tc = np.empty(cap)
    buf = np.empty(2 * cap)
    head = np.empty(cap)
    fitted = 0
    for i in range(slots.shape[0]):
        s = slots[i]
        for k in range(7):
            out[k, i] = state[k, i]
        h = state[2, i]
        along = state[3, i] * math.cos(h) + state[4, i] * math.sin(h)
        w = samples[s]
        n = count[s]
        w[n, C_T] = t
        w[n, C_SPEED] = speed[i]
        w[n, C_HEAD] = h
        w[n, C_ALONG] = along
        w[n, C_X] = state[0, i]
        w[n, C_Y] = state[1, i]
        w[n, C_VX] = state[3, i]
        w[n, C_VY] = state[4, i]
        n += 1
        drop = 0
        while n - drop > 1 and t - w[drop + 1, C_T] >= window:
            drop += 1
        if drop:
            for j in range(n - drop):
                for c in range(8):
                    w[j, c] = w[j + drop, c]
            n -= drop
        count[s] = n
        total = 0.0
        for j in range(n):
            total += w[j, C_ALONG]
        mean_along = total / n
        low = mean_along if mean_along < along else along
        v_along[s] = 0.0 if 0.0 > low else low
        seen[s] = t
        lead[s] = -1
        accel[i], yaw[i], std[i], coast[s], v_std[s] = 0.0, np.nan, 0.0, 0.0, 0.0
        deferred[i] = False
        if t - w[0, C_T] >= window * 0.999:
            fitted += 1
            if n >= LONG_WINDOW:
                deferred[i] = True
            else:
                tm, sxx = _centred(w, n, tc, buf)
                accel[i], coast[s], yaw[i] = _rates(w, n, noise_k, tc, sxx, buf, head)
                if smooth:
                    _smoothed(w, n, t, noise_k, tm, tc, sxx, buf, out, i)
                std[i] = _velocity_std(w, n, t, tm, tc, buf)
                v_std[s] = std[i]
        for k in range(7):
            kept[s, k] = out[k, i]
    return fitted


def _coast(table, slots, t, q, out, accel):
    """The vanished objects' coasted states (tracks._Track.coasted), (7, K) and (K,)."""
    samples, count, kept, seen, coast, v_along, _, lead = table
    coast_accel, others = q[P_COAST_ACCEL] != 0.0, q[P_COAST_OTHERS] != 0.0
    smooth, brake = q[P_SMOOTH_COAST] != 0.0, q[P_COAST_BRAKE]
    for i in range(slots.shape[0]):
        s = slots[i]
        for k in range(7):
            out[k, i] = kept[s, k]
        age = t - seen[s]
        ux, uy = math.cos(kept[s, 2]), math.sin(kept[s, 2])
        v0 = v_along[s]
        n = count[s]
        if smooth and n > 1:
            w = samples[s]
            lag, px, py = 0.0, 0.0, 0.0
            for j in range(n):  # three sums in order, as tracks._mean takes each
                lag += seen[s] - w[j, C_T]
                px += w[j, C_X]
                py += w[j, C_Y]
            lag = lag / n
            out[0, i] = px / n + ux * v0 * lag
            out[1, i] = py / n + uy * v0 * lag
        is_lead = lead[s] == 1
        own = 0.0
        if coast_accel and (is_lead or others):
            own = 0.0 if 0.0 < coast[s] else coast[s]
        least = -brake if is_lead else -0.0
        a = least if least < own else own
        v = v0 + a * age
        if v > 0.0:
            dist = v0 * age + 0.5 * a * age * age
        else:
            dist = v0 * v0 / (2.0 * -a) if a < 0.0 else 0.0
            v, a = 0.0, 0.0
        out[0, i] += ux * dist
        out[1, i] += uy * dist
        out[3, i], out[4, i] = ux * v, uy * v
        accel[i] = a


_HELPERS = (
    "_pairwise",
    "_col_mean",
    "_slope",
    "_unwrapped",
    "_centred",
    "_rates",
    "_smoothed",
    "_velocity_std",
)
_ENTRY_POINTS = ("_fold", "_coast")
#: The plain-Python kernels, kept before compilation replaces the module's names.
PYTHON_KERNELS: dict[str, Any] = {name: globals()[name] for name in (*_HELPERS, *_ENTRY_POINTS)}


KERNELS = cri_fast.KernelModule(globals(), PYTHON_KERNELS, _HELPERS, "_warm_up")


def active() -> bool:
    """Whether the compiled track kernels run now (the assessment's backend choice; compiles once)."""
    return KERNELS.active()


def _warm_up() -> None:
    """Compile (or load) both kernels now, with the argument types the store passes."""
    store = SlotStore(TrackParams(), kernels=None)
    scene = _warm_up_scene()
    store.update(scene, 0.0)
    store.update(scene, 0.5)
    store.update(scene.replace_objects(Objects.empty()), 1.0)


def _warm_up_scene() -> Scene:
    one = np.ones(1)
    return Scene(Ego(0.0, 0.0, 0.0, 1.0), Road(30.0, 1), Objects(one, one, one * 0, one, one, one, one, (1,)))


# ---- the store ---------------------------------------------------------------------------------


def _widened(a: np.ndarray, shape: tuple[int, ...], fill: float) -> np.ndarray:
    """``a`` in a larger array of ``shape`` (its dtype), the new entries ``fill``."""
    out = np.full(shape, fill, a.dtype)
    out[tuple(slice(0, k) for k in a.shape)] = a
    return out


class SlotStore:
    """The track memory's state in slot arrays, updated by the kernels.

    Args:
        params: Permanence settings.
        kernels: None for the compiled kernels (the module's names), or :data:`PYTHON_KERNELS`.
    """

    def __init__(self, params: TrackParams, kernels: dict[str, Any] | None = None) -> None:
        self.params = params
        self._kernels = kernels
        self._slot: dict[Any, int] = {}  # id -> slot, in the order the tracks began
        self._free: list[int] = []  # free slots, the next one last
        self._samples = np.zeros((0, 0, 8))  # (t, speed, heading, along, x, y, vx, vy) per sample
        self._count = np.zeros(0, np.int64)  # samples in each slot's window
        self._seen = np.zeros(0)  # [s] last sighting
        self._coast = np.zeros(0)  # [m/s^2] the unshrunk slope to coast with
        self._v_along = np.zeros(0)  # [m/s] the speed to coast with
        self._v_std = np.zeros(0)  # [m/s] the velocity's uncertainty at the last fit
        self._kept = np.zeros((0, 7))  # the last state (smoothed where fitted)
        self._lead = np.zeros(0, np.int64)  # 1: vanished ahead of the ego, its way; 0: not
        self._grow(16, 16)
        p = params
        self._fold_q = np.array([p.window, p.noise_k, float(p.smooth_seen)])
        flags = (p.coast_accel, p.coast_others, p.smooth_coast)
        self._coast_q = np.array([*map(float, flags), p.coast_brake])

    def _grow(self, slots: int, samples: int) -> None:
        """Room for ``slots`` tracks of ``samples`` samples each, keeping what is stored."""
        have = self._samples.shape[0]
        self._samples = _widened(self._samples, (slots, samples, 8), 0.0)
        self._count = _widened(self._count, (slots,), 0)
        self._seen = _widened(self._seen, (slots,), 0.0)
        self._coast = _widened(self._coast, (slots,), 0.0)
        self._v_along = _widened(self._v_along, (slots,), 0.0)
        self._v_std = _widened(self._v_std, (slots,), 0.0)
        self._kept = _widened(self._kept, (slots, 7), 0.0)
        self._lead = _widened(self._lead, (slots,), -1)  # -1: not decided yet (tracks._Track.lead None)
        self._free = list(range(slots - 1, have - 1, -1)) + self._free

    def _table(self) -> tuple[np.ndarray, ...]:
        """The slot arrays, as the kernels unpack them."""
        return (
            self._samples,
            self._count,
            self._kept,
            self._seen,
            self._coast,
            self._v_along,
            self._v_std,
            self._lead,
        )

    def _k(self, name: str) -> Any:
        return globals()[name] if self._kernels is None else self._kernels[name]

    def _slots(self, ids: Sequence[Any]) -> np.ndarray:
        """Each sighted id's slot (a new one, with no samples, for a new id)."""
        n = len(ids)
        slots = np.empty(n, np.int64)
        table = self._slot
        for i, oid in enumerate(ids):
            s = table.get(oid)
            if s is None:
                if not self._free:
                    self._grow(2 * self._samples.shape[0], self._samples.shape[1])
                s = table[oid] = self._free.pop()
            slots[i] = s
        if n:
            need = int(self._count[slots].max()) + 1
            if need > self._samples.shape[1]:
                self._grow(self._samples.shape[0], 2 * need)
        return slots

    def _vanished(self, seen: set, t: float, scene: Scene) -> tuple[list[Any], np.ndarray]:
        """The tracks kept this tick (ids in the order they began, slots); expired ones freed."""
        p = self.params
        ids, slots = [], []
        for oid, s in list(self._slot.items()):
            if oid in seen:
                continue
            age = t - float(self._seen[s])
            if age > p.horizon or age < 0:
                del self._slot[oid]
                self._count[s] = 0
                self._free.append(s)
                continue
            if self._lead[s] == -1:
                self._lead[s] = int(ahead_its_way(self._kept[s], scene, p.lead_angle))
            ids.append(oid)
            slots.append(s)
        return ids, np.array(slots, np.int64)

    def update(self, scene: Scene, t: float) -> Folded:
        """Fold in one scene observed at ``t`` [s] (``tracks.DequeStore.update``'s values)."""
        o = scene.objects
        ids = o.ids
        seen = set(ids)
        slots = self._slots(ids)
        n = len(ids)
        state = o.state
        speed = np.array([math.hypot(vx, vy) for vx, vy in zip(o.vx.tolist(), o.vy.tolist(), strict=True)])
        out, accel, yaw, std = np.empty((7, n)), np.empty(n), np.empty(n), np.empty(n)
        deferred = np.zeros(n, np.bool_)
        fitted = self._k("_fold")(
            self._table(),
            slots,
            state,
            speed,
            float(t),
            self._fold_q,
            out,
            accel,
            yaw,
            std,
            deferred,
        )
        if deferred.any():
            self._fit_long(np.flatnonzero(deferred), slots, float(t), out, accel, yaw, std)
        kept_ids, kept_slots = self._vanished(seen, float(t), scene)
        k = len(kept_ids)
        if not k:
            est = TrackEstimates(accel, yaw, std)
            if not (self.params.smooth_seen and fitted):
                return scene, est
            return scene.replace_objects(Objects.from_state(out, ids)), est
        kept, kept_accel = np.empty((7, k)), np.empty(k)
        self._k("_coast")(self._table(), kept_slots, float(t), self._coast_q, kept, kept_accel)
        est = TrackEstimates(
            np.concatenate([accel, kept_accel]),
            np.concatenate([yaw, np.zeros(k)]),
            np.concatenate([std, self._v_std[kept_slots]]),
        )
        full = np.concatenate([out, kept], axis=1)
        return scene.replace_objects(Objects.from_state(full, tuple(ids) + tuple(kept_ids))), est

    def _fit_long(self, rows: np.ndarray, slots: np.ndarray, t: float, out, accel, yaw, std) -> None:
        """The reference's fits of the windows of LONG_WINDOW samples or more."""
        p = self.params
        windows = [self._samples[int(slots[i]), : int(self._count[slots[i]])] for i in rows]
        rates, fit, sd = batch_fits(windows, t, p.noise_k, p.smooth_seen)
        for j, i in enumerate(rows):
            s = slots[i]
            accel[i], self._coast[s], yaw[i] = rates[j]
            std[i] = self._v_std[s] = sd[j]
            if fit is not None:
                out[[0, 1, 3, 4], i] = fit[j]
            self._kept[s] = out[:, i]
