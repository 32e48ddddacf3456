"""Prediction: where each object may go over the next seconds, as a few plausible hypotheses.

For every object of a tick a small set of hypotheses, each a trajectory of its centre and
heading sampled at ``t_j = j * predict_step`` for ``j = 0..J`` up to ``predict_horizon`` [s],
vectorised over (hypotheses x time):

* ``CV``, constant velocity: ``p(t) = p0 + v0 t`` (the body keeps its heading).
* ``CTRV``, constant turn rate and velocity, from the track's yaw-rate estimate ``omega``
  [rad/s] (:class:`~shield.filter.tracks.TrackMemory`); only where ``|omega| >= min_yaw_rate``.
  The turn stops after ``max_turn`` [rad] (then straight on: no vehicle circles for ever)::

      h(t) = h0 + omega * min(t, t_cap),     t_cap = max_turn / |omega|
      p(t) = p0 + (v / omega) (sin h(t) - sin h0, cos h0 - cos h(t)) + v (t - t_cap)+ (cos h, sin h)

* ``LANE``, lane following, where the scene carries a map (:mod:`shield.cri.lanes`): for each
  lane the object is on (centre within half the lane width plus ``lane_margin``, heading within
  ``lane_heading`` of the lane's) and each sequence of successors from it (each turn at a
  junction, a roundabout's ring and each exit): arc length ``s(t) = s0 + |v| t`` along the
  joined centrelines, the object's lateral offset ``d0`` fading linearly to 0 over
  ``lane_merge_time``.

Plausibility, in (0, 1] with the best hypothesis of each object at 1: how well the hypothesis
explains the object's recent motion, then divided by the object's largest value::

    q = exp(-(omega_obs - omega_hyp)^2 / (2 sigma_omega^2)) * m

``omega_hyp`` is the hypothesis' own yaw rate over its first second (CV: 0; CTRV: ``omega_obs``;
LANE: the centreline's heading change over the distance the object covers in 1 s); ``m`` is 1
for CV and CTRV and the lane membership ``exp(-d0^2 / (2 sigma_d^2))`` for LANE. An object whose
yaw rate is not yet estimated (NaN: a new track, its window not yet filled) is read as driving
straight (``omega_obs`` = 0), or, with ``unknown_yaw_agrees``, agrees with every hypothesis (the
first factor is 1): read as 0, a car first seen in a roundabout's ring is a straight-line mover
and its lane hypotheses implausible for its first ``track_window`` (off: on the calibration
split the option collided more). A hypothesis is
*plausible* when its plausibility is at least ``plausibility_min``. The prediction reads only
what a perception stack has: the objects' observed states, their history (the track's yaw rate)
and the map; never another vehicle's route, target lane or controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from shield.cri.enums import StrEnum
from shield.cri.lanes import LaneMap
from shield.cri.risk import wrap_angle
from shield.cri.scene import Scene
from shield.filter import fast
from shield.filter.junctions import junction_lanes, route_entries
from shield.filter.params import ShieldParams

__all__ = [
    "HYPOTHESIS_KINDS",
    "Hypotheses",
    "HypothesisKind",
    "MapGeometry",
    "joined_polyline",
    "map_geometry",
    "predict",
    "project",
]

_BIG = 1.0e5  # offset between the joined polylines of one vectorised interpolation [m]
_EXTEND = 400.0  # straight extension past a polyline's end [m]
_FAR = 1.0e7  # where a hypothesis that left the road is put [m]: far from every path


class HypothesisKind(StrEnum):
    """How a hypothesis moves the object (see the module docstring)."""

    CV = "constant_velocity"
    CTRV = "constant_turn"
    LANE = "lane"


#: The kinds in the order of :attr:`Hypotheses.kind`'s integer codes.
HYPOTHESIS_KINDS = (HypothesisKind.CV, HypothesisKind.CTRV, HypothesisKind.LANE)


@dataclass(frozen=True)
class Hypotheses:
    """K hypotheses over J + 1 times (arrays (K,) and (K, J + 1)).

    Attributes:
        obj: Index of each hypothesis' object in the scene's objects.
        kind: Kind code (index into :data:`HYPOTHESIS_KINDS`).
        plausibility: In (0, 1]; each object's best hypothesis has 1.
        t: Sample times [s], shape (J + 1,), ``t[0] == 0``.
        x: Centre x [m].
        y: Centre y [m].
        heading: Heading [rad].
    """

    obj: np.ndarray
    kind: np.ndarray
    plausibility: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray

    def __len__(self) -> int:
        return int(self.obj.shape[0])

    def select(self, keep: np.ndarray) -> Hypotheses:
        """The hypotheses where ``keep`` is true."""
        return Hypotheses(
            self.obj[keep],
            self.kind[keep],
            self.plausibility[keep],
            self.t,
            self.x[keep],
            self.y[keep],
            self.heading[keep],
        )

    def kinds_of(self, i: int) -> tuple[HypothesisKind, ...]:
        """The kinds of object ``i``'s hypotheses (for reports and tests)."""
        return tuple(HYPOTHESIS_KINDS[int(k)] for k in self.kind[self.obj == i])


# ---------------------------------------------------------------------------------------------
# the map's geometry, computed once per map


@dataclass
class MapGeometry:
    """A lane map as flat segment arrays, and the successor sequences of each lane (cached).

    Attributes:
        lane_map: The map.
        ids: Lane ids, in the order of the lane indices below.
        a: Segment starts, shape (S, 2) [m].
        u: Unit segment directions, (S, 2).
        length: Segment lengths [m], (S,).
        lane: Lane index of each segment, (S,).
        s0: Arc length of each segment's start along its lane [m], (S,).
        starts: Index of each lane's first segment, (L,).
        half_width: Half lane width per lane [m], (L,).
        heading: Segment headings [rad], (S,) (derived from ``u`` once).
        columns: ``a`` and ``u`` as four contiguous columns (ax, ay, ux, uy), for the kernels.
    """

    lane_map: LaneMap
    ids: list[str]
    a: np.ndarray
    u: np.ndarray
    length: np.ndarray
    lane: np.ndarray
    s0: np.ndarray
    starts: np.ndarray
    half_width: np.ndarray

    def __post_init__(self) -> None:
        self.heading = np.arctan2(self.u[:, 1], self.u[:, 0])
        c = np.ascontiguousarray
        self.columns = (c(self.a[:, 0]), c(self.a[:, 1]), c(self.u[:, 0]), c(self.u[:, 1]))
        self._lim2: dict[float, np.ndarray] = {}
        self._seqs: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        self._index = {lid: i for i, lid in enumerate(self.ids)}
        self._routes: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._route_segs: dict[tuple[str, ...], tuple[np.ndarray, ...]] = {}
        self._junctions: frozenset[str] | None = None
        self._entries: dict[tuple[str, ...], np.ndarray] = {}
        self._seq_ids: dict[int, list[int]] = {}
        self._flat_parts: list[tuple[np.ndarray, np.ndarray]] = []
        self._flat: tuple[np.ndarray, ...] | None = None

    def sequences(
        self, lane: int, max_len: float = 250.0, max_seqs: int = 8
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Joined centrelines (points (P, 2), arc length (P,)) of the lane and its successors.

        Each sequence starts at the lane's first point and runs through successors until it is
        ``max_len`` [m] beyond the lane's start or has no successor; then it is extended
        straight on. At most ``max_seqs`` sequences (depth first).
        """
        if lane in self._seqs:
            return self._seqs[lane]
        lanes = self.lane_map.lanes
        out: list[tuple[np.ndarray, np.ndarray]] = []
        stack: list[list[str]] = [[self.ids[lane]]]
        while stack and len(out) < max_seqs:
            seq = stack.pop()
            total = sum(lanes[i].length for i in seq)
            nxt = [n for n in lanes[seq[-1]].successors if n not in seq]
            if total >= max_len or not nxt or len(seq) >= 8:
                out.append(joined_polyline([lanes[i].centre for i in seq]))
                continue
            stack.extend(seq + [n] for n in reversed(nxt))
        self._seqs[lane] = out
        return out

    def sequence_ids(self, lane: int) -> list[int]:
        """The numbers of the lane's :meth:`sequences` in :meth:`flat_sequences` (cached)."""
        got = self._seq_ids.get(lane)
        if got is None:
            seqs = self.sequences(lane)
            n = len(self._flat_parts)
            got = self._seq_ids[lane] = list(range(n, n + len(seqs)))
            self._flat_parts.extend(seqs)
            self._flat = None
        return got

    def flat_sequences(self) -> tuple[np.ndarray, ...]:
        """Every sequence numbered so far, concatenated: s, x, y (M,) and each one's start (Q + 1,)."""
        if self._flat is None:
            pts = np.concatenate([p for p, _ in self._flat_parts])
            s = np.concatenate([q for _, q in self._flat_parts])
            start = np.concatenate([[0], np.cumsum([q.shape[0] for _, q in self._flat_parts])]).astype(
                np.int64
            )
            self._flat = (s, np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1]), start)
        return self._flat

    def lim2(self, margin: float) -> np.ndarray:
        """Squared on-lane distance per segment, ``(half_width + margin) ** 2`` [m^2] (cached)."""
        got = self._lim2.get(margin)
        if got is None:
            got = self._lim2[margin] = (self.half_width[self.lane] + margin) ** 2
        return got

    def index(self, lane_id: str) -> int | None:
        """The lane index of ``lane_id`` (None if not in the map)."""
        return self._index.get(lane_id)

    def route(self, ids: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The joined centreline of a route of lane ids (:func:`joined_polyline`, cached)."""
        got = self._routes.get(ids)
        if got is None:
            got = self._routes[ids] = joined_polyline([self.lane_map.lanes[i].centre for i in ids])
            if len(self._routes) > 64:
                self._routes.pop(next(iter(self._routes)))
        return got

    def route_entries(self, ids: tuple[str, ...]) -> np.ndarray:
        """Where a route enters a junction, along :meth:`route` [m] (:mod:`shield.filter.junctions`).

        Cached, as the route is; the map's junction lanes are found once.
        """
        got = self._entries.get(ids)
        if got is None:
            if self._junctions is None:
                self._junctions = junction_lanes(self.lane_map)
            got = self._entries[ids] = route_entries(self.lane_map, ids, self._junctions)
            if len(self._entries) > 64:
                self._entries.pop(next(iter(self._entries)))
        return got

    def route_segments(self, ids: tuple[str, ...]) -> tuple[np.ndarray, ...]:
        """A route's segments, as contiguous columns for the kernels (cached with the route).

        Returns starts x and y, unit directions x and y, lengths, the directions (S, 2) and their
        headings [rad] (``arctan2`` of the directions).
        """
        got = self._route_segs.get(ids)
        if got is None:
            pts = self.route(ids)[0]
            seg = np.diff(pts, axis=0)
            seg_len = np.hypot(seg[:, 0], seg[:, 1])
            u = seg / seg_len[:, None]
            c = np.ascontiguousarray
            ux, uy = c(u[:, 0]), c(u[:, 1])
            got = self._route_segs[ids] = (
                c(pts[:-1, 0]),
                c(pts[:-1, 1]),
                ux,
                uy,
                seg_len,
                u,
                np.arctan2(uy, ux),
            )
            if len(self._route_segs) > 64:
                self._route_segs.pop(next(iter(self._route_segs)))
        return got


def joined_polyline(parts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Centrelines joined end to start and extended straight on: (points (P, 2), arc length (P,))."""
    pts = [parts[0]]
    for c in parts[1:]:
        pts.append(c[1:] if np.hypot(*(c[0] - pts[-1][-1])) < 1e-6 else c)
    p = np.concatenate(pts)
    keep = np.concatenate([[True], np.hypot(*np.diff(p, axis=0).T) > 1e-9])
    p = p[keep]
    d = p[-1] - p[-2]
    p = np.vstack([p, p[-1] + d / np.hypot(*d) * _EXTEND])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    return p, s


_GEOMETRY: list[MapGeometry] = []


def map_geometry(lane_map: LaneMap) -> MapGeometry:
    """The :class:`MapGeometry` of a map (the last few maps are kept)."""
    for g in _GEOMETRY:
        if g.lane_map.lanes is lane_map.lanes:
            return g
    ids = list(lane_map.lanes)
    a, u, ln, lane, s0, starts, hw = [], [], [], [], [], [], []
    n = 0
    for i, lid in enumerate(ids):
        c = lane_map.lanes[lid].centre
        d = np.diff(c, axis=0)
        seg = np.hypot(d[:, 0], d[:, 1])
        a.append(c[:-1])
        u.append(d / seg[:, None])
        ln.append(seg)
        lane.append(np.full(seg.shape[0], i))
        s0.append(lane_map.lanes[lid].s[:-1])
        starts.append(n)
        hw.append(0.5 * lane_map.lanes[lid].width)
        n += seg.shape[0]
    g = MapGeometry(
        lane_map,
        ids,
        np.concatenate(a),
        np.concatenate(u),
        np.concatenate(ln),
        np.concatenate(lane),
        np.concatenate(s0),
        np.asarray(starts),
        np.asarray(hw),
    )
    _GEOMETRY.insert(0, g)
    del _GEOMETRY[4:]
    return g


def project(
    px: np.ndarray,
    py: np.ndarray,
    a: np.ndarray,
    u: np.ndarray,
    length: np.ndarray,
    open_ends: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project points onto segments: (along [m], signed offset [m], squared distance [m^2]).

    Shapes: points (...,), segments (S,); results (..., S). The offset is positive to the left
    of the segment's direction (the atan2 sense). With ``open_ends`` the segments are one
    polyline whose first and last segments extend for ever (points before or beyond it
    project onto those lines).
    """
    vx = px[..., None] - a[:, 0]
    vy = py[..., None] - a[:, 1]
    along = vx * u[:, 0] + vy * u[:, 1]
    side = u[:, 0] * vy - u[:, 1] * vx
    lo, hi = np.zeros_like(length), np.asarray(length, dtype=float)
    if open_ends:
        lo, hi = lo.copy(), hi.copy()
        lo[0], hi[-1] = -np.inf, np.inf
    t = np.clip(along, lo, hi)
    dx, dy = vx - t * u[:, 0], vy - t * u[:, 1]
    return t, side, dx * dx + dy * dy


# ---------------------------------------------------------------------------------------------
# the hypotheses


def _times(p: ShieldParams) -> np.ndarray:
    j = max(1, math.ceil(p.predict_horizon / p.predict_step - 1e-9))
    return np.arange(j + 1) * p.predict_step


def _cv(x0, y0, vx, vy, body, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant velocity; the body keeps its heading ``body`` [rad]."""
    x, y = x0[:, None] + vx[:, None] * t, y0[:, None] + vy[:, None] * t
    return x, y, np.repeat(body[:, None], x.shape[1], axis=1)


def _ctrv(x0, y0, h0, v, w, t, max_turn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t_cap = max_turn / np.abs(w)
    tc = np.minimum(t[None, :], t_cap[:, None])
    h = h0[:, None] + w[:, None] * tc
    r = (v / w)[:, None]
    x = x0[:, None] + r * (np.sin(h) - np.sin(h0)[:, None])
    y = y0[:, None] + r * (np.cos(h0)[:, None] - np.cos(h))
    rest = np.maximum(t[None, :] - t_cap[:, None], 0.0) * v[:, None]
    return x + rest * np.cos(h), y + rest * np.sin(h), h


def _on_lanes(g: MapGeometry, x, y, h, p: ShieldParams) -> list[tuple[int, int, float, float]]:
    """(object, lane, s0 along the lane [m], signed offset d0 [m]) for every lane an object is on."""
    if fast.active():
        return compiled_on_lanes(g, x, y, h, p)
    along, side, dist2 = project(x, y, g.a, g.u, g.length)  # (N, S)
    dpsi = np.abs(wrap_angle(h[:, None] - g.heading))
    lim = g.half_width[g.lane] + p.lane_margin
    masked = np.where((dist2 <= lim**2) & (dpsi <= math.radians(p.lane_heading)), dist2, np.inf)
    lane_min = np.minimum.reduceat(masked, g.starts, axis=1)  # (N, L): nearest segment per lane
    best = np.isfinite(masked) & (masked == lane_min[:, g.lane])
    i, k = np.nonzero(best)
    _, first = np.unique(i * len(g.ids) + g.lane[k], return_index=True)  # one segment per lane
    i, k = i[first], k[first]
    s0 = g.s0[k] + along[i, k]
    return list(zip(i.tolist(), g.lane[k].tolist(), s0.tolist(), side[i, k].tolist(), strict=True))


def compiled_on_lanes(
    g: MapGeometry, x, y, h, p: ShieldParams, kernels: dict | None = None
) -> list[tuple[int, int, float, float]]:
    """``_on_lanes`` through the kernel of :mod:`shield.filter.fast` (identical values)."""
    ax, ay, ux, uy = g.columns
    lanes, vals = fast.on_lanes(
        x, y, h, ax, ay, ux, uy, g.length, g.heading, g.s0, g.lim2(p.lane_margin), g.starts,
        math.radians(p.lane_heading), kernels=kernels,
    )  # fmt: skip
    return list(
        zip(lanes[:, 0].tolist(), lanes[:, 1].tolist(), vals[:, 0].tolist(), vals[:, 1].tolist(), strict=True)
    )


def _travel(v: np.ndarray, a: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Distance covered [m] by t from speed v at acceleration a <= 0, stopping at standstill."""
    t_stop = np.where(a < -1e-9, v / np.maximum(-a, 1e-9), np.inf)[:, None]
    tt = np.minimum(t[None, :], t_stop)
    return v[:, None] * tt + 0.5 * a[:, None] * tt**2


def _lane_hypotheses(
    g: MapGeometry, on: list, v: np.ndarray, acc: np.ndarray, t: np.ndarray, p: ShieldParams
):
    """Trajectories along every successor sequence of every lane an object is on (vectorised)."""
    if fast.active():
        return compiled_lane_hypotheses(g, on, v, acc, t, p)
    objs: list[int] = []
    d0s: list[float] = []
    s0s: list[float] = []
    pts: list[np.ndarray] = []
    ss: list[np.ndarray] = []
    firsts: list[float] = []
    for i, ln, s0, d0 in on:
        for poly, s in g.sequences(ln):
            k = len(objs)
            objs.append(i)
            d0s.append(d0)
            s0s.append(s0 + k * _BIG)
            pts.append(poly)
            ss.append(s + k * _BIG)
            firsts.append(float(s[0]) + k * _BIG)
    if not objs:
        return None
    obj = np.asarray(objs)
    allp, alls = np.concatenate(pts), np.concatenate(ss)
    q = np.asarray(s0s)[:, None] + _travel(v[obj], np.minimum(acc[obj], 0.0), t)
    # the heading's rear sample stays on its own sequence (else, within 0.5 m of a lane's start,
    # it would be interpolated from the previous sequence's end)
    back = np.maximum(q - 0.5, np.asarray(firsts)[:, None])
    cx, cy = np.interp(q, alls, allp[:, 0]), np.interp(q, alls, allp[:, 1])
    ax, ay = np.interp(q + 0.5, alls, allp[:, 0]), np.interp(q + 0.5, alls, allp[:, 1])
    bx, by = np.interp(back, alls, allp[:, 0]), np.interp(back, alls, allp[:, 1])
    return _lane_poses(obj, np.asarray(d0s), (cx, cy, ax, ay, bx, by), t, p)


def _lane_poses(obj: np.ndarray, d0: np.ndarray, samples, t: np.ndarray, p: ShieldParams):
    """The lane hypotheses from their centreline samples (at q, q + 0.5 m and behind)."""
    cx, cy, ax, ay, bx, by = samples
    h = np.arctan2(ay - by, ax - bx)
    fade = np.maximum(1.0 - t / max(p.lane_merge_time, 1e-6), 0.0)[None, :]
    d = d0[:, None] * fade
    x, y = cx - d * np.sin(h), cy + d * np.cos(h)
    member = np.exp(-0.5 * (d0 / p.lane_offset_sigma) ** 2)
    return obj, x, y, h, member


def compiled_lane_hypotheses(
    g: MapGeometry, on: list, v: np.ndarray, acc: np.ndarray, t: np.ndarray, p: ShieldParams, kernels=None
):
    """``_lane_hypotheses`` through the kernel of :mod:`shield.filter.fast` (identical values).

    The kernel joins the sequences with the same ``_BIG`` offsets and interpolates as
    ``numpy.interp`` does, from the map's numbered sequences (:meth:`MapGeometry.flat_sequences`).
    """
    objs: list[int] = []
    d0s: list[float] = []
    s0s: list[float] = []
    seqs: list[int] = []
    for i, ln, s0, d0 in on:
        for q in g.sequence_ids(ln):
            objs.append(i)
            d0s.append(d0)
            s0s.append(s0)
            seqs.append(q)
    if not objs:
        return None
    obj = np.asarray(objs)
    travel = _travel(v[obj], np.minimum(acc[obj], 0.0), t)
    samples = fast.lane_samples(
        np.asarray(seqs), np.asarray(s0s), travel, g.flat_sequences(), _BIG, kernels=kernels
    )
    return _lane_poses(obj, np.asarray(d0s), samples, t, p)


def _differs(
    x: np.ndarray, y: np.ndarray, x_cv: np.ndarray, y_cv: np.ndarray, tol: float = 0.5
) -> np.ndarray:
    """Rows of (x, y) more than ``tol`` [m] from the constant-velocity rows somewhere (middle, end)."""
    j = [x.shape[1] // 2, -1]
    return (np.hypot(x[:, j] - x_cv[:, j], y[:, j] - y_cv[:, j]) > tol).any(axis=1)


def _turn_rate(h: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Each trajectory's yaw rate over its first second [rad/s]."""
    j = min(int(round(1.0 / max(t[1], 1e-9))), t.shape[0] - 1)
    return wrap_angle(h[:, j] - h[:, 0])


def predict(
    scene: Scene, yaw_rate: np.ndarray | None, p: ShieldParams, accel: np.ndarray | None = None
) -> Hypotheses:
    """The hypotheses of every object of ``scene`` (see the module docstring).

    Args:
        scene: The tick's scene (with the remembered objects).
        yaw_rate: Observed yaw rate per object [rad/s] (NaN where not yet estimated), or None.
        p: Parameters (``predict_*``, ``lane_*``, ``plausibility_min`` and the sigmas).
        accel: Observed acceleration per object along its velocity [m/s^2], or None.
    """
    o = scene.objects
    n = len(o)
    t = _times(p)
    w = np.zeros(n) if yaw_rate is None or len(yaw_rate) != n else np.asarray(yaw_rate, dtype=float)
    unknown = ~np.isfinite(w)  # NaN: the track has no yaw rate yet (a new sighting)
    w = np.where(unknown, 0.0, w)  # read as 0: a straight-line mover
    agree = unknown if p.unknown_yaw_agrees and unknown.any() else None
    a_obs = np.zeros(n) if accel is None or len(accel) != n else np.asarray(accel, dtype=float)
    v = np.hypot(o.vx, o.vy)
    h = np.where(v > 0.1, np.arctan2(o.vy, o.vx), o.heading)
    cv = _cv(o.x, o.y, o.vx, o.vy, o.heading, t)
    parts = [(np.arange(n), np.zeros(n, int), *cv, np.ones(n), np.zeros(n), np.zeros(n))]
    turn = (np.abs(w) >= p.min_yaw_rate) & (v > 0.5)
    if turn.any():
        ti = np.flatnonzero(turn)
        cx, cy, ch = _ctrv(o.x[ti], o.y[ti], h[ti], v[ti], w[ti], t, p.max_turn)
        parts.append((ti, np.ones(ti.size, int), cx, cy, ch, np.ones(ti.size), w[ti], np.zeros(ti.size)))
    if scene.lane_map is not None and p.use_map and n:
        g = map_geometry(scene.lane_map)
        e = scene.ego
        # lanes only for moving objects that could reach the ego's surroundings within the horizon
        reach = (v + max(e.speed, 0.0)) * p.predict_horizon + 30.0
        near = (v > 0.5) & (np.hypot(o.x - e.x, o.y - e.y) <= reach)
        moving = np.flatnonzero(near)
        on = _on_lanes(g, o.x[moving], o.y[moving], h[moving], p)
        on = [(int(moving[i]), ln, s0, d0) for i, ln, s0, d0 in on]
        lane = _lane_hypotheses(g, on, v, a_obs, t, p)
        if lane is not None:
            obj, lx, ly, lh, member = lane
            # a lane that is the straight line (and no braking) adds nothing
            new = _differs(lx, ly, cv[0][obj], cv[1][obj]) | (a_obs[obj] < -0.5)
            if new.any():
                o_new = obj[new]
                a_hyp = np.minimum(a_obs[o_new], 0.0)
                w_hyp = _turn_rate(lh[new], t)
                parts.append(
                    (o_new, np.full(o_new.size, 2), lx[new], ly[new], lh[new], member[new], w_hyp, a_hyp)
                )
    hyp = _assemble(parts, w, agree, a_obs, t, n, p)
    if scene.lane_map is not None and p.use_map and n:
        hyp = _off_road_ends(map_geometry(scene.lane_map), hyp, p)
    return hyp


def _off_road_ends(g: MapGeometry, hyp: Hypotheses, p: ShieldParams, checks: int = 4) -> Hypotheses:
    """CV and CTRV hypotheses of objects on the map end where they leave every lane.

    Checked at ``checks`` evenly spaced times; from the first time found off the road (its centre
    more than half a lane width plus ``lane_margin`` from every lane) the hypothesis has no
    position (it can no longer meet the ego's path): a vehicle does not drive through a
    roundabout's island or off the carriageway. Objects off the map keep theirs whole.
    """
    free = hyp.kind != 2
    laned = np.zeros(int(hyp.obj.max(initial=-1)) + 1, dtype=bool)
    laned[hyp.obj[~free]] = True
    rows = np.flatnonzero(free & laned[hyp.obj])  # CV / CTRV of objects with a lane hypothesis
    if not rows.size:
        return hyp
    j = _check_times(hyp.t.shape[0], checks)
    if fast.active():
        return compiled_off_road(g, hyp, rows, j, p)
    _, _, dist2 = project(hyp.x[np.ix_(rows, j)], hyp.y[np.ix_(rows, j)], g.a, g.u, g.length)
    lim = (g.half_width[g.lane] + p.lane_margin) ** 2
    off = (dist2 > lim).all(axis=-1)  # (rows, checks)
    if not off.any():
        return hyp
    first = np.where(off.any(axis=1), j[np.argmax(off, axis=1)], hyp.t.shape[0])
    x, y = hyp.x.copy(), hyp.y.copy()
    gone = np.arange(hyp.t.shape[0])[None, :] >= first[:, None]
    x[rows] = np.where(gone, _FAR, x[rows])
    y[rows] = np.where(gone, _FAR, y[rows])
    return Hypotheses(hyp.obj, hyp.kind, hyp.plausibility, hyp.t, x, y, hyp.heading)


@lru_cache(maxsize=16)
def _check_times(n: int, checks: int) -> np.ndarray:
    """The sample indices ``_off_road_ends`` checks (of ``n`` samples)."""
    j = np.unique(np.linspace(0, n - 1, checks + 1).round().astype(int)[1:])
    j.setflags(write=False)
    return j


def compiled_off_road(
    g: MapGeometry,
    hyp: Hypotheses,
    rows: np.ndarray,
    j: np.ndarray,
    p: ShieldParams,
    kernels: dict | None = None,
) -> Hypotheses:
    """``_off_road_ends`` of ``rows`` at sample indices ``j`` through the kernel (identical values)."""
    x, y = hyp.x.copy(), hyp.y.copy()
    ax, ay, ux, uy = g.columns
    if not fast.off_road(
        x, y, rows, j, ax, ay, ux, uy, g.length, g.lim2(p.lane_margin), _FAR, kernels=kernels
    ):
        return hyp
    return Hypotheses(hyp.obj, hyp.kind, hyp.plausibility, hyp.t, x, y, hyp.heading)


def _assemble(
    parts: list,
    w: np.ndarray,
    agree: np.ndarray | None,
    a_obs: np.ndarray,
    t: np.ndarray,
    n: int,
    p: ShieldParams,
) -> Hypotheses:
    """Every hypothesis of ``parts`` with its plausibility.

    ``agree``: the objects (a mask, or None) whose yaw rate agrees with every hypothesis
    (``unknown_yaw_agrees``).
    """
    obj = np.concatenate([q[0] for q in parts]).astype(int)
    kind = np.concatenate([q[1] for q in parts]).astype(np.int8)
    x = np.concatenate([q[2] for q in parts])
    y = np.concatenate([q[3] for q in parts])
    h = np.concatenate([q[4] for q in parts])
    member = np.concatenate([q[5] for q in parts])
    w_hyp = np.concatenate([q[6] for q in parts])
    a_hyp = np.concatenate([q[7] for q in parts])
    if agree is not None:  # their hypotheses' own yaw rate is taken as the observed one
        w_hyp = np.where(agree[obj], w[obj], w_hyp)
    # in logs, so that an object whose every hypothesis explains it badly still has a best one
    log_m = np.log(np.maximum(member, 1e-300))
    if fast.active():
        sigmas = (p.yaw_rate_sigma, p.accel_sigma)
        return Hypotheses(
            obj, kind, np.exp(fast.relative_log_q(log_m, obj, w, a_obs, w_hyp, a_hyp, sigmas, n)), t, x, y, h
        )
    log_q = (
        log_m
        - 0.5 * ((w[obj] - w_hyp) / p.yaw_rate_sigma) ** 2
        - 0.5 * ((a_obs[obj] - a_hyp) / p.accel_sigma) ** 2
    )
    best = np.full(max(n, 1), -np.inf)
    np.maximum.at(best, obj, log_q)
    plaus = np.exp(log_q - best[obj])
    return Hypotheses(obj, kind, plaus, t, x, y, h)
