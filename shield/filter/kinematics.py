"""Conflicts of one tick in space and time: every plausible hypothesis against the ego's path.

The ego's path (:func:`ego_path`) is a polyline from the ego on: along the lanes of its own
route where the scene's map gives one (and the ego is on it), else the arc of its current
curvature ``kappa`` [1/m] (its turn capped at 90 degrees, then straight), extended far enough
to stop from the current speed. Every hypothesis of :mod:`shield.filter.prediction` is projected
onto it: its centre at each sample time gets an arc length ``s(t)`` along the path (from the
ego's centre) and an offset ``d(t)`` across it, and its body a half extent along the path
``a = |L/2 cos phi| + |W/2 sin phi|`` and across it ``b = |L/2 sin phi| + |W/2 cos phi|``
(``phi`` its heading against the path's tangent). The ego keeps its current offset ``d_e``.

* The hypothesis *occupies* the path at ``t`` when ``|d(t) - d_e| <= b(t) + W_e/2 +
  path_margin`` and its body is not behind the ego's rear.
* *In the path* (now): occupying at ``t = 0`` and ahead (``s(0) > 0``), unless it leaves the path
  ``conflict_margin`` before the ego reaches it.
* *Entering*: not occupying now, occupying within ``entering_horizon`` while moving along the
  path (``|phi|`` below ``crossing_angle``), or within ``conflict_horizon`` while moving head-on
  against it (``|phi|`` above 180 minus it: the closing speed is the sum of both), and still
  ahead of the ego then; an object that turns into the ego's path and stays in it counts as
  entering within ``conflict_horizon``.
* *Crossing*: occupying the path for a while within ``conflict_horizon`` at a crossing angle:
  the first run of occupancy ``[t_in, t_out]`` and the zone of the path its body covers then,
  ``[s_min - h, s_max + h]`` (``h`` the summed half lengths).
A hypothesis none of whose samples occupies the path costs nothing.

Bumper gap along the path ``gap = |s(0)| - a(0) - L_e/2``; the object's speed along the path
``u = ds/dt`` (now; at its entry for entering ones).

Required deceleration (the kinematic floor). To stop ``standstill_gap`` behind an object ahead
at bumper gap ``g`` that may itself brake with ``b`` from its speed ``v_o`` (the assumed
``lead_brake``, or a harder observed deceleration):

    a_req = v^2 / (2 * (g - d_0 + v_o^2 / (2 b)))        [m/s^2]

An oncoming object in the path (``u < 0``) counts as stopped, its approach shortening the
gap by ``|u| * v / b_ego`` (its travel while the ego stops).

Crossing conflicts. The ego occupies the zone ``[front, back]`` during ``[front / v, back / v]``.
If that overlaps the object's ``[t_in, t_out]`` within ``conflict_margin``: *clear* if the ego,
accelerating with ``clear_accel``, leaves the zone ``conflict_margin`` before the object
arrives; else *yield*: the least deceleration that either lets the object pass first or stops
the ego ``yield_gap`` before the zone; *inside* when the ego is already in the zone. An object
still in the path at the horizon's last sample has no known exit (``exit_beyond_horizon``:
``t_out = inf``, so a yield to it stops the ego before the zone; :func:`exit_times`). A crossing
the ego reaches only after the object has left it (no conflict at the ego's current speed) caps
its acceleration at the highest constant value that keeps it so, ``a_behind = 2 (front - v T)
/ T^2`` with ``T = t_out + conflict_margin``: the conflict test assumes the current speed, so
without the cap a yield that slowed the ego enough would end, the ego would speed up again and
the conflict return, each time closer (the half-hearted yield).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from shield.cri.risk import wrap_angle
from shield.cri.scene import Scene
from shield.filter import fast
from shield.filter.params import ShieldParams
from shield.filter.prediction import HYPOTHESIS_KINDS, Hypotheses, MapGeometry, map_geometry, project

_EPS = 1e-6
_NO_ENTRIES = np.zeros(0)
_NO_ENTRIES.setflags(write=False)


@dataclass(frozen=True)
class EgoPath:
    """The ego's path as a polyline.

    Attributes:
        points: Path points (P, 2) [m], the first one 10 m behind the ego's centre.
        s: Arc length of each point from the ego's centre [m] (negative behind it).
        offset: The ego's lateral offset from the path [m] (kept over the horizon).
        on_route: Whether the path follows the ego's route on the map.
        segments: Its segments as the kernels take them (:func:`_segments`), where the route's
            cached ones give them; None: derived from the points when needed.
        entries: Arc lengths from the ego's centre [m] where the route enters a junction
            (:meth:`MapGeometry.route_entries`; ascending, behind the ego too), where
            the path follows the route and ``entry_yield_decel`` is on; else empty.
    """

    points: np.ndarray
    s: np.ndarray
    offset: float
    on_route: bool
    segments: tuple | None = field(default=None, compare=False, repr=False)
    entries: np.ndarray = field(default_factory=lambda: _NO_ENTRIES, compare=False, repr=False)


def _arc(scene: Scene, curvature: float, length: float) -> EgoPath:
    e = scene.ego
    s = np.concatenate([[-10.0], np.linspace(0.0, length, max(8, int(length / 4.0) + 1))])
    k = float(curvature)
    s_turn = math.pi / 2 / abs(k) if abs(k) > 1e-6 else np.inf
    sc = np.minimum(s, s_turn)
    if abs(k) > 1e-6:
        lx, ly = np.sin(k * sc) / k, (1.0 - np.cos(k * sc)) / k
    else:
        lx, ly = sc, np.zeros_like(sc)
    rest = np.maximum(s - s_turn, 0.0) if np.isfinite(s_turn) else np.zeros_like(s)
    hh = k * sc
    lx, ly = lx + rest * np.cos(hh), ly + rest * np.sin(hh)
    c, sn = math.cos(e.heading), math.sin(e.heading)
    pts = np.stack([e.x + c * lx - sn * ly, e.y + sn * lx + c * ly], axis=1)
    return EgoPath(pts, s, 0.0, False)


def _route(scene: Scene, length: float, p: ShieldParams) -> EgoPath | None:
    m = scene.lane_map
    if m is None or not m.ego_route or not p.use_map:
        return None
    g = map_geometry(m)
    first = g.index(m.ego_route[0])
    if first is None:
        return None
    lanes = m.lanes
    pts, s = g.route(m.ego_route)
    e = scene.ego
    k, along_k, side_k, dist2_k = _on_route(g, m.ego_route, e.x, e.y)
    u = g.route_segments(m.ego_route)[5]
    heading_err = abs(float(wrap_angle(e.heading - math.atan2(u[k, 1], u[k, 0]))))
    if dist2_k > (0.5 * lanes[m.ego_route[0]].width + 1.0) ** 2 or heading_err > math.radians(30.0):
        return None
    s_e = float(s[k] + along_k)
    idx = np.flatnonzero((s >= s_e - 10.0) & (s <= s_e + length))
    lo = max(int(idx[0]) - 1, 0) if idx.size else max(k - 1, 0)
    hi = min(int(idx[-1]) + 2, len(s)) if idx.size else min(k + 2, len(s))
    pts, s = pts[lo:hi], s[lo:hi] - s_e
    segments = _route_slice(g, m.ego_route, lo, hi, s) if fast.active() else None
    entries = g.route_entries(m.ego_route) - s_e if p.entry_yield_decel > 0.0 else _NO_ENTRIES
    return EgoPath(pts, s, float(side_k), True, segments, entries)


def _route_slice(g: MapGeometry, route: tuple[str, ...], lo: int, hi: int, s: np.ndarray) -> tuple | None:
    """:func:`_segments` of the route's points ``lo:hi`` from its cached segments (same values).

    None where a segment is shorter than ``_EPS`` (``_segments`` would divide by ``_EPS``).
    """
    ax, ay, ux, uy, seg_len, _, tan = g.route_segments(route)
    length = seg_len[lo : hi - 1]
    if not length.size or length.min() < _EPS:
        return None
    lo_end, hi_end = np.zeros_like(length), length.copy()
    lo_end[0], hi_end[-1] = -np.inf, np.inf
    return (
        ax[lo : hi - 1],
        ay[lo : hi - 1],
        ux[lo : hi - 1],
        uy[lo : hi - 1],
        lo_end,
        hi_end,
        s[:-1],
        tan[lo : hi - 1],
    )


def _on_route(g: MapGeometry, route: tuple[str, ...], x: float, y: float) -> tuple[int, float, float, float]:
    """The route segment nearest to (x, y) (the first of equals): (index, along, offset, dist2)."""
    ax, ay, ux, uy, seg_len, u, _ = g.route_segments(route)
    if fast.active():
        return fast.nearest(x, y, ax, ay, ux, uy, seg_len)
    pts = g.route(route)[0]
    along, side, dist2 = project(np.array([x]), np.array([y]), pts[:-1], u, seg_len)
    k = int(np.argmin(dist2[0]))
    return k, float(along[0, k]), float(side[0, k]), float(dist2[0, k])


def ego_path(scene: Scene, curvature: float, p: ShieldParams, max_brake: float) -> EgoPath:
    """The ego's path (see the module docstring), long enough to stop from its speed."""
    v = max(float(scene.ego.speed), 0.0)
    b = max(p.floor_caution * p.floor_trigger * max_brake, 0.5)
    length = max(80.0, v * p.predict_horizon + 40.0, v * v / (2.0 * b) + 20.0)
    return _route(scene, length, p) or _arc(scene, curvature, length)


@dataclass(frozen=True)
class Kinematics:
    """Per-hypothesis kinematic view of one tick (arrays of shape (K,)).

    Attributes:
        v: Ego speed [m/s], >= 0.
        obj: Object index of each hypothesis.
        kind: Its kind code (index into ``shield.filter.prediction.HYPOTHESIS_KINDS``).
        plausibility: Its plausibility.
        u_lon: Object speed along the ego's path [m/s] (at entry for entering ones).
        gap_lon: Bumper gap along the path, now, ahead or behind [m] (negative: overlapping).
        lat_p: Lateral offset from the ego's path, now, less the ego's own offset [m].
        gap_path: Lateral gap of the body to the ego's corridor, now [m].
        ahead: Object ahead (s > 0), now.
        in_path: In the path now.
        entering: Entering the path.
        crossing: Crossing the path within the conflict horizon.
        t_in: Start of its first occupancy of the path [s] (inf: none).
        t_out: End of that occupancy [s].
        zone: Front and back of the zone of the path it covers [m from the ego's centre], (K, 2).
        half_lon: Summed half lengths along the path, now [m].
        half_lat: Summed half widths across it, now [m].
        lon: Arc length along the path, now [m].
        d: Offset across the path per sample time, less the ego's offset [m], (K, J + 1).
        s: Arc length along the path per sample time [m], (K, J + 1).
        t: The sample times [s].
        path: The ego's path.
        squeeze: In the path only within ``path_margin`` and stopped, so passed at
            ``squeeze_speed`` instead (:func:`squeeze_past`; None: not applied).
    """

    v: float
    obj: np.ndarray
    kind: np.ndarray
    plausibility: np.ndarray
    u_lon: np.ndarray
    gap_lon: np.ndarray
    lat_p: np.ndarray
    gap_path: np.ndarray
    ahead: np.ndarray
    in_path: np.ndarray
    entering: np.ndarray
    crossing: np.ndarray
    t_in: np.ndarray
    t_out: np.ndarray
    zone: np.ndarray
    half_lon: np.ndarray
    half_lat: np.ndarray
    lon: np.ndarray
    d: np.ndarray
    s: np.ndarray
    t: np.ndarray
    path: EgoPath
    squeeze: np.ndarray | None = None


def _frenet(path: EgoPath, hyp: Hypotheses) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, d, phi) of every hypothesis sample on the path, shape (K, J + 1)."""
    pts = path.points
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    u = seg / np.maximum(seg_len, _EPS)[:, None]
    along, side, dist2 = project(hyp.x, hyp.y, pts[:-1], u, seg_len, open_ends=True)
    k = np.argmin(dist2, axis=-1)
    pick = np.take_along_axis
    s = path.s[:-1][k] + pick(along, k[..., None], -1)[..., 0]
    d = pick(side, k[..., None], -1)[..., 0]
    tan = np.arctan2(u[:, 1], u[:, 0])[k]
    return s, d, wrap_angle(hyp.heading - tan)


def _first_run(g: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entry and exit time of each row's first run of ``g <= 0``, and its last sample's index.

    ``g`` is the lateral gap to the ego's corridor per sample; the times are interpolated
    linearly between the samples around each boundary (exact for straight-line motion across
    a straight path). No run: ``inf`` / ``-inf`` and index -1.
    """
    occ = g <= 0.0
    j = occ.shape[1]
    rows = np.arange(occ.shape[0])
    any_ = occ.any(axis=1)
    first = np.where(any_, np.argmax(occ, axis=1), 0)
    free = ~occ & (np.arange(j)[None, :] > first[:, None])
    last = np.where(free.any(axis=1), np.argmax(free, axis=1), j) - 1
    dt = float(t[1] - t[0])
    before = np.maximum(first - 1, 0)
    g0, g1 = g[rows, before], g[rows, first]
    frac_in = np.where((first > 0) & (g0 > g1), g0 / np.maximum(g0 - g1, _EPS), 1.0)
    t_in = np.where(first > 0, t[before] + np.clip(frac_in, 0.0, 1.0) * dt, 0.0)
    after = np.minimum(last + 1, j - 1)
    h0, h1 = g[rows, np.maximum(last, 0)], g[rows, after]
    frac_out = np.where((last < j - 1) & (h1 > h0), -h0 / np.maximum(h1 - h0, _EPS), 0.0)
    t_out = t[np.maximum(last, 0)] + np.clip(frac_out, 0.0, 1.0) * dt
    return np.where(any_, t_in, np.inf), np.where(any_, t_out, -np.inf), np.where(any_, last, -1)


def _bodies(scene: Scene, hyp: Hypotheses, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Summed half extents along and across the path per sample [m] (module docstring)."""
    e, o = scene.ego, scene.objects
    length, width = o.length[hyp.obj][:, None], o.width[hyp.obj][:, None]
    ca, sa = np.abs(np.cos(phi)), np.abs(np.sin(phi))
    half_lon = 0.5 * (length * ca + width * sa) + 0.5 * e.length
    half_lat = 0.5 * (length * sa + width * ca) + 0.5 * e.width
    return half_lon, half_lat


def _entering(
    occ0: np.ndarray,
    phi: np.ndarray,
    j_in: np.ndarray,
    t_in: np.ndarray,
    stays: np.ndarray,
    ahead_at_entry: np.ndarray,
    p: ShieldParams,
) -> np.ndarray:
    """Which hypotheses enter the path (module docstring): along it, head-on, or turning in."""
    lim = math.radians(p.crossing_angle)
    phi_in = np.abs(phi[np.arange(phi.shape[0]), j_in])
    aligned_in = (phi_in < lim) | (phi_in > math.pi - lim)
    opposite_in = phi_in > math.pi - lim  # head-on: it counts up to the conflict horizon
    same_in = aligned_in & ~opposite_in
    turns_in = stays & (np.abs(phi[:, -1]) < lim) & (t_in <= p.conflict_horizon)  # turns in, stays
    entering = ~occ0 & ahead_at_entry & np.isfinite(t_in)
    return entering & (
        (same_in & (t_in <= p.entering_horizon)) | (opposite_in & (t_in <= p.conflict_horizon)) | turns_in
    )


def kinematics(
    scene: Scene, hyp: Hypotheses, p: ShieldParams, curvature: float = 0.0, max_brake: float = 8.0
) -> Kinematics:
    """The kinematic view of one tick (see the module docstring).

    With the ``[fast]`` extra the compiled kernels of :mod:`shield.filter.fast` compute it
    (:func:`compiled_kinematics`); the numpy code below is the reference and the fallback.
    """
    v = max(float(scene.ego.speed), 0.0)
    path = ego_path(scene, curvature, p, max_brake)
    if fast.active():
        return compiled_kinematics(scene, hyp, p, v, path)
    s, d, phi = _frenet(path, hyp)
    d = d - path.offset
    half_lon, half_lat = _bodies(scene, hyp, phi)
    g = np.where(s + half_lon > 0.0, np.abs(d) - half_lat - p.path_margin, 1.0e6)
    occ = g <= 0.0
    t = hyp.t
    u_all = np.gradient(s, float(t[1] - t[0]), axis=1)
    gap = np.abs(s[:, 0]) - half_lon[:, 0]
    ahead = s[:, 0] > 0.0
    t_in, t_out, last = _first_run(g, t)
    lim = math.radians(p.crossing_angle)
    rel0 = np.abs(phi[:, 0])
    aligned_now = (rel0 < lim) | (rel0 > math.pi - lim)
    # in the path now, unless it leaves before the ego gets there
    t_arrive = np.maximum(gap, 0.0) / max(v, 0.1)
    leaves = (last < len(t) - 1) & (t_out + p.conflict_margin < t_arrive) & ~aligned_now
    in_path = occ[:, 0] & ahead & ~leaves
    j_in = np.minimum(np.searchsorted(t, t_in), len(t) - 1)
    rows = np.arange(len(hyp))
    phi_in = np.abs(phi[rows, j_in])
    aligned_in = (phi_in < lim) | (phi_in > math.pi - lim)
    finite = np.isfinite(t_in)  # (no entry: never ahead at it; and no 0 * inf)
    ahead_at_entry = finite & (s[rows, j_in] - half_lon[rows, j_in] > v * np.where(finite, t_in, 0.0))
    entering = _entering(occ[:, 0], phi, j_in, t_in, last == len(t) - 1, ahead_at_entry, p)
    crossing = ~in_path & ~entering & np.isfinite(t_in) & (t_in <= p.conflict_horizon) & ~aligned_in
    run = occ & (np.arange(len(t))[None, :] <= last[:, None])
    h = half_lon.max(axis=1)
    zone = np.stack(
        [np.where(run, s, np.inf).min(axis=1) - h, np.where(run, s, -np.inf).max(axis=1) + h], axis=1
    )
    return Kinematics(
        v=v,
        obj=hyp.obj,
        kind=hyp.kind,
        plausibility=hyp.plausibility,
        u_lon=np.where(entering, u_all[rows, j_in], u_all[:, 0]),
        gap_lon=gap,
        lat_p=d[:, 0],
        gap_path=np.abs(d[:, 0]) - half_lat[:, 0],
        ahead=ahead,
        in_path=in_path,
        entering=entering,
        crossing=crossing,
        t_in=t_in,
        t_out=t_out,
        zone=zone,
        half_lon=half_lon[:, 0],
        half_lat=half_lat[:, 0],
        lon=s[:, 0],
        d=d,
        s=s,
        t=t,
        path=path,
    )


def squeeze_past(kin: Kinematics, scene: Scene, p: ShieldParams) -> Kinematics:
    """``kin`` with the stopped objects the ego can pass beside taken out of its path.

    A hypothesis is *squeezed past* when it is in the path now only through the margin, its
    body at least ``squeeze_margin`` from the ego's corridor at every sample time::

        min_j |d_j| - b >= squeeze_margin,    |d_0| - b <= path_margin        [m]

    and its object is stopped (speed below 0.5 m/s, the floor's stopped lead). A stopped object
    keeps its heading, so ``b`` (the half widths across the path, now) holds at every sample; a
    creeping one that moves toward the path fails the test within the horizon. Such a
    hypothesis is neither in the path nor crossing it: the floor, the headway and the crossing
    rules leave it alone, and :class:`~shield.filter.rules.SqueezeRule` caps the ego's speed at
    ``squeeze_speed`` until it has passed. Without it the ego holds behind a car that waits for
    the ego (a junction's left turner at its waiting point, its corner a few centimetres inside
    the margin), and neither moves again. ``squeeze_speed`` 0: ``kin`` unchanged.
    """
    if p.squeeze_speed <= 0.0 or not kin.in_path.any():
        return kin
    o = scene.objects
    stopped = np.hypot(o.vx, o.vy)[kin.obj] < 0.5
    clear = np.abs(kin.d).min(axis=1) - kin.half_lat >= p.squeeze_margin
    sq = kin.in_path & stopped & clear
    if not sq.any():
        return kin
    return replace(kin, in_path=kin.in_path & ~sq, crossing=kin.crossing & ~sq, squeeze=sq)


def _segments(path: EgoPath) -> tuple:
    """The path's segments as the kernels take them (as ``_frenet`` derives them)."""
    if path.segments is not None:
        return path.segments
    pts = path.points
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    u = seg / np.maximum(seg_len, _EPS)[:, None]
    tan = np.arctan2(u[:, 1], u[:, 0])
    lo, hi = np.zeros_like(seg_len), seg_len.copy()
    lo[0], hi[-1] = -np.inf, np.inf
    c = np.ascontiguousarray
    return c(pts[:-1, 0]), c(pts[:-1, 1]), c(u[:, 0]), c(u[:, 1]), lo, hi, c(path.s[:-1]), tan


def compiled_kinematics(
    scene: Scene, hyp: Hypotheses, p: ShieldParams, v: float, path: EgoPath, kernels: dict | None = None
) -> Kinematics:
    """:func:`kinematics` through the kernels of :mod:`shield.filter.fast` (identical values).

    ``kernels``: None for the compiled ones, or ``shield.filter.fast.PYTHON_KERNELS``.
    """
    s, d, phi = fast.frenet(_segments(path), path.offset, hyp.x, hyp.y, hyp.heading, kernels=kernels)
    ca, sa = np.abs(np.cos(phi)), np.abs(np.sin(phi))
    e, o = scene.ego, scene.objects
    q = np.zeros(5)
    q[fast.P_MARGIN], q[fast.P_LIM] = p.path_margin, math.radians(p.crossing_angle)
    q[fast.P_CONFLICT_MARGIN] = p.conflict_margin
    q[fast.P_ENTERING_H], q[fast.P_CONFLICT_H] = p.entering_horizon, p.conflict_horizon
    length, width = o.length[hyp.obj], o.width[hyp.obj]
    fo, bo, zone = fast.conflicts(
        s, d, phi, ca, sa, length, width, 0.5 * e.length, 0.5 * e.width, hyp.t, v, q, kernels=kernels
    )
    return Kinematics(
        v=v,
        obj=hyp.obj,
        kind=hyp.kind,
        plausibility=hyp.plausibility,
        u_lon=fo[fast.F_U_LON],
        gap_lon=fo[fast.F_GAP],
        lat_p=d[:, 0],
        gap_path=fo[fast.F_GAP_PATH],
        ahead=bo[fast.B_AHEAD],
        in_path=bo[fast.B_IN_PATH],
        entering=bo[fast.B_ENTERING],
        crossing=bo[fast.B_CROSSING],
        t_in=fo[fast.F_T_IN],
        t_out=fo[fast.F_T_OUT],
        zone=zone,
        half_lon=fo[fast.F_HALF_LON],
        half_lat=fo[fast.F_HALF_LAT],
        lon=s[:, 0],
        d=d,
        s=s,
        t=hyp.t,
        path=path,
    )


def describe(k: Kinematics, scene: Scene, i: int) -> str:
    """``object <index> (<kind>)`` of hypothesis ``i``, for reasons.

    The object's index in the scene, not its id: providers' ids may count across episodes, and
    the same seed must give the same ``info``.
    """
    return f"object {int(k.obj[i])} ({HYPOTHESIS_KINDS[int(k.kind[i])]})"


def required_decel(
    k: Kinematics, p: ShieldParams, max_brake: float, observed_accel: np.ndarray | None = None
) -> np.ndarray:
    """a_req [m/s^2] to stop behind each hypothesis in or entering the path (0 for the others).

    See the module docstring for the formula. A gap already used up gives ``max_brake`` while
    the ego moves (and 0 at standstill). ``observed_accel`` is per object (indexed by ``k.obj``).
    """
    if fast.active():
        return compiled_required_decel(k, p, max_brake, observed_accel)
    sel = (k.in_path | k.entering) & (k.gap_lon > -0.5 * k.half_lon)
    if not sel.any():
        return np.zeros_like(k.u_lon)
    b = np.full_like(k.u_lon, p.lead_brake)
    if observed_accel is not None and len(observed_accel):
        b = np.maximum(b, np.minimum(-np.asarray(observed_accel)[k.obj], 12.0))
    v_o = np.maximum(k.u_lon, 0.0)
    oncoming = np.maximum(-k.u_lon, 0.0) * k.v / max(max_brake, _EPS)
    room = np.maximum(k.gap_lon, 0.0) - p.standstill_gap + v_o**2 / (2.0 * b) - oncoming
    need = np.where(room > 0.05, k.v**2 / (2.0 * np.maximum(room, 0.05)), max_brake if k.v > 0.05 else 0.0)
    return np.where(sel, need, 0.0)


def compiled_required_decel(
    k: Kinematics, p: ShieldParams, max_brake: float, observed_accel: np.ndarray | None = None, kernels=None
) -> np.ndarray:
    """:func:`required_decel` through the kernel of :mod:`shield.filter.fast` (identical values)."""
    acc = np.zeros(0) if observed_accel is None else np.ascontiguousarray(observed_accel, dtype=float)
    q = (p.lead_brake, p.standstill_gap, max_brake)
    return fast.required(k.in_path, k.entering, k.gap_lon, k.half_lon, k.u_lon, k.obj, acc, k.v, q, kernels)


@dataclass(frozen=True)
class Conflicts:
    """Crossing conflicts per hypothesis.

    Attributes:
        conflict: Whether the object's and the ego's occupancies of a conflict zone overlap.
        inside: Conflict and the ego is already in the zone.
        clear: Conflict the ego can clear ahead of the object by accelerating (at its current
            speed it would not: that is what makes it a conflict).
        a_yield: Deceleration needed to let the object pass first or stop before the zone
            [m/s^2] (inf: neither is possible).
        t_object: Time the object enters the ego's path [s].
        t_ego: Time the ego reaches the front of the object's zone at its current speed [s]
            (inf: no crossing hypothesis).
        a_behind: For a crossing the ego reaches only after the object has left it (no conflict
            at its current speed): the highest constant acceleration that keeps it so [m/s^2],
            ``2 (front - v T) / T^2`` with ``T = t_out + conflict_margin`` (inf: no such
            crossing). A yield that let the object pass stays a yield.
        t_exit: Time the object leaves the ego's path, its window widened as ``t_object``'s
            (:func:`arrival_window`) [s] (inf: unknown, or no crossing hypothesis).
    """

    conflict: np.ndarray
    inside: np.ndarray
    clear: np.ndarray
    a_yield: np.ndarray
    t_object: np.ndarray
    t_ego: np.ndarray
    a_behind: np.ndarray
    t_exit: np.ndarray


def stop_or_let_pass(v: float, dist: np.ndarray, t_pass: np.ndarray) -> np.ndarray:
    """The least deceleration that keeps the ego out of a zone ``dist`` ahead until ``t_pass``.

    ``t_pass`` inf (the zone's exit unknown): stopping before it (0 for a stopped ego).
    """
    stop = np.where(dist > 0.05, v**2 / (2.0 * np.maximum(dist, 0.05)), np.inf)
    known = np.isfinite(t_pass)
    t = np.where(known, np.maximum(t_pass, _EPS), 1.0)
    late = 2.0 * (v * t - dist) / t**2  # arrive exactly at t_pass, still moving
    moving_at_t = v - late * t >= 0.0
    slow = np.where(v * t <= dist, 0.0, np.where(moving_at_t & (dist > 0), late, stop))
    slow = np.where(known, slow, 0.0 if v <= 0.0 else stop)
    return np.minimum(slow, stop)


def exit_times(k: Kinematics, p: ShieldParams) -> np.ndarray:
    """When each hypothesis leaves the ego's path [s]: ``k.t_out``, or inf where it is unknown.

    With ``exit_beyond_horizon`` an occupancy that lasts to the prediction's last sample has no
    known end (the object may occupy the path long after the horizon: a slow crossing car), so
    a yield to it means stopping before the zone, not arriving as the horizon ends.
    """
    if not p.exit_beyond_horizon or not k.t_out.size:
        return k.t_out
    return np.where(k.t_out >= k.t[-1] - 1e-9, np.inf, k.t_out)


def leave_time(v: float, accel: float, dist):
    """Time [s] to cover ``dist`` [m] (>= 0) from speed ``v`` [m/s] accelerating at ``accel`` > 0.

        t = (-v + sqrt(v^2 + 2 a d)) / a        [s]

    Scalars or arrays (``dist``); how the ego leaves a conflict zone when it clears it.
    """
    return (-v + np.sqrt(v * v + 2.0 * accel * np.maximum(dist, 0.0))) / accel


def arrival_spread(speed: np.ndarray, velocity_std: np.ndarray | None, p: ShieldParams) -> np.ndarray | None:
    """Relative widening of each object's occupancy window from its velocity's uncertainty [-].

        r = min(conflict_std_k * sigma_v / max(|v_o|, 1 m/s), 1)        [-]

    ``sigma_v`` [m/s] the track's velocity uncertainty, ``|v_o|`` [m/s] the object's speed: an
    error of ``sigma_v`` in the velocity moves where the object is at time ``t`` by
    ``sigma_v t``, its arrival anywhere by about ``r t / conflict_std_k`` per standard error.
    None (no widening) without uncertainties or with ``conflict_std_k`` 0.
    """
    if velocity_std is None or p.conflict_std_k == 0.0 or len(velocity_std) != len(speed):
        return None
    return np.minimum(p.conflict_std_k * np.asarray(velocity_std, float) / np.maximum(speed, 1.0), 1.0)


def arrival_window(
    k: Kinematics, p: ShieldParams, spread: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Each hypothesis' occupancy window ``[t_in, t_out]`` [s] widened by ``spread`` (per object).

        t_in' = t_in (1 - r),   t_out' = t_out (1 + r)        [s]

    (``r`` of :func:`arrival_spread`; ``t_out`` from :func:`exit_times`): the object may arrive
    as early, and leave as late, as ``conflict_std_k`` standard errors of its velocity allow.
    """
    exits = exit_times(k, p)
    if spread is None or not k.t_in.size:
        return k.t_in, exits
    r = spread[k.obj]
    arrive = k.t_in.copy()
    known = np.isfinite(arrive)
    arrive[known] *= 1.0 - r[known]
    return arrive, exits * (1.0 + r)


def crossing_conflicts(
    k: Kinematics, p: ShieldParams, accel: float, spread: np.ndarray | None = None
) -> Conflicts:
    """Conflicts with crossing hypotheses (see the module docstring).

    Args:
        k: The tick's kinematics.
        p: Parameters.
        accel: Acceleration available to clear a zone [m/s^2].
        spread: Relative widening of each object's occupancy window (:func:`arrival_spread`),
            or None.
    """
    if fast.active():
        return compiled_crossing_conflicts(k, p, accel, spread=spread)
    n = k.u_lon.shape[0]
    none = np.zeros(n, dtype=bool)
    sel = k.crossing
    if not sel.any():
        inf = np.full(n, np.inf)
        return Conflicts(none, none, none, np.zeros(n), inf, inf, inf, inf)
    arrive, exits = arrival_window(k, p, spread)
    t_in, t_out = np.where(sel, arrive, 0.0), np.where(sel, exits, 0.0)
    front, back = k.zone[:, 0], k.zone[:, 1]
    v = max(k.v, 0.1)
    e_in = np.maximum(front, 0.0) / v
    e_out = back / v
    m = p.conflict_margin
    overlap = (e_in < t_out + m) & (t_in < e_out + m)
    conflict = sel & (back > 0.0) & overlap
    inside = conflict & (front <= 0.0)
    e_out_acc = leave_time(k.v, accel, back) if accel > 0 else e_out
    clear = conflict & ~inside & (e_out_acc + m <= t_in)
    a_yield = stop_or_let_pass(k.v, front - p.yield_gap, t_out + m)
    a_yield = np.where(np.isfinite(a_yield), a_yield, stop_or_let_pass(k.v, front, t_out + m))
    a_yield = np.where(conflict & ~inside & ~clear, a_yield, 0.0)
    t_object, t_ego = np.where(sel, t_in, np.inf), np.where(sel, e_in, np.inf)
    t_exit = np.where(sel, exits, np.inf)
    return Conflicts(conflict, inside, clear, a_yield, t_object, t_ego, _a_behind(k, p, exits), t_exit)


def _a_behind(k: Kinematics, p: ShieldParams, exits: np.ndarray) -> np.ndarray:
    """``Conflicts.a_behind`` [m/s^2] (numpy in both paths: the kernels do not compute it).

    ``exits``: :func:`exit_times` of the tick.
    """
    sel = k.crossing
    if not sel.any():
        return np.full(k.u_lon.shape[0], np.inf)
    t_out = np.where(sel, exits, 0.0)
    front, back = k.zone[:, 0], k.zone[:, 1]
    e_in = np.maximum(front, 0.0) / max(k.v, 0.1)
    m = p.conflict_margin
    behind = sel & (back > 0.0) & (front > 0.0) & (e_in >= t_out + m)
    t_pass = np.where(behind, np.maximum(t_out + m, _EPS), 1.0)
    a_behind = np.where(behind, 2.0 * (front - k.v * t_pass) / t_pass**2, np.inf)
    return np.maximum(a_behind, 0.0)


def compiled_crossing_conflicts(
    k: Kinematics, p: ShieldParams, accel: float, kernels=None, spread: np.ndarray | None = None
) -> Conflicts:
    """:func:`crossing_conflicts` through the kernel of :mod:`shield.filter.fast` (identical values)."""
    zone = np.ascontiguousarray(k.zone)
    q = (p.conflict_margin, p.yield_gap)
    arrive, exits = arrival_window(k, p, spread)
    arrive = np.ascontiguousarray(arrive, dtype=float)
    exits = np.ascontiguousarray(exits, dtype=float)
    bo, fo = fast.crossing(k.crossing, arrive, exits, zone, k.v, accel, q, kernels)
    t_exit = np.where(k.crossing, exits, np.inf)
    return Conflicts(bo[0], bo[1], bo[2], fo[0], fo[1], fo[2], _a_behind(k, p, exits), t_exit)
