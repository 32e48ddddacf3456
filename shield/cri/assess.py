"""One CRI assessment: scene -> per-object factors -> sectors -> CRI_final and dominant direction.

The same array code serves one scene (objects of shape (N,)) and a batch of scenes (objects of
shape (B, N) with a mask), so the batch path cannot drift from the single-scene path.

Safety envelope (the paper gives its idea, not its details; these are the project's choices,
all parameters of :class:`~shield.cri.params.CRIParams`):

* Longitudinal reach. For an object ahead (longitudinal offset >= 0) the ego follows it:
  d_rss(v_rear = ego speed, v_front = object's speed along the ego heading). For an object
  behind it follows the ego: d_rss(v_rear = object's speed along the ego heading, v_front = ego
  speed). Speeds below zero (an oncoming object, a reversing ego) count as 0, so an oncoming
  object ahead is treated like a stopped one. The object is inside if its bumper-to-bumper gap
  along the ego heading is at most max(d_rss, min_reach): at low speed the envelope keeps
  ``min_reach`` metres.
* Lateral reach. ``lane_width * min(lateral_lanes, lanes - 0.5)`` from the ego's centre to the
  object's centre: the own lane on a one-lane road, the own lane and one neighbour on each side
  by default on wider roads.
* Crossing traffic. With ``crossing_envelope`` an object whose heading is within
  ``crossing_angle`` of 90 degrees to the ego's is also inside laterally while its lateral gap
  is at most max(its own stopping distance d_rss(v_rear = its lateral closing speed,
  v_front = 0), min_reach): at an intersection, a car that could no longer stop before the
  ego's path is in the envelope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from shield.cri import fast as _fast
from shield.cri import risk
from shield.cri.params import CRIParams, TTCMode
from shield.cri.scene import Scene, SceneBatch

_DEFAULT = CRIParams()
_BIG = 1e12  # stands for +infinity in interval arithmetic


@dataclass(slots=True)
class Assessment:
    """The result of one assessment (arrays for a single scene, or with a leading B for a batch).

    Treat it as read-only: the wrappers share one assessment per step.

    Attributes:
        f_orientation: Orientation factor per object, (..., N).
        f_lon: Longitudinal TTC factor per object, (..., N).
        f_lat: Lateral TTC factor per object, (..., N).
        f_spatial: 1 - prod(1 - f_i) per object, (..., N).
        cri_objects: Per-object CRI, reported for every object, (..., N).
        in_envelope: Whether the object is inside the safety envelope, (..., N).
        d_rss: The RSS distance of the object's longitudinal reach [m], (..., N), unclipped.
        sector: Sector index of the object, (..., N).
        bearing: atan2(lateral, longitudinal) in the ego frame [rad], (..., N).
        lon: Longitudinal offset, object minus ego, in the ego frame [m], (..., N).
        lat: Lateral offset in the ego frame [m] (in highway-env positive is right), (..., N).
        v_lon: Longitudinal relative velocity, object minus ego [m/s], (..., N).
        v_lat: Lateral relative velocity [m/s], (..., N).
        gap_lon: Bumper-to-bumper gap along the ego heading [m] (negative: overlapping), (..., N).
        gap_lat: Side-to-side gap across the ego heading [m] (negative: overlapping), (..., N).
        sectors: Sector risks R_d, (..., n).
        r_vector: Magnitude of the sector risk vector, (...).
        r_max: Largest sector risk, (...).
        cri: CRI_final = beta * r_vector + (1 - beta) * r_max, (...).
        dominant_sector: argmax_d R_d, or -1 when every sector is 0 (ties: lowest index), (...).
        dominant_angle: Centre of the dominant sector wrapped to (-pi, pi] [rad]; 0 when none.
        f_speed: Speed factor, (...).
        modulation: exp(f_speed - speed_ref) / exp(speed_ref), (...).
        mask: Which object slots are real, (B, N), for a batch; None for one scene.
    """

    f_orientation: np.ndarray
    f_lon: np.ndarray
    f_lat: np.ndarray
    f_spatial: np.ndarray
    cri_objects: np.ndarray
    in_envelope: np.ndarray
    d_rss: np.ndarray
    sector: np.ndarray
    bearing: np.ndarray
    lon: np.ndarray
    lat: np.ndarray
    v_lon: np.ndarray
    v_lat: np.ndarray
    gap_lon: np.ndarray
    gap_lat: np.ndarray
    sectors: np.ndarray
    r_vector: float | np.ndarray
    r_max: float | np.ndarray
    cri: float | np.ndarray
    dominant_sector: int | np.ndarray
    dominant_angle: float | np.ndarray
    f_speed: float | np.ndarray
    modulation: float | np.ndarray
    mask: np.ndarray | None

    @property
    def ttc_lon(self) -> np.ndarray:
        """Longitudinal TTC [s] behind f_lon (= -ln f_lon; +inf where f_lon is 0)."""
        return _ttc_of(self.f_lon)

    @property
    def ttc_lat(self) -> np.ndarray:
        """Lateral TTC [s] behind f_lat (= -ln f_lat; +inf where f_lat is 0)."""
        return _ttc_of(self.f_lat)


def _ttc_of(f: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return -np.log(f)


def contact_interval(dp, v, s):
    """Time interval during which |dp + v t| < s (constant velocity); (enter, exit) [s]."""
    moving = np.abs(v) > risk.V_STILL
    safe_v = np.where(moving, v, 1.0)
    t1 = (-s - dp) / safe_v
    t2 = (s - dp) / safe_v
    inside = np.abs(dp) < s
    enter = np.where(moving, np.minimum(t1, t2), np.where(inside, -_BIG, _BIG))
    leave = np.where(moving, np.maximum(t1, t2), np.where(inside, _BIG, -_BIG))
    return enter, leave


@lru_cache(maxsize=32)
def _sector_tables(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    centres = 2.0 * np.pi * np.arange(n) / n
    for a in (centres, np.cos(centres), np.sin(centres)):
        a.setflags(write=False)
    idx = np.arange(n)
    idx.setflags(write=False)
    angles = risk.wrap_angle(centres)
    angles.setflags(write=False)
    return centres, np.cos(centres), np.sin(centres), idx, angles


def _core(ego, road, state, mask, p: CRIParams, batch: bool) -> Assessment:
    """Shared array code for one scene and for a batch: ego frame, envelope, factors, sectors.

    Its steps (:func:`_scene_terms`, :func:`_factors`, :func:`_aggregate`) keep the order of
    the float operations that the compiled kernel of :mod:`shield.cri.fast` mirrors, so both
    paths give the same values (the kernel's identity tests compare them).

    Args:
        ego: (x, y, heading, speed, length, width): floats, or (B, 1) columns for a batch.
        road: (speed_limit, lanes, lane_width): floats, or (B, 1) columns.
        state: Object states, (7, N) or (7, B, N), rows in ``OBJECT_FIELDS`` order.
        mask: None (every object real) or (B, N) booleans.
        p: Parameters.
        batch: Whether the inputs are a batch.
    """
    ex, ey, eh, ev, el, ew = ego
    limit, lanes, lane_w = road
    x, y, h, vx, vy, length, width = state
    c, s, ev_pos, lat_reach, fs, mod = _scene_terms(eh, ev, limit, lanes, lane_w, p, batch)

    # ego frame: lon along the heading, lat = heading + 90 deg; object minus ego
    dx, dy = x - ex, y - ey
    lon = c * dx + s * dy
    lat = c * dy - s * dx
    v_obj_lon = c * vx + s * vy  # the object's own speed along the ego heading
    v_lon = v_obj_lon - ev  # ego velocity is ev * (cos h, sin h)
    v_lat = c * vy - s * vx

    theta = risk.relative_heading(h, eh)  # [rad] in [0, pi]
    cos_t, sin_t = np.abs(np.cos(theta)), np.sin(theta)
    half_lon = 0.5 * (length * cos_t + width * sin_t + el)  # half-extents summed along lon

    # --- safety envelope (see the module docstring) ----------------------------------------
    vo_pos = np.maximum(v_obj_lon, 0.0)
    v_rear = vo_pos + (lon >= 0.0) * (ev_pos - vo_pos)  # ego if the object is ahead, else object
    v_front = (ev_pos + vo_pos) - v_rear
    d = risk.d_rss(v_rear, v_front, p.t_reaction, p.a_max, p.a_min)
    half_lat = 0.5 * (length * sin_t + width * cos_t + ew)
    gap_lon = np.abs(lon) - half_lon
    gap_lat = np.abs(lat) - half_lat
    in_lon = gap_lon <= np.maximum(d, p.min_reach)
    in_lat = np.abs(lat) <= lat_reach
    if p.crossing_envelope:
        crossing = np.abs(theta - 0.5 * np.pi) <= math.radians(p.crossing_angle)
        if crossing.any():
            closing = np.maximum(-np.sign(lat) * v_lat, 0.0)
            d_cross = risk.d_rss(closing, 0.0, p.t_reaction, p.a_max, p.a_min)
            in_lat = in_lat | (crossing & (gap_lat <= np.maximum(d_cross, p.min_reach)))
    in_env = in_lon & in_lat
    if mask is not None:
        in_env = in_env & mask

    f_or, f_lon, f_lat = _factors(theta, lon, lat, v_lon, v_lat, gap_lon, gap_lat, half_lon, half_lat, p)
    spatial = risk.f_spatial(f_or, f_lon, f_lat)
    peak = np.maximum(np.maximum(f_or, f_lon), f_lat)
    cri_obj = risk.object_cri(spatial, peak, mod, p.alpha)

    bearing, sec, sectors, r_vector, r_max, final, dom, angle = _aggregate(
        cri_obj, in_env, lon, lat, p, batch
    )
    if batch:
        fs, mod = fs[:, 0], mod[:, 0]
    return Assessment(
        f_orientation=f_or,
        f_lon=f_lon,
        f_lat=f_lat,
        f_spatial=spatial,
        cri_objects=cri_obj,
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
        r_vector=r_vector,
        r_max=r_max,
        cri=final,
        dominant_sector=dom,
        dominant_angle=angle,
        f_speed=fs,
        modulation=mod,
        mask=mask,
    )


def _scene_terms(eh, ev, limit, lanes, lane_w, p: CRIParams, batch: bool) -> tuple:
    """Scene-level values of :func:`_core`: (cos h, sin h, max(speed, 0), lateral reach, f_speed, modulation).

    Plain floats for one scene (cheaper than numpy scalars), else (B, 1) columns.
    """
    if batch:
        c, s = np.cos(eh), np.sin(eh)
        ev_pos = np.maximum(ev, 0.0)
        lat_reach = lane_w * np.minimum(p.lateral_lanes, lanes - 0.5)
        fs = risk.f_speed(ev, limit, lanes)
        mod = risk.speed_modulation(fs, p.speed_ref)
    else:
        c, s = math.cos(eh), math.sin(eh)
        ev_pos = max(ev, 0.0)
        lat_reach = lane_w * min(p.lateral_lanes, lanes - 0.5)
        fs = risk.f_speed_scalar(ev, limit, lanes)
        mod = math.exp(fs - p.speed_ref) / math.exp(p.speed_ref)
    return c, s, ev_pos, lat_reach, fs, mod


def _factors(theta, lon, lat, v_lon, v_lat, gap_lon, gap_lat, half_lon, half_lat, p: CRIParams) -> tuple:
    """The risk factors (f_orientation, f_lon, f_lat) per object, by ``p.ttc_mode``."""
    f_or = risk.f_orientation_rad(theta)
    if p.ttc_mode == TTCMode.PAPER:
        f_lon = risk.f_dir(lon, v_lon, p.epsilon)
        f_lat = risk.f_dir(lat, v_lat, p.epsilon)
    elif p.ttc_mode == TTCMode.EXTENT:
        f_lon, f_lat = _extent_factors(lon, lat, v_lon, v_lat, gap_lon, gap_lat, p.epsilon)
    else:
        f_lon, f_lat, hit = _conflict_factors(lon, lat, v_lon, v_lat, half_lon, half_lat, p.conflict_horizon)
        f_or = f_or * hit
    return f_or, f_lon, f_lat


def _aggregate(cri_obj, in_env, lon, lat, p: CRIParams, batch: bool) -> tuple:
    """Direction-aware aggregation: (bearing, sector, R_d, r_vector, r_max, CRI_final, dominant, its angle).

    Scene values are floats and ints for one scene, (B,) arrays for a batch.
    """
    n = p.n_sectors
    _, cos_c, sin_c, _, angles = _sector_tables(n)
    bearing = np.arctan2(lat, lon)
    sec = risk.sector_index(bearing, n)
    contrib = cri_obj * in_env
    sectors: np.ndarray
    if batch:
        b = lon.shape[0]
        flat = np.zeros(b * n)
        np.maximum.at(flat, (sec + n * np.arange(b)[:, None]).ravel(), contrib.ravel())
        sectors = flat.reshape(b, n)
    else:
        sectors = np.zeros(n)
        np.maximum.at(sectors, sec, contrib)
    r_vector: Any = np.hypot(sectors @ cos_c, sectors @ sin_c)  # (B,) for a batch, else a float
    r_max: Any = sectors.max(axis=-1)
    final = p.beta * r_vector + (1.0 - p.beta) * r_max
    dom: Any
    angle: Any
    if batch:
        dom = np.where(r_max > 0.0, np.argmax(sectors, axis=-1), -1)
        angle = np.where(dom >= 0, angles[np.maximum(dom, 0)], 0.0)
    else:
        r_max = float(r_max)
        dom = int(sectors.argmax()) if r_max > 0.0 else -1
        angle = float(angles[dom]) if dom >= 0 else 0.0
        r_vector, final = float(r_vector), float(final)
    return bearing, sec, sectors, r_vector, r_max, final, dom, angle


def _extent_factors(lon, lat, v_lon, v_lat, gap_lon, gap_lat, eps):
    """The ``"extent"`` TTC variant: TTC over the gap between bodies along each axis.

    An axis on which the bodies already overlap carries no approach risk (the other axis
    decides contact); overlap on both axes is contact, factor 1 on both.
    """
    ov_lon, ov_lat = gap_lon < 0.0, gap_lat < 0.0
    contact = ov_lon & ov_lat
    f_lon = risk.f_dir(np.copysign(np.maximum(gap_lon, 0.0), lon), v_lon, eps) * ~ov_lon
    f_lat = risk.f_dir(np.copysign(np.maximum(gap_lat, 0.0), lat), v_lat, eps) * ~ov_lat
    return np.where(contact, 1.0, f_lon), np.where(contact, 1.0, f_lat)


def _conflict_factors(lon, lat, v_lon, v_lat, half_lon, half_lat, horizon):
    """The ``"conflict"`` variant: first contact of the two boxes at constant relative velocity.

    Returns (f_lon, f_lat, hit): exp(-TTC_contact) on the axis that closes last, 0 elsewhere,
    and whether contact happens within ``horizon`` seconds.
    """
    en_lon, ex_lon = contact_interval(lon, v_lon, half_lon)
    en_lat, ex_lat = contact_interval(lat, v_lat, half_lat)
    enter = np.maximum(en_lon, en_lat)
    leave = np.minimum(ex_lon, ex_lat)
    hit = (enter <= leave) & (leave >= 0.0) & (enter <= horizon)
    f_hit = np.exp(-np.maximum(enter, 0.0)) * hit
    lon_binds = en_lon >= en_lat
    return f_hit * lon_binds, f_hit * ~lon_binds, hit


def assess(scene: Scene, params: CRIParams = _DEFAULT) -> Assessment:
    """Assess one scene.

    Args:
        scene: A validated scene.
        params: CRI parameters.

    Returns:
        The :class:`Assessment`: per-object arrays of shape (N,), scene values as floats and
        ints, ``mask`` None (every object is real). Up to ``shield.cri.fast.MAX_OBJECTS`` objects
        the compiled kernel of :mod:`shield.cri.fast` computes it when numba is installed (the same
        values to 1e-12; ``CRI_SHIELD_NO_NUMBA=1`` forces this numpy code).
    """
    fast = _fast.single(scene, params)
    if fast is not None:
        return fast
    e, r = scene.ego, scene.road
    return _core(
        (e.x, e.y, e.heading, e.speed, e.length, e.width),
        (r.speed_limit, float(r.lanes), r.lane_width),
        scene.objects.state,
        None,
        params,
        batch=False,
    )


def assess_batch(batch: SceneBatch, params: CRIParams = _DEFAULT, threads: int = 1) -> Assessment:
    """Assess B scenes at once; per-object arrays have shape (B, N), scene values (B,).

    With numba installed the compiled kernel of :mod:`shield.cri.fast` computes it (the same values
    to 1e-12; ``CRI_SHIELD_NO_NUMBA=1`` forces this numpy code).

    Args:
        batch: The padded scenes.
        params: CRI parameters.
        threads: Threads among which the compiled kernel shares the scenes (the same values);
            1, the default, for one (the study runs one process per core already). The numpy
            path runs on one.

    Raises:
        ValueError: If ``threads`` is not an integer >= 1.
    """
    threads = _fast.check_threads(threads)
    fast = _fast.batch(batch, params, threads)
    if fast is not None:
        return fast
    b = batch
    cols = (b.ego_x, b.ego_y, b.ego_heading, b.ego_speed, b.ego_length, b.ego_width)
    road = (b.speed_limit, b.lanes, b.lane_width)
    return _core(
        tuple(a[:, None] for a in cols),
        tuple(a[:, None] for a in road),
        b.state,
        b.mask,
        params,
        batch=True,
    )
