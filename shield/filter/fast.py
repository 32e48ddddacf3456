"""Compiled kernels of the decision layer: the prediction's map tests and the conflict test.

The decision of one tick (:mod:`shield.filter.prediction`, :mod:`shield.filter.kinematics`) is
numpy over arrays of about 15 objects x 40 hypotheses x 17 times: its cost is the numpy calls'
overhead, not arithmetic. This module holds the hot loops as scalar code, compiled by numba
when the optional extra is installed (``pip install -e ".[fast]"``), as :mod:`shield.cri.fast`
does for the assessment; the numpy code in those two modules stays the reference and the
fallback:

* :func:`nearest` -- the ego's nearest segment of its route: ``kinematics._route``.
* :func:`frenet` -- every hypothesis sample projected onto the ego's path (arc length, offset,
  heading against the tangent): ``kinematics._frenet``.
* :func:`conflicts` -- the bodies, the occupancy of the path, its first run and the flags
  (in the path, entering, crossing) with the zone: the rest of ``kinematics.kinematics``.
* :func:`required` and :func:`crossing` -- ``kinematics.required_decel`` and
  ``kinematics.crossing_conflicts`` (the floor's and the crossing rule's arithmetic).
* :func:`on_lanes` -- the lanes each object is on: ``prediction._on_lanes``.
* :func:`lane_samples` -- the lane hypotheses' centreline samples (``numpy.interp``'s arithmetic
  on the joined successor sequences): ``prediction._lane_hypotheses``; :func:`interp` the same
  on given tables.
* :func:`relative_log_q` -- the plausibilities' arithmetic (before their ``exp``):
  ``prediction._assemble``.
* :func:`off_road` -- where a CV / CTRV hypothesis leaves every lane: ``prediction._off_road_ends``.

The kernels only add, multiply, divide, compare and take remainders; every transcendental
function (``arctan2``, ``sin``, ``cos``, ``exp``) stays a numpy call on the whole array, between
the kernels, so the two paths are bit-identical on any machine (numpy's SIMD ``exp`` and
``arctan2`` round differently from the C library's that numba calls). The tests hold them to
1e-12 and to exact equality of every flag and index.

One switch for both layers: the compiled kernels run when :func:`shield.cri.fast.active_backend`
is ``numba`` (``CRI_SHIELD_NO_NUMBA``, ``shield.cri.fast.set_backend`` / ``use_backend``).
Nothing is imported or compiled when ``shield`` is imported: numba compiles the kernels (or
loads them from its on-disk cache, ``cache=True``) on the first call that needs them. Without
numba the kernels are plain Python (:data:`PYTHON_KERNELS`, used by the tests); numpy, not the
scalar Python, is then the path that runs.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from shield.cri import fast as cri_fast

__all__ = [
    "PYTHON_KERNELS",
    "active",
    "conflicts",
    "crossing",
    "frenet",
    "interp",
    "lane_samples",
    "nearest",
    "off_road",
    "on_lanes",
    "relative_log_q",
    "required",
]

_EPS = 1e-6  # as shield.filter.kinematics._EPS
_TWO_PI = 2.0 * math.pi

# conflicts' float output rows and boolean output rows
F_U_LON, F_GAP, F_T_IN, F_T_OUT, F_HALF_LON, F_HALF_LAT, F_GAP_PATH = range(7)
N_FLOAT = 7
B_AHEAD, B_IN_PATH, B_ENTERING, B_CROSSING = range(4)
N_BOOL = 4
# conflicts' packed parameters
P_MARGIN, P_LIM, P_CONFLICT_MARGIN, P_ENTERING_H, P_CONFLICT_H = range(5)


# ---- scalar helpers (numpy's semantics, operation by operation) ------------------------------


def _wrap(a):
    """shield.cri.risk.wrap_angle of one value: np.mod(a + pi, 2 pi) - pi, -pi taken as pi."""
    w = (a + math.pi) % _TWO_PI - math.pi
    return math.pi if w == -math.pi else w


def _clip(x, lo, hi):
    """np.clip of one finite value (numpy's maximum, then minimum)."""
    y = x if x > lo else lo
    return y if y < hi else hi


def _seg(px, py, ax, ay, ux, uy, lo, hi):
    """shield.filter.prediction.project of one point on one segment: (along, side, dist2)."""
    vx = px - ax
    vy = py - ay
    along = vx * ux + vy * uy
    side = ux * vy - uy * vx
    t = _clip(along, lo, hi)
    dx = vx - t * ux
    dy = vy - t * uy
    return t, side, dx * dx + dy * dy


# ---- kernels ---------------------------------------------------------------------------------


def _frenet(ax, ay, ux, uy, lo, hi, s_start, tan, offset, hx, hy, hh, s_out, d_out, phi_out):
    """(s, d - offset, phi) of every sample: the nearest segment (first of equals) of the path."""
    n, m = hx.shape
    for r in range(n):
        for j in range(m):
            px, py = hx[r, j], hy[r, j]
            tb, sb, best = _seg(px, py, ax[0], ay[0], ux[0], uy[0], lo[0], hi[0])
            kb = 0
            for k in range(1, ax.shape[0]):
                t, side, d2 = _seg(px, py, ax[k], ay[k], ux[k], uy[k], lo[k], hi[k])
                if d2 < best:
                    tb, sb, best, kb = t, side, d2, k
            s_out[r, j] = s_start[kb] + tb
            d_out[r, j] = sb - offset
            phi_out[r, j] = _wrap(hh[r, j] - tan[kb])


def _nearest(px, py, ax, ay, ux, uy, length):
    """The segment nearest to one point (the first of equals): (index, along, side, dist2)."""
    tb, sb, best = _seg(px, py, ax[0], ay[0], ux[0], uy[0], 0.0, length[0])
    kb = 0
    for k in range(1, ax.shape[0]):
        t, side, d2 = _seg(px, py, ax[k], ay[k], ux[k], uy[k], 0.0, length[k])
        if d2 < best:
            tb, sb, best, kb = t, side, d2, k
    return kb, tb, sb, best


def _first_run(g, r, t, dt):
    """shield.filter.kinematics._first_run of row ``r``: (t_in, t_out, last)."""
    m = g.shape[1]
    first = -1
    for j in range(m):
        if g[r, j] <= 0.0:
            first = j
            break
    if first < 0:
        return math.inf, -math.inf, -1
    last = m - 1
    for j in range(first + 1, m):
        if not g[r, j] <= 0.0:
            last = j - 1
            break
    before = max(first - 1, 0)
    g0, g1 = g[r, before], g[r, first]
    frac_in = g0 / max(g0 - g1, _EPS) if (first > 0 and g0 > g1) else 1.0
    t_in = t[before] + _clip(frac_in, 0.0, 1.0) * dt if first > 0 else 0.0
    after = min(last + 1, m - 1)
    h0, h1 = g[r, max(last, 0)], g[r, after]
    frac_out = -h0 / max(h1 - h0, _EPS) if (last < m - 1 and h1 > h0) else 0.0
    t_out = t[max(last, 0)] + _clip(frac_out, 0.0, 1.0) * dt
    return t_in, t_out, last


def _bodies(s, d, ca, sa, length, width, e_half_len, e_half_wid, margin, half_lon, half_lat, g):
    """Half extents along / across the path and the lateral gap to the corridor per sample."""
    n, m = s.shape
    for r in range(n):
        for j in range(m):
            half_lon[r, j] = 0.5 * (length[r] * ca[r, j] + width[r] * sa[r, j]) + e_half_len
            half_lat[r, j] = 0.5 * (length[r] * sa[r, j] + width[r] * ca[r, j]) + e_half_wid
            inside = s[r, j] + half_lon[r, j] > 0.0
            g[r, j] = abs(d[r, j]) - half_lat[r, j] - margin if inside else 1.0e6


def _speed(s, r, j, dt):
    """np.gradient(s, dt, axis=1)[r, j] (uniform spacing, first-order edges)."""
    m = s.shape[1]
    if j == 0:
        return (s[r, 1] - s[r, 0]) / dt
    if j == m - 1:
        return (s[r, m - 1] - s[r, m - 2]) / dt
    return (s[r, j + 1] - s[r, j - 1]) / (2.0 * dt)


def _zone(s, g, half_lon, r, last):
    """Front and back of the zone row ``r``'s first run covers [m] (inf / -inf: no run)."""
    lo, hi, h = math.inf, -math.inf, -math.inf
    for j in range(s.shape[1]):
        h = max(h, half_lon[r, j])
        if j <= last and g[r, j] <= 0.0:
            lo = min(lo, s[r, j])
            hi = max(hi, s[r, j])
    return lo - h, hi + h


def _flags(s, phi, half_lon, r, j_in, t_in, t_out, last, gap, v, ahead, occ0, q):
    """(in_path, entering, crossing) of row ``r`` (kinematics.kinematics and _entering)."""
    m = s.shape[1]
    lim = q[P_LIM]
    rel0 = abs(phi[r, 0])
    aligned_now = (rel0 < lim) or (rel0 > math.pi - lim)
    t_arrive = max(gap, 0.0) / max(v, 0.1)
    leaves = (last < m - 1) and (t_out + q[P_CONFLICT_MARGIN] < t_arrive) and not aligned_now
    in_path = occ0 and ahead and not leaves
    phi_in = abs(phi[r, j_in])
    aligned_in = (phi_in < lim) or (phi_in > math.pi - lim)
    finite = t_in != math.inf
    ahead_at_entry = finite and (s[r, j_in] - half_lon[r, j_in] > v * (t_in if finite else 0.0))
    opposite_in = phi_in > math.pi - lim
    same_in = aligned_in and not opposite_in
    stays = last == m - 1
    turns_in = stays and (abs(phi[r, m - 1]) < lim) and (t_in <= q[P_CONFLICT_H])
    entering = (not occ0) and ahead_at_entry and finite
    entering = entering and (
        (same_in and t_in <= q[P_ENTERING_H]) or (opposite_in and t_in <= q[P_CONFLICT_H]) or turns_in
    )
    crossing = (not in_path) and (not entering) and finite and (t_in <= q[P_CONFLICT_H]) and not aligned_in
    return in_path, entering, crossing


def _conflicts(s, d, phi, ca, sa, length, width, e_half_len, e_half_wid, t, v, q, fo, bo, zone):
    """Everything ``kinematics.kinematics`` derives from (s, d, phi): rows of ``fo``, ``bo``, zone."""
    n, m = s.shape
    half_lon = np.empty((n, m))
    half_lat = np.empty((n, m))
    g = np.empty((n, m))
    _bodies(s, d, ca, sa, length, width, e_half_len, e_half_wid, q[P_MARGIN], half_lon, half_lat, g)
    dt = float(t[1] - t[0])
    for r in range(n):
        t_in, t_out, last = _first_run(g, r, t, dt)
        gap = abs(s[r, 0]) - half_lon[r, 0]
        ahead = s[r, 0] > 0.0
        j_in = 0
        while j_in < m and t[j_in] < t_in:  # np.searchsorted(t, t_in), side left
            j_in += 1
        j_in = min(j_in, m - 1)
        flags = _flags(s, phi, half_lon, r, j_in, t_in, t_out, last, gap, v, ahead, g[r, 0] <= 0.0, q)
        front, back = _zone(s, g, half_lon, r, last)
        fo[F_U_LON, r] = _speed(s, r, j_in if flags[1] else 0, dt)
        fo[F_GAP, r] = gap
        fo[F_T_IN, r], fo[F_T_OUT, r] = t_in, t_out
        zone[r, 0], zone[r, 1] = front, back
        fo[F_HALF_LON, r], fo[F_HALF_LAT, r] = half_lon[r, 0], half_lat[r, 0]
        fo[F_GAP_PATH, r] = abs(d[r, 0]) - half_lat[r, 0]
        bo[B_AHEAD, r] = ahead
        bo[B_IN_PATH, r], bo[B_ENTERING, r], bo[B_CROSSING, r] = flags


def _required(in_path, entering, gap, half_lon, u, obj, acc, has_acc, v, q, out):
    """kinematics.required_decel per hypothesis; q = (lead_brake, standstill_gap, max_brake)."""
    lead_brake, d0, max_brake = q[0], q[1], q[2]
    for r in range(u.shape[0]):
        if not ((in_path[r] or entering[r]) and gap[r] > -0.5 * half_lon[r]):
            out[r] = 0.0
            continue
        b = lead_brake
        if has_acc:
            b = max(b, min(-acc[obj[r]], 12.0))
        v_o = max(u[r], 0.0)
        oncoming = max(-u[r], 0.0) * v / max(max_brake, _EPS)
        room = max(gap[r], 0.0) - d0 + v_o * v_o / (2.0 * b) - oncoming
        if room > 0.05:
            out[r] = v**2 / (2.0 * max(room, 0.05))
        else:
            out[r] = max_brake if v > 0.05 else 0.0


def _stop_or_let_pass(v, dist, t_pass):
    """kinematics.stop_or_let_pass of one zone."""
    stop = v**2 / (2.0 * max(dist, 0.05)) if dist > 0.05 else math.inf
    if not math.isfinite(t_pass):  # the zone's exit unknown: stop before it
        return 0.0 if v <= 0.0 else stop
    t = max(t_pass, _EPS)
    late = 2.0 * (v * t - dist) / (t * t)
    moving_at_t = v - late * t >= 0.0
    if v * t <= dist:
        slow = 0.0
    else:
        slow = late if (moving_at_t and dist > 0) else stop
    return slow if slow < stop else stop


def _crossing(sel, t_in_all, t_out_all, zone, v_ego, accel, q, bo, fo):
    """kinematics.crossing_conflicts: bo rows (conflict, inside, clear), fo (a_yield, t_object, t_ego).

    q = (conflict_margin, yield_gap).
    """
    m, gap = q[0], q[1]
    v = max(v_ego, 0.1)
    for r in range(sel.shape[0]):
        t_in = t_in_all[r] if sel[r] else 0.0
        t_out = t_out_all[r] if sel[r] else 0.0
        front, back = zone[r, 0], zone[r, 1]
        e_in = max(front, 0.0) / v
        e_out = back / v
        overlap = (e_in < t_out + m) and (t_in < e_out + m)
        conflict = sel[r] and back > 0.0 and overlap
        inside = conflict and front <= 0.0
        if accel > 0:
            e_out_acc = (-v_ego + math.sqrt(v_ego**2 + 2.0 * accel * max(back, 0.0))) / accel
        else:
            e_out_acc = e_out
        clear = conflict and not inside and (e_out_acc + m <= t_in)
        a_yield = 0.0
        if conflict and not inside and not clear:
            a_yield = _stop_or_let_pass(v_ego, front - gap, t_out + m)
            if not math.isfinite(a_yield):
                a_yield = _stop_or_let_pass(v_ego, front, t_out + m)
        bo[0, r], bo[1, r], bo[2, r] = conflict, inside, clear
        fo[0, r] = a_yield
        fo[1, r] = t_in if sel[r] else math.inf
        fo[2, r] = e_in if sel[r] else math.inf


def _on_lanes(x, y, h, ax, ay, ux, uy, length, heading, s0, lim2, starts, max_dpsi, out, lanes):
    """prediction._on_lanes: rows (object, lane, s0, d0) of ``out``; returns the row count."""
    n_seg, n_lanes = ax.shape[0], starts.shape[0]
    count = 0
    for i in range(x.shape[0]):
        for ln in range(n_lanes):
            end = starts[ln + 1] if ln + 1 < n_lanes else n_seg
            best, kb, tb, sb = math.inf, -1, 0.0, 0.0
            for k in range(starts[ln], end):
                t, side, d2 = _seg(x[i], y[i], ax[k], ay[k], ux[k], uy[k], 0.0, length[k])
                if d2 <= lim2[k] and abs(_wrap(h[i] - heading[k])) <= max_dpsi and d2 < best:
                    best, kb, tb, sb = d2, k, t, side
            if kb >= 0:
                out[count, 0], out[count, 1] = s0[kb] + tb, sb
                lanes[count, 0], lanes[count, 1] = i, ln
                count += 1
    return count


def _interp1(x, xp, fx, fy):
    """numpy.interp of one value on two tables (default left / right values)."""
    n = xp.shape[0]
    if x < xp[0]:
        return fx[0], fy[0]
    if x >= xp[n - 1]:  # numpy: x == xp[-1] gives fp[-1], beyond it the right value fp[-1]
        return fx[n - 1], fy[n - 1]
    lo, hi = 0, n
    while lo < hi:  # the largest j with xp[j] <= x (numpy's bisection)
        mid = lo + ((hi - lo) >> 1)
        if x >= xp[mid]:
            lo = mid + 1
        else:
            hi = mid
    j = lo - 1
    if xp[j] == x:
        return fx[j], fy[j]
    dx = x - xp[j]
    sx = (fx[j + 1] - fx[j]) / (xp[j + 1] - xp[j])
    sy = (fy[j + 1] - fy[j]) / (xp[j + 1] - xp[j])
    return sx * dx + fx[j], sy * dx + fy[j]


def _interp(q, back, xp, fx, fy, out):
    """Centreline (x, y) at q, at q + 0.5 and at back: out (6, K, J) = cx, cy, ax, ay, bx, by."""
    n, m = q.shape
    for r in range(n):
        for j in range(m):
            out[0, r, j], out[1, r, j] = _interp1(q[r, j], xp, fx, fy)
            out[2, r, j], out[3, r, j] = _interp1(q[r, j] + 0.5, xp, fx, fy)
            out[4, r, j], out[5, r, j] = _interp1(back[r, j], xp, fx, fy)


def _lane_samples(seqs, s0, travel, fs, fx, fy, start, big, out):
    """The lane hypotheses' centreline samples: out (6, K, J) = cx, cy, ax, ay, bx, by.

    As ``prediction._lane_hypotheses``: row r's sequence ``seqs[r]`` (a slice of the flat
    tables fs, fx, fy) is offset by ``r * big`` along the joined tables, the object at
    ``s0[r] + r * big`` moves by ``travel[r]``; samples at q, q + 0.5 and max(q - 0.5, its first).
    """
    n, m = travel.shape
    total = 0
    for r in range(n):
        total += start[seqs[r] + 1] - start[seqs[r]]
    xp, px, py = np.empty(total), np.empty(total), np.empty(total)
    firsts = np.empty(n)
    pos = 0
    for r in range(n):
        a, b = start[seqs[r]], start[seqs[r] + 1]
        off = r * big
        firsts[r] = fs[a] + off
        for i in range(a, b):
            xp[pos], px[pos], py[pos] = fs[i] + off, fx[i], fy[i]
            pos += 1
    for r in range(n):
        s0k = s0[r] + r * big
        for j in range(m):
            q = s0k + travel[r, j]
            back = q - 0.5
            back = back if back >= firsts[r] else firsts[r]
            out[0, r, j], out[1, r, j] = _interp1(q, xp, px, py)
            out[2, r, j], out[3, r, j] = _interp1(q + 0.5, xp, px, py)
            out[4, r, j], out[5, r, j] = _interp1(back, xp, px, py)


def _log_q(log_m, obj, w, a_obs, w_hyp, a_hyp, sig_w, sig_a, n, out):
    """prediction._assemble's log plausibility less each object's best, in ``out``."""
    best = np.full(max(n, 1), -math.inf)
    for r in range(obj.shape[0]):
        dw = (w[obj[r]] - w_hyp[r]) / sig_w
        da = (a_obs[obj[r]] - a_hyp[r]) / sig_a
        q = log_m[r] - 0.5 * (dw * dw) - 0.5 * (da * da)
        out[r] = q
        if q > best[obj[r]]:
            best[obj[r]] = q
    for r in range(obj.shape[0]):
        out[r] = out[r] - best[obj[r]]


def _off_road(x, y, rows, checks, ax, ay, ux, uy, length, lim2, far):
    """prediction._off_road_ends in place on x, y: returns whether any row was cut."""
    m = x.shape[1]
    cut = False
    for r in rows:
        first = m
        for j in checks:
            off = True
            for k in range(ax.shape[0]):
                d2 = _seg(x[r, j], y[r, j], ax[k], ay[k], ux[k], uy[k], 0.0, length[k])[2]
                if not d2 > lim2[k]:
                    off = False
                    break
            if off:
                first = j
                break
        for j in range(first, m):
            x[r, j] = far
            y[r, j] = far
            cut = True
    return cut


_HELPERS = (
    "_wrap",
    "_clip",
    "_seg",
    "_first_run",
    "_bodies",
    "_speed",
    "_zone",
    "_flags",
    "_interp1",
    "_stop_or_let_pass",
)
_ENTRY_POINTS = (
    "_log_q",
    "_nearest",
    "_frenet",
    "_conflicts",
    "_required",
    "_crossing",
    "_on_lanes",
    "_interp",
    "_lane_samples",
    "_off_road",
)
#: The plain-Python kernels, kept before compilation replaces the module's names.
PYTHON_KERNELS: dict[str, Any] = {name: globals()[name] for name in (*_HELPERS, *_ENTRY_POINTS)}


# ---- compilation and the switch --------------------------------------------------------------


KERNELS = cri_fast.KernelModule(globals(), PYTHON_KERNELS, _HELPERS, "_warm_up")


def active() -> bool:
    """Whether the compiled kernels run now (the assessment's backend choice; compiles once)."""
    return KERNELS.active()


def _warm_up() -> None:
    """Compile (or load) every entry point now, with the argument types the decision uses."""
    seg = np.array([0.0, 1.0])
    pts = np.zeros((1, 2))
    grid = np.zeros((1, 3))
    checks = np.ones(1, np.int64)
    checks.setflags(write=False)  # as prediction._check_times gives them
    frenet((seg, seg, seg, seg, seg, seg, seg, seg), 0.0, pts, pts, pts)
    conflicts(grid, grid, grid, grid, grid, seg[:1], seg[:1], 1.0, 1.0, np.arange(3.0), 1.0, np.zeros(5))
    flags = np.zeros(1, np.bool_)
    required(flags, flags, seg[:1], seg[:1], seg[:1], np.zeros(1, np.int64), seg[:1], 1.0, (1.0, 1.0, 1.0))
    crossing(flags, seg[:1], seg[:1], pts, 1.0, 1.0, (1.0, 1.0))
    relative_log_q(seg, np.zeros(2, np.int64), seg, seg, seg, seg, (1.0, 1.0), 1)
    on_lanes(seg, seg, seg, seg, seg, seg, seg, seg, seg, seg, seg, np.zeros(1, np.int64), 1.0)
    interp(pts, pts, seg, seg, seg)
    ints = np.zeros(1, np.int64)
    lane_samples(ints, seg[:1], pts, (seg, seg, seg, np.array([0, 2], np.int64)), 1.0)
    nearest(0.0, 0.0, seg, seg, seg, seg, seg)
    off_road(pts.copy(), pts.copy(), np.zeros(1, np.int64), checks, seg, seg, seg, seg, seg, seg)


def _k(kernels: dict[str, Any] | None, name: str) -> Any:
    return globals()[name] if kernels is None else kernels[name]


# ---- entry points (array in, array out) -------------------------------------------------------


def nearest(px: float, py: float, ax, ay, ux, uy, length, kernels=None) -> tuple[int, float, float, float]:
    """The segment nearest to (px, py) (first of equals): (index, along, side, squared distance)."""
    k, t, side, d2 = _k(kernels, "_nearest")(float(px), float(py), ax, ay, ux, uy, length)
    return int(k), float(t), float(side), float(d2)


def frenet(
    segments: tuple, offset: float, hx, hy, hh, kernels: dict[str, Any] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, d - offset, phi) of every hypothesis sample on the path, shape (K, J + 1).

    Args:
        segments: The path's segments (ax, ay, ux, uy, lo, hi, s_start, tangent heading), as
            ``shield.filter.kinematics._segments`` gives them.
        offset: The ego's offset from the path [m].
        hx: Hypothesis centres x [m], (K, J + 1).
        hy: Their y [m].
        hh: Their headings [rad].
        kernels: None for the module's (compiled once :func:`active` has run), or
            :data:`PYTHON_KERNELS` (the tests' plain-Python run).
    """
    s, d, phi = np.empty(hx.shape), np.empty(hx.shape), np.empty(hx.shape)
    _k(kernels, "_frenet")(*segments, float(offset), hx, hy, hh, s, d, phi)
    return s, d, phi


def conflicts(
    s, d, phi, ca, sa, length, width, e_half_len: float, e_half_wid: float, t, v: float, q,
    kernels: dict[str, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Float rows (``F_*``, K), boolean rows (``B_*``, K) and the zones (K, 2) of the hypotheses."""
    n = s.shape[0]
    fo, bo, zone = np.empty((N_FLOAT, n)), np.zeros((N_BOOL, n), np.bool_), np.empty((n, 2))
    _k(kernels, "_conflicts")(
        s, d, phi, ca, sa, length, width, float(e_half_len), float(e_half_wid), t, float(v), q, fo, bo, zone
    )
    return fo, bo, zone


def required(in_path, entering, gap, half_lon, u, obj, acc, v: float, q: tuple, kernels=None) -> np.ndarray:
    """Required deceleration per hypothesis (``kinematics.required_decel``); ``acc`` per object.

    ``q``: (lead_brake, standstill_gap, max_brake); ``acc`` empty: no observed accelerations.
    """
    out = np.empty(u.shape[0])
    has = acc.shape[0] > 0
    _k(kernels, "_required")(
        in_path, entering, gap, half_lon, u, obj, acc, has, float(v), np.asarray(q, float), out
    )
    return out


def crossing(
    sel, t_in, t_out, zone, v: float, accel: float, q: tuple, kernels=None
) -> tuple[np.ndarray, np.ndarray]:
    """Crossing conflicts (``kinematics.crossing_conflicts``), each row (K,).

    Returns bool rows (conflict, inside, clear) and float rows (a_yield, t_object, t_ego);
    ``q``: (conflict_margin, yield_gap).
    """
    n = sel.shape[0]
    bo, fo = np.zeros((3, n), np.bool_), np.empty((3, n))
    _k(kernels, "_crossing")(sel, t_in, t_out, zone, float(v), float(accel), np.asarray(q, float), bo, fo)
    return bo, fo


def on_lanes(
    x, y, h, ax, ay, ux, uy, length, heading, s0, lim2, starts, max_dpsi: float,
    kernels: dict[str, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(object, lane) int rows (R, 2) and (s0, d0) float rows (R, 2) of every lane an object is on."""
    cap = x.shape[0] * starts.shape[0]
    out, lanes = np.empty((cap, 2)), np.empty((cap, 2), np.int64)
    n = _k(kernels, "_on_lanes")(
        x, y, h, ax, ay, ux, uy, length, heading, s0, lim2, starts, float(max_dpsi), out, lanes
    )
    return lanes[:n], out[:n]


def interp(q, back, xp, fx, fy, kernels: dict[str, Any] | None = None) -> np.ndarray:
    """numpy.interp of (fx, fy) at q, q + 0.5 and back: (6, K, J) = cx, cy, ax, ay, bx, by."""
    out = np.empty((6, *q.shape))
    _k(kernels, "_interp")(q, back, xp, fx, fy, out)
    return out


def lane_samples(seqs, s0, travel, tables: tuple, big: float, kernels=None) -> np.ndarray:
    """The lane hypotheses' centreline samples (6, K, J): see ``_lane_samples``.

    ``tables``: (s, x, y, start) of the map's numbered sequences (``MapGeometry.flat_sequences``).
    """
    out = np.empty((6, *travel.shape))
    _k(kernels, "_lane_samples")(seqs, s0, travel, *tables, float(big), out)
    return out


def relative_log_q(log_m, obj, w, a_obs, w_hyp, a_hyp, sigmas: tuple, n: int, kernels=None) -> np.ndarray:
    """Each hypothesis' log plausibility less its object's best (``prediction._assemble``).

    ``log_m``: log lane membership per hypothesis; ``w``, ``a_obs``: observed yaw rate and
    acceleration per object; ``w_hyp``, ``a_hyp``: each hypothesis' own; ``sigmas``: (yaw rate,
    acceleration) sigmas; ``n``: the object count.
    """
    out = np.empty(obj.shape[0])
    sig_w, sig_a = float(sigmas[0]), float(sigmas[1])
    _k(kernels, "_log_q")(log_m, obj, w, a_obs, w_hyp, a_hyp, sig_w, sig_a, int(n), out)
    return out


def off_road(x, y, rows, checks, ax, ay, ux, uy, length, lim2, far: float = 1.0e7, kernels=None) -> bool:
    """Cut rows ``rows`` of x, y (in place) from the first check time off every lane."""
    return bool(_k(kernels, "_off_road")(x, y, rows, checks, ax, ay, ux, uy, length, lim2, float(far)))
