"""Object permanence: the shield keeps objects that left the scene for a short horizon.

A missed detection, a perception range edge or an occlusion can make an object vanish for a
frame or two; a safety layer must not take that as a clear road. :class:`TrackMemory` follows
objects by their ``ids`` from one control tick to the next and, while an object is missing for
at most ``horizon`` seconds, puts it back into the scene coasted from its last sighting along its
body heading ``u``, at ``v_seen``: its last speed along ``u`` or, if lower, the mean of its
speeds along ``u`` over the last ``window`` (noise does not make a stopped car creep on), never
below 0; slowing with its last fitted deceleration ``a = min(b, 0)`` (``coast_accel``; without it,
or when it was speeding up, at constant speed): a vanished object is never assumed to speed away,
turn or reverse. It coasts from ``p_seen``, the mean of the window's ``n`` sighted positions
``p_i`` each carried to ``t_seen`` at ``v_seen`` along ``u`` (``smooth_coast``; else the last
sighted position): one noisy last frame does not put a vanished lead beside the ego's path, and
the mean's error is ``1 / sqrt(n)`` of the position noise. With age ``tau = t - t_seen``:

    p_seen = mean_i(p_i + v_seen * (t_seen - t_i) * u)                       [m]
    v(tau) = max(v_seen + a * tau, 0)                                        [m/s]
    s(tau) = v_seen * tau + a * tau^2 / 2   if v(tau) > 0,  else v_seen^2 / (2 |a|)   [m]
    (x, y)(t) = p_seen + s(tau) * u,   (vx, vy)(t) = v(tau) * u

A lead seen braking before it vanished is thus kept braking, not cruising into the gap. An
object that vanished *ahead of the ego, moving its way* (its centre ahead of the ego's along the
ego's heading, its heading within ``lead_angle`` of the ego's, both at its first missing tick)
coasts braking at least ``coast_brake``: ``a = min(b, 0, -coast_brake)``. That is the worst case
for a follower (the car it can no longer see may have begun to brake as it vanished), and with
``coast_brake`` equal to the floor's ``lead_brake`` the stop point the floor assumes,
``p_seen + v_seen^2 / (2 coast_brake)``, stays where it was when the car was last seen, instead
of moving on at its last speed. Other objects (crossing, oncoming, behind) coast as above: for
them braking is not the worst case. A coasting object reports the deceleration it coasts with
and no yaw rate (it coasts straight), and an object seen again within the horizon keeps its
history, so its estimates span the gap.

It also estimates each tracked object's acceleration along its own velocity and its yaw rate
from the samples of its speed and heading over the last ``window`` seconds (the headings
unwrapped): the least-squares slope ``b`` of each over time. The acceleration is shrunk toward
0 by ``noise_k`` standard errors of its slope (soft thresholding), so that noisy speeds do not
read as hard braking; the yaw rate is not (a real turn's rate is not constant, and its residuals
would hide it):

    b = sum((t_i - t_bar) (q_i - q_bar)) / S,   S = sum((t_i - t_bar)^2)
    se = sqrt(sum(r_i^2) / (n - 2) / S)   (r_i the fit's residuals; 0 for n <= 2)
    a = sign(b_speed) * max(|b_speed| - noise_k * se, 0)   [m/s^2],   omega = b_heading   [rad/s]

Noise-free samples of a constant acceleration have ``se = 0`` and give the exact value; with two
samples this is the plain finite difference. Until an object's window spans ``window`` seconds
its yaw rate is NaN (not yet estimated; the prediction reads it as 0, or, with
``unknown_yaw_agrees``, lets it agree with every hypothesis) and its acceleration 0.

A sighted object's own state is smoothed over the same window (``smooth_seen``) once its
sightings span it: per axis, the velocity is the least-squares line through the window's
velocity samples, its slope ``a`` shrunk by ``noise_k`` standard errors as above, evaluated at
the tick; the position is the mean of the sighted positions carried to the tick with that
velocity and acceleration (lag ``d_i = t - t_i``):

    v = mean_i(v_i) + a * (t - t_bar)                                          [m/s]
    p = mean_i(p_i + v * d_i - a * d_i^2 / 2)                                  [m]

Noise-free samples of a constant acceleration (per axis) are reproduced exactly; independent
noise on the positions and velocities shrinks by about ``1 / sqrt(n)`` while the velocity's
slope is not significant. Heading and size stay as seen.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from shield.cri.risk import relative_heading_deg
from shield.cri.scene import Objects, Scene, SceneError
from shield.filter.params import TrackParams

#: Below this many samples a dot product is summed in order (as BLAS's ``ddot`` sums short
#: vectors), so the batched slopes equal the per-object ones to the last bit.
SEQUENTIAL_DOT = 16
#: One object's window of samples: a deque of rows, or their (n, 8) array.
Window = deque | np.ndarray


def _slope(t: np.ndarray, q: np.ndarray, noise_k: float) -> tuple[float, float]:
    """Least-squares slope of ``q`` over ``t``: (plain, shrunk by ``noise_k`` standard errors)."""
    tc = t - t.mean()
    sxx = float(tc @ tc)
    b = float(tc @ (q - q.mean())) / sxx
    n = t.shape[0]
    if n <= 2 or noise_k == 0.0:
        return b, b
    r = q - q.mean() - b * tc
    se = math.sqrt(float(r @ r) / (n - 2) / sxx)
    return b, math.copysign(max(abs(b) - noise_k * se, 0.0), b)


def _rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (M, n) arrays, summed column by column (exact to ``ddot``)."""
    acc = a[:, 0] * b[:, 0]
    for j in range(1, a.shape[1]):
        acc = acc + a[:, j] * b[:, j]
    return acc


def _slopes(t: np.ndarray, q: np.ndarray, noise_k: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_slope` of every row of (M, n) arrays ``t`` and ``q``, with the same values."""
    tc = t - t.mean(axis=1, keepdims=True)
    qc = q - q.mean(axis=1, keepdims=True)
    sxx = _rowdot(tc, tc)
    b = _rowdot(tc, qc) / sxx
    n = t.shape[1]
    if n <= 2 or noise_k == 0.0:
        return b, b
    r = qc - b[:, None] * tc
    se = np.sqrt(_rowdot(r, r) / (n - 2) / sxx)
    return b, np.copysign(np.maximum(np.abs(b) - noise_k * se, 0.0), b)


def _rates(samples: deque[tuple[float, ...]] | np.ndarray, noise_k: float) -> tuple[float, float, float]:
    """(acceleration, its unshrunk slope [m/s^2], yaw rate [rad/s]) of the samples.

    The samples are (t, speed, heading, along, x, y, vx, vy) rows; see the module docstring.
    """
    arr = np.asarray(samples, dtype=float)
    t = arr[:, 0]
    raw, accel = _slope(t, arr[:, 1], noise_k)
    return accel, raw, _slope(t, np.unwrap(arr[:, 2]), 0.0)[0]


def _stacked(windows: Sequence[Window]) -> list[tuple[list[int], np.ndarray]]:
    """The windows of equal length stacked: (their indices, their samples (M, n, columns))."""
    groups: dict[int, list[int]] = {}
    for i, w in enumerate(windows):
        groups.setdefault(len(w), []).append(i)
    return [(idx, np.array([windows[i] for i in idx], dtype=float)) for idx in groups.values()]


def _group_rates(arr: np.ndarray, noise_k: float) -> list[tuple[float, float, float]]:
    """:func:`_rates` of each window of a stack (M, n, columns), to the bit.

    A stack of one window or of ``SEQUENTIAL_DOT`` samples or more goes window by window
    (BLAS sums those in blocks).
    """
    if arr.shape[1] >= SEQUENTIAL_DOT or arr.shape[0] == 1:
        return [_rates(w, noise_k) for w in arr]
    t = arr[:, :, 0]
    raw, accel = _slopes(t, arr[:, :, 1], noise_k)
    yaw = _slopes(t, np.unwrap(arr[:, :, 2], axis=1), 0.0)[0]
    return [(float(accel[j]), float(raw[j]), float(yaw[j])) for j in range(arr.shape[0])]


def _group_smoothed(arr: np.ndarray, t: float, noise_k: float) -> np.ndarray:
    """Each window's (x, y, vx, vy) at ``t`` fitted to its sightings, of a stack (M, n, 8): (M, 4).

    Per axis the velocity samples' least-squares line, its slope ``a`` shrunk by ``noise_k``
    standard errors as the acceleration estimate is, evaluated at ``t``; the position the mean
    of the sighted positions carried to ``t`` at that velocity and acceleration (module
    docstring).
    """
    out = np.empty((arr.shape[0], 4))
    ts = arr[:, :, 0]
    lag = t - ts
    for axis, (pc, vc) in enumerate(((4, 6), (5, 7))):
        a = _slopes(ts, arr[:, :, vc], noise_k)[1]
        v = arr[:, :, vc].mean(axis=1) + a * (t - ts.mean(axis=1))
        out[:, axis] = (arr[:, :, pc] + v[:, None] * lag - 0.5 * a[:, None] * lag * lag).mean(axis=1)
        out[:, 2 + axis] = v
    return out


def _group_velocity_std(arr: np.ndarray, t: float) -> np.ndarray:
    """Each window's velocity uncertainty at ``t`` [m/s] of a stack (M, n, 8): (M,).

    Per axis the standard error at ``t`` of the least-squares line through the velocity
    samples, ``se = s_r sqrt(1/n + (t - t_bar)^2 / S)`` (``s_r`` the residuals' standard
    deviation with ``n - 2`` degrees of freedom), their root mean square over both axes; 0 for
    ``n <= 2`` (no residual to go by). Both axes in one pass: (M, n, 2) arrays.
    """
    n = arr.shape[1]
    if n <= 2:
        return np.zeros(arr.shape[0])
    ts = arr[:, :, 0]
    t_bar = ts.mean(axis=1)
    tc = (ts - t_bar[:, None])[:, :, None]
    sxx = (tc * tc).sum(axis=1)  # (M, 1)
    q = arr[:, :, 6:8]
    qc = q - q.mean(axis=1, keepdims=True)
    r = qc - ((tc * qc).sum(axis=1) / sxx)[:, None, :] * tc
    var = (r * r).sum(axis=(1, 2)) / (n - 2)
    return np.sqrt(0.5 * var * (1.0 / n + (t - t_bar) ** 2 / sxx[:, 0]))


def batch_fits(
    windows: Sequence[Window], t: float, noise_k: float, smooth: bool, std: bool = True
) -> tuple[list[tuple[float, float, float]], np.ndarray | None, np.ndarray]:
    """The rates of many objects' windows, their smoothed states and velocity uncertainties at ``t``.

    Returns :func:`_rates` of each window (the same values, to the bit), the (x, y, vx, vy)
    rows (M, 4) of :func:`_group_smoothed` (None without ``smooth``) and
    :func:`_group_velocity_std` (M,; zeros without ``std``); each window is turned into an
    array once, for all fits.
    """
    rates: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)] * len(windows)
    fit = np.empty((len(windows), 4)) if smooth else None
    sd = np.zeros(len(windows))
    for idx, arr in _stacked(windows):
        for i, r in zip(idx, _group_rates(arr, noise_k), strict=True):
            rates[i] = r
        if fit is not None:
            fit[idx] = _group_smoothed(arr, t, noise_k)
        if std:
            sd[idx] = _group_velocity_std(arr, t)
    return rates, fit, sd


def batch_rates(windows: Sequence[Window], noise_k: float) -> list[tuple[float, float, float]]:
    """:func:`_rates` of many objects' sample windows at once (the same values, to the bit)."""
    return batch_fits(windows, 0.0, noise_k, smooth=False, std=False)[0]


class _Track:
    __slots__ = ("state", "seen", "samples", "coast", "v_along", "lead", "v_std")

    def __init__(self, state: np.ndarray, t: float) -> None:
        self.state = state  # x, y, heading, vx, vy, length, width
        self.seen = t
        # (t, speed, heading, along, x, y, vx, vy) of the sightings in the window
        self.samples: deque[tuple[float, float, float, float, float, float, float, float]] = deque()
        self.coast = 0.0  # [m/s^2] the unshrunk slope, the best guess of the motion while missing
        self.v_along = 0.0  # [m/s] speed along the heading to coast with (module docstring)
        self.lead: bool | None = None  # vanished ahead of the ego, its way (set when first missed)
        self.v_std = 0.0  # [m/s] the velocity's uncertainty at the last fit (kept while missing)

    def coasted(
        self, age: float, coast_accel: bool, smooth: bool, brake: float = 0.0
    ) -> tuple[np.ndarray, float]:
        """The state ``age`` s after the last sighting, and the acceleration it still has.

        ``brake`` [m/s^2]: the least deceleration it coasts with (0: its own estimate only).
        """
        s = self.state.copy()
        ux, uy = math.cos(s[2]), math.sin(s[2])
        v0 = self.v_along
        if smooth and len(self.samples) > 1:
            lag = _mean(self.seen - q[0] for q in self.samples)
            s[0] = _mean(q[4] for q in self.samples) + ux * v0 * lag
            s[1] = _mean(q[5] for q in self.samples) + uy * v0 * lag
        a = min(min(self.coast, 0.0) if coast_accel else 0.0, -brake)
        v = v0 + a * age
        if v > 0.0:
            dist = v0 * age + 0.5 * a * age * age
        else:
            v, dist, a = 0.0, (v0 * v0 / (2.0 * -a) if a < 0.0 else 0.0), 0.0
        s[0] += ux * dist
        s[1] += uy * dist
        s[3], s[4] = ux * v, uy * v
        return s, a


def ahead_its_way(state: np.ndarray, scene: Scene, lead_angle: float) -> bool:
    """Whether an object (its last sighted state) is ahead of the ego, heading its way.

    Ahead: its centre ahead of the ego's along the ego's heading; its way: its heading within
    ``lead_angle`` [deg] of the ego's.
    """
    e = scene.ego
    ahead = (state[0] - e.x) * math.cos(e.heading) + (state[1] - e.y) * math.sin(e.heading) > 0.0
    return bool(ahead and relative_heading_deg(state[2], e.heading) <= lead_angle)


def _mean(values) -> float:
    """The mean of floats summed in order (as ``sum`` did before Python 3.12's compensated sum)."""
    total, n = 0.0, 0
    for v in values:
        total += v
        n += 1
    return total / n


@dataclass(frozen=True)
class TrackEstimates:
    """What the tracks estimate of one tick's objects, each (N,) in the order of its scene's.

    Attributes:
        accel: Acceleration along each object's velocity [m/s^2] (0 until its window fills;
            the one it coasts with while vanished).
        yaw_rate: Yaw rate [rad/s] (NaN until its window fills: not yet estimated; 0 while
            vanished: it coasts straight).
        velocity_std: Uncertainty of its velocity [m/s] (0 until its window has 3 samples).
    """

    accel: np.ndarray
    yaw_rate: np.ndarray
    velocity_std: np.ndarray

    def __post_init__(self) -> None:
        for a in (self.accel, self.yaw_rate, self.velocity_std):
            a.setflags(write=False)  # read by every wrapper of the stack: nobody writes them

    @classmethod
    def none(cls) -> TrackEstimates:
        """No objects."""
        z = np.zeros(0)
        return cls(z, z, z)


#: What a store returns for one tick: the scene with the kept objects, and its estimates.
Folded = tuple[Scene, TrackEstimates]


class Store(Protocol):
    """Where a :class:`TrackMemory` keeps its tracks: the reference or the compiled one."""

    def update(self, scene: Scene, t: float) -> Folded:
        """Fold in one scene observed at ``t`` [s]."""
        ...


class DequeStore:
    """The reference store: a Python object and a deque of samples per track.

    Args:
        params: Permanence settings.
    """

    def __init__(self, params: TrackParams) -> None:
        self.params = params
        self._tracks: dict = {}

    def update(self, scene: Scene, t: float) -> Folded:
        """Fold in one scene observed at ``t`` [s] (module docstring)."""
        p, o = self.params, scene.objects
        state = o.state  # (7, N)
        est = _Estimates()
        fitted: list[tuple[Hashable, _Track]] = []
        for i, oid in enumerate(o.ids):
            tr = self._sight(oid, state[:, i].copy(), t)
            if t - tr.samples[0][0] >= p.window * 0.999:
                fitted.append((oid, tr))
            else:
                tr.coast = tr.v_std = 0.0
                est.put(oid, 0.0, math.nan, 0.0)  # no yaw rate yet: not 0 (straight), unknown
        smoothed = p.smooth_seen and bool(fitted)
        state = self._fit(fitted, o.ids, state, t, smoothed, est)
        kept_ids, kept = self._coast_vanished(scene, t, set(o.ids), est)
        ids = tuple(o.ids) + tuple(kept_ids)
        estimates = est.arrays(ids)
        if not kept and not smoothed:
            return scene, estimates
        full = np.concatenate([state, np.stack(kept, axis=1)], axis=1) if kept else state
        return scene.replace_objects(Objects.from_state(full, ids)), estimates

    def _sight(self, oid: Hashable, col: np.ndarray, t: float) -> _Track:
        """Record ``oid`` seen at ``t`` with state column ``col``: its samples and coasting speed."""
        tr = self._tracks.get(oid)
        if tr is None:
            tr = self._tracks[oid] = _Track(col, t)
        tr.state, tr.seen, tr.lead = col, t, None
        speed = math.hypot(col[3], col[4])
        along = col[3] * math.cos(col[2]) + col[4] * math.sin(col[2])
        x, y, h, vx, vy = (float(col[j]) for j in range(5))
        tr.samples.append((t, speed, h, float(along), x, y, vx, vy))
        while len(tr.samples) > 1 and t - tr.samples[1][0] >= self.params.window:
            tr.samples.popleft()
        tr.v_along = max(min(float(along), _mean(q[3] for q in tr.samples)), 0.0)
        return tr

    def _fit(
        self,
        fitted: list[tuple[Hashable, _Track]],
        ids: Sequence[Hashable],
        state: np.ndarray,
        t: float,
        smoothed: bool,
        est: _Estimates,
    ) -> np.ndarray:
        """The windows' fits of the tracks ``fitted``; the state with their smoothed columns."""
        rates, fit, std = batch_fits([tr.samples for _, tr in fitted], t, self.params.noise_k, smoothed)
        for (oid, tr), (a, raw, w), sd in zip(fitted, rates, std, strict=True):
            tr.coast, tr.v_std = raw, float(sd)
            est.put(oid, a, w, tr.v_std)
        if fit is None:
            return state
        state = state.copy()
        index = {oid: i for i, oid in enumerate(ids)}
        for (oid, tr), row in zip(fitted, fit, strict=True):
            col = state[:, index[oid]]
            col[[0, 1, 3, 4]] = row
            tr.state = col.copy()
        return state

    def _coast_vanished(
        self, scene: Scene, t: float, seen: set[Hashable], est: _Estimates
    ) -> tuple[list[Hashable], list[np.ndarray]]:
        """The tracks not seen at ``t`` and within the horizon, coasted: their ids and states."""
        p = self.params
        kept_ids: list[Hashable] = []
        kept: list[np.ndarray] = []
        for oid in list(self._tracks):
            if oid in seen:
                continue
            tr = self._tracks[oid]
            age = t - tr.seen
            if age > p.horizon or age < 0:
                del self._tracks[oid]
                continue
            if tr.lead is None:
                tr.lead = ahead_its_way(tr.state, scene, p.lead_angle)
            if tr.lead:
                s, a = tr.coasted(age, p.coast_accel, p.smooth_coast, p.coast_brake)
            else:
                s, a = tr.coasted(age, p.coast_accel and p.coast_others, p.smooth_coast)
            kept.append(s)
            kept_ids.append(oid)
            est.put(oid, a, 0.0, tr.v_std)  # it coasts straight: no yaw rate
        return kept_ids, kept


class _Estimates:
    """Per-id accelerations, yaw rates and velocity uncertainties gathered over one update."""

    def __init__(self) -> None:
        self.accel: dict[Hashable, float] = {}
        self.yaw: dict[Hashable, float] = {}
        self.vstd: dict[Hashable, float] = {}

    def put(self, oid: Hashable, accel: float, yaw: float, vstd: float) -> None:
        """Record one object's estimates."""
        self.accel[oid], self.yaw[oid], self.vstd[oid] = accel, yaw, vstd

    def arrays(self, ids: Sequence[Hashable]) -> TrackEstimates:
        """The estimates in the order of ``ids``."""
        return TrackEstimates(
            *(np.array([d[i] for i in ids], dtype=float) for d in (self.accel, self.yaw, self.vstd))
        )


class TrackMemory:
    """Follows objects by id across ticks; see the module docstring.

    With the ``[fast]`` extra (:func:`shield.filter.fast_tracks.active`) an episode's tracks
    live in :class:`~shield.filter.fast_tracks.SlotStore`'s arrays, updated by compiled
    kernels, else in the reference :class:`DequeStore`; the two give the same values to the
    bit. The store is chosen at the first scene after a reset, so a backend switched during an
    episode applies from the next one.

    Args:
        params: Permanence settings.

    Attributes:
        estimates: The last tick's :class:`TrackEstimates`, in the order of the scene
            :meth:`update` returned.
        time: The last tick's time [s] (None before the first).
    """

    def __init__(self, params: TrackParams | None = None) -> None:
        self.params = params or TrackParams()
        self._store: Store | None = None
        self._ticks = 0
        self._ids: tuple = ()
        self.time: float | None = None
        self.estimates = TrackEstimates.none()

    def reset(self) -> None:
        """Forget every track (a new episode)."""
        self._store = None
        self._ids = ()
        self.estimates = TrackEstimates.none()
        self._ticks = 0
        self.time = None

    def _by_id(self, values: np.ndarray) -> dict:
        return dict(zip(self._ids, values.tolist(), strict=True))

    @property
    def accel(self) -> dict:
        """The last tick's accelerations by object id [m/s^2] (:attr:`estimates`)."""
        return self._by_id(self.estimates.accel)

    @property
    def yaw_rate(self) -> dict:
        """The last tick's yaw rates by object id [rad/s]."""
        return self._by_id(self.estimates.yaw_rate)

    @property
    def velocity_std(self) -> dict:
        """The last tick's velocity uncertainties by object id [m/s]."""
        return self._by_id(self.estimates.velocity_std)

    def _clock(self, scene: Scene) -> float:
        self._ticks += 1
        if scene.time is not None:
            return float(scene.time)
        return self._ticks * self.params.fallback_dt

    def _new_store(self) -> Store:
        from shield.filter import fast_tracks

        return fast_tracks.SlotStore(self.params) if fast_tracks.active() else DequeStore(self.params)

    def update(self, scene: Scene) -> Scene:
        """Fold in one scene; return it with the remembered objects added (predicted).

        Raises:
            SceneError: If two of the scene's objects have the same id.
        """
        ids = scene.objects.ids
        if len(set(ids)) != len(ids):
            dup = next(i for k, i in enumerate(ids) if i in ids[:k])
            raise SceneError("objects.id", f"has the id {dup!r} twice (tracks follow objects by id)")
        if self._store is None:
            self._store = self._new_store()
        t = self._clock(scene)
        self.time = t
        out, self.estimates = self._store.update(scene, t)
        self._ids = out.objects.ids
        return out
