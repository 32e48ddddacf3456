"""Kinematic threats of one tick: who is in the ego's path, entering it, or crossing it.

Everything here is plain kinematics on the assessment's ego-frame arrays (the CRI factors are
not used), vectorised over the N objects:

* Absolute object velocity in the ego frame: ``u_lon = v + v_lon`` (along the ego heading),
  ``u_lat = v_lat``.
* The ego's path is the arc of its current curvature ``kappa`` [1/m] (yaw rate over speed,
  estimated by the decider): at longitudinal distance ``s`` it is ``kappa * s^2 / 2`` to the
  side, so an object's offset from the path is ``lat_p = lat - kappa * max(lon, 0)^2 / 2``.
* In the path: ahead (``lon > 0``) and the lateral gap to the path ``|lat_p| - half_lat`` at
  most ``path_margin``, unless it moves across the path and leaves it ``conflict_margin``
  before the ego reaches it (at its current speed). Entering: closing on the path laterally faster than
  ``entering_speed`` and reaching it within ``entering_horizon``, while still ahead of the ego.
* Crossing: heading differs from the ego's by more than ``crossing_angle`` and less than
  ``180 - crossing_angle`` degrees.

Required deceleration (the kinematic floor). To stop ``standstill_gap`` behind an object ahead
at bumper gap ``g`` that may itself brake with ``b`` from its speed ``v_o`` (the assumed
``lead_brake``, or a harder observed deceleration):

    a_req = v^2 / (2 * (g - d_0 + v_o^2 / (2 b)))        [m/s^2]

An oncoming object in the path (``u_lon < 0``) counts as stopped, its approach shortening the
gap by ``|u_lon| * v / b_ego`` (its travel while the ego stops).

Crossing conflicts. The object occupies the ego's path during ``[t_in, t_out]`` (when its body
overlaps the path laterally, at constant velocity); the conflict point lies at
``x_c = lon + u_lon * t_c`` along the ego's path, ``t_c = -lat_p / u_lat``. The ego occupies it
during ``[(x_c - h) / v, (x_c + h) / v]`` (``h`` the summed half lengths). If the two overlap
within ``conflict_margin`` (at its current speed the ego would not be out ``conflict_margin``
before the object arrives): *clear* if the ego, accelerating with ``clear_accel``, leaves the
zone ``conflict_margin`` before the object arrives; else *yield*:
the least deceleration that either lets the object pass first or stops the ego ``yield_gap``
before the zone; *inside* when the ego is already in the zone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shield.cri.assess import Assessment
from shield.cri.risk import wrap_angle
from shield.cri.scene import Scene
from shield.filter.params import ShieldParams

_EPS = 1e-6


@dataclass(frozen=True)
class Kinematics:
    """Per-object kinematic view of one tick (arrays of shape (N,)).

    Attributes:
        v: Ego speed [m/s], >= 0.
        u_lon: Object speed along the ego heading [m/s].
        u_lat: Object speed across it [m/s].
        gap_lon: Bumper gap along the ego heading [m].
        lat_p: Lateral offset from the ego's (curved) path [m].
        gap_path: Lateral gap of the body to the path [m].
        ahead: Object ahead (lon > 0).
        in_path: Object in the path now.
        entering: Object entering the path.
        crossing: Crossing traffic.
        half_lon: Summed half lengths along the ego heading [m].
        half_lat: Summed half widths across it [m].
        lon: Longitudinal offset [m].
        lat: Lateral offset [m].
    """

    v: float
    u_lon: np.ndarray
    u_lat: np.ndarray
    gap_lon: np.ndarray
    lat_p: np.ndarray
    gap_path: np.ndarray
    ahead: np.ndarray
    in_path: np.ndarray
    entering: np.ndarray
    crossing: np.ndarray
    half_lon: np.ndarray
    half_lat: np.ndarray
    lon: np.ndarray
    lat: np.ndarray


def kinematics(scene: Scene, a: Assessment, p: ShieldParams, curvature: float = 0.0) -> Kinematics:
    """The kinematic view of one scene (see the module docstring)."""
    v = max(float(scene.ego.speed), 0.0)
    lon, lat = a.lon, a.lat
    u_lon, u_lat = v + a.v_lon, a.v_lat
    half_lon = np.abs(lon) - a.gap_lon
    half_lat = np.abs(lat) - a.gap_lat
    lat_p = lat - 0.5 * curvature * np.maximum(lon, 0.0) ** 2
    gap_path = np.abs(lat_p) - half_lat
    ahead = lon > 0.0
    # an object moving across the path that leaves it before the ego gets there is not in it
    away = np.abs(u_lat) > p.entering_speed
    t_leave = (half_lat + p.path_margin - np.sign(u_lat) * lat_p) / np.maximum(np.abs(u_lat), _EPS)
    t_arrive = np.maximum(a.gap_lon, 0.0) / max(v, 0.1)
    gone = away & (t_leave + p.conflict_margin < t_arrive)
    in_path = ahead & (gap_path <= p.path_margin) & ~gone
    closing = -np.sign(lat_p) * u_lat
    t_enter = np.where(
        closing > p.entering_speed, (gap_path - p.path_margin) / np.maximum(closing, _EPS), np.inf
    )
    gap_at_entry = a.gap_lon + a.v_lon * np.minimum(t_enter, p.entering_horizon)
    rel = np.abs(wrap_angle(scene.objects.heading - scene.ego.heading))
    lim = math.radians(p.crossing_angle)
    crossing = (rel > lim) & (rel < math.pi - lim)
    entering = ahead & ~in_path & ~crossing & (t_enter <= p.entering_horizon) & (gap_at_entry > 0.0)
    return Kinematics(
        v=v,
        u_lon=u_lon,
        u_lat=u_lat,
        gap_lon=a.gap_lon,
        lat_p=lat_p,
        gap_path=gap_path,
        ahead=ahead,
        in_path=in_path,
        entering=entering,
        crossing=crossing,
        half_lon=half_lon,
        half_lat=half_lat,
        lon=lon,
        lat=lat,
    )


def required_decel(
    k: Kinematics, p: ShieldParams, max_brake: float, observed_accel: np.ndarray | None = None
) -> np.ndarray:
    """a_req [m/s^2] to stop behind each object in or entering the path (0 for the others).

    See the module docstring for the formula. A gap already used up gives ``max_brake`` while
    the ego moves (and 0 at standstill).
    """
    sel = (k.in_path | k.entering) & (k.gap_lon > -0.5 * k.half_lon)
    if not sel.any():
        return np.zeros_like(k.u_lon)
    b = np.full_like(k.u_lon, p.lead_brake)
    if observed_accel is not None:
        b = np.maximum(b, np.minimum(-observed_accel, 12.0))
    v_o = np.maximum(k.u_lon, 0.0)
    oncoming = np.maximum(-k.u_lon, 0.0) * k.v / max(max_brake, _EPS)
    room = np.maximum(k.gap_lon, 0.0) - p.standstill_gap + v_o**2 / (2.0 * b) - oncoming
    need = np.where(room > 0.05, k.v**2 / (2.0 * np.maximum(room, 0.05)), max_brake if k.v > 0.05 else 0.0)
    return np.where(sel, need, 0.0)


@dataclass(frozen=True)
class Conflicts:
    """Crossing conflicts per object.

    Attributes:
        conflict: Whether the object's and the ego's occupancies of a conflict zone overlap.
        inside: Conflict and the ego is already in the zone.
        clear: Conflict the ego can clear ahead of the object by accelerating (at its current
            speed it would not: that is what makes it a conflict).
        a_yield: Deceleration needed to let the object pass first or stop before the zone
            [m/s^2] (inf: neither is possible).
        t_object: Time the object enters the ego's path [s].
    """

    conflict: np.ndarray
    inside: np.ndarray
    clear: np.ndarray
    a_yield: np.ndarray
    t_object: np.ndarray


def _stop_or_let_pass(v: float, dist: np.ndarray, t_pass: np.ndarray) -> np.ndarray:
    """The least deceleration that keeps the ego out of a zone ``dist`` ahead until ``t_pass``."""
    stop = np.where(dist > 0.05, v**2 / (2.0 * np.maximum(dist, 0.05)), np.inf)
    t = np.maximum(t_pass, _EPS)
    late = 2.0 * (v * t - dist) / t**2  # arrive exactly at t_pass, still moving
    moving_at_t = v - late * t >= 0.0
    slow = np.where(v * t <= dist, 0.0, np.where(moving_at_t & (dist > 0), late, stop))
    return np.minimum(slow, stop)


def crossing_conflicts(k: Kinematics, p: ShieldParams, accel: float) -> Conflicts:
    """Conflicts with crossing traffic (see the module docstring).

    Args:
        k: The tick's kinematics.
        p: Parameters.
        accel: Acceleration available to clear a zone [m/s^2].
    """
    n = k.u_lon.shape[0]
    none = np.zeros(n, dtype=bool)
    sel = k.crossing & (np.abs(k.u_lat) > 0.1) & (k.lat_p * k.u_lat < 0.0)
    if not sel.any():
        inf = np.full(n, np.inf)
        return Conflicts(none, none, none, np.zeros(n), inf)
    u_lat = np.where(sel, k.u_lat, 1.0)
    t_c = -k.lat_p / u_lat
    t_in = np.maximum((np.abs(k.lat_p) - k.half_lat) / np.abs(u_lat), 0.0)
    t_out = (np.abs(k.lat_p) + k.half_lat) / np.abs(u_lat)
    x_c = k.lon + k.u_lon * t_c
    h = k.half_lon  # summed half extents along the ego heading
    front, back = x_c - h, x_c + h
    v = max(k.v, 0.1)
    e_in = np.maximum(front, 0.0) / v
    e_out = back / v
    m = p.conflict_margin
    overlap = (e_in < t_out + m) & (t_in < e_out + m)
    conflict = sel & (back > 0.0) & overlap & (t_in <= p.conflict_horizon)
    inside = conflict & (front <= 0.0)
    # clearing with acceleration: time to cover `back` from speed v at `accel`
    if accel > 0:
        e_out_acc = (-k.v + np.sqrt(k.v**2 + 2.0 * accel * np.maximum(back, 0.0))) / accel
    else:
        e_out_acc = e_out
    clear = conflict & ~inside & (e_out_acc + m <= t_in)
    a_yield = _stop_or_let_pass(k.v, front - p.yield_gap, t_out + m)
    a_yield = np.where(np.isfinite(a_yield), a_yield, _stop_or_let_pass(k.v, front, t_out + m))
    a_yield = np.where(conflict & ~inside & ~clear, a_yield, 0.0)
    return Conflicts(conflict, inside, clear, a_yield, np.where(sel, t_in, np.inf))
