"""The paper's risk formulas, one vectorised numpy function each.

Every function broadcasts over arrays of any shape (N objects, or B scenes x N objects) and
works on plain floats too. Names follow the paper ("Context-aware Risk Assessment and Its
Application in Autonomous Driving", section Methodology).
"""

from __future__ import annotations

import math

import numpy as np

# f_orientation's constants, as written in the paper
_ORIENT_SCALE = np.pi / 101.25
_ORIENT_SHIFT = np.pi / 10.0
_ORIENT_SCALE_RAD = 180.0 / 101.25  # the same scale for theta in radians

#: A relative speed along an axis below this [m/s] is no motion: float noise, not an approach.
#: The paper's f_dir switches on the sign of p_dir = dp_dir * v_dir, and with its stability
#: constant epsilon an approach at 1e-16 m/s already scores exp(-|dp| / epsilon): a car holding
#: its lane, whose lateral speed is rounding noise of its heading (a few 1e-16 m/s, its sign set
#: by how the CPU rounds a sine), flipped the lateral factor between 0 and that value from one
#: machine to another. No sensor resolves 1e-9 m/s, so below it the object counts as parallel
#: (f_dir = 0, the paper's value at v_dir = 0); the same threshold tells moving from standing in
#: the conflict mode's contact intervals.
V_STILL = 1e-9


def d_rss(v_rear, v_front, t_reaction: float, a_max: float, a_min: float):
    """RSS safe longitudinal distance, exactly as written in the paper.

    d_rss = v_rear * t_reaction + 1/2 * a_max * t_reaction^2
            + ((v_rear + t_reaction * a_max)^2 - v_front^2) / (2 * a_min)

    The paper writes v_ego for the rear vehicle (the ego following a leading object); the
    envelope also uses it with the roles swapped (an object following the ego). The value is
    not clipped: it is negative when the front vehicle is much faster (the envelope then falls
    back to its minimum reach).

    Args:
        v_rear: Speed of the following vehicle [m/s].
        v_front: Speed of the leading vehicle [m/s].
        t_reaction: Reaction time [s].
        a_max: Maximum acceleration during the reaction time [m/s^2].
        a_min: Minimum braking deceleration [m/s^2], > 0.

    Returns:
        The safe distance [m].
    """
    v_rear = np.asarray(v_rear, dtype=float)
    v_front = np.asarray(v_front, dtype=float)
    return (
        v_rear * t_reaction
        + 0.5 * a_max * t_reaction**2
        + ((v_rear + t_reaction * a_max) ** 2 - v_front**2) / (2.0 * a_min)
    )


def relative_heading_deg(object_heading, ego_heading):
    """Theta = |object heading - ego heading| wrapped to [0, 180] [deg]; inputs in [rad]."""
    return np.degrees(relative_heading(object_heading, ego_heading))


def relative_heading(object_heading, ego_heading):
    """Theta = |object heading - ego heading| wrapped to [0, pi] [rad]; inputs in [rad].

    Computed as arccos(cos(difference)), which wraps without branches.
    """
    return np.arccos(np.cos(np.asarray(object_heading, dtype=float) - ego_heading))


def f_orientation(theta_deg):
    """Orientation risk (Montewka et al.), exactly as written in the paper.

    f_orientation = 0.5 * (1 - cos(theta * pi / 101.25 + pi / 10))

    Args:
        theta_deg: Angle between the object's and the ego's heading [deg], in [0, 180].

    Returns:
        The factor in [0, 1]: 0.0245 for a co-directional object, 1 at theta = 91.125 deg,
        0.0375 head-on.
    """
    return 0.5 * (1.0 - np.cos(np.asarray(theta_deg, dtype=float) * _ORIENT_SCALE + _ORIENT_SHIFT))


def f_orientation_rad(theta):
    """f_orientation of an angle given in [rad] (the same formula, theta_deg = theta * 180 / pi)."""
    return 0.5 - 0.5 * np.cos(theta * _ORIENT_SCALE_RAD + _ORIENT_SHIFT)


def approach_check(dp, v):
    """p_dir = dp_dir * v_dir: negative means the separation along dir is decreasing.

    Args:
        dp: Relative position along the axis, object minus ego [m].
        v: Relative velocity along the axis, object minus ego [m/s].

    Returns:
        The product [m^2/s].
    """
    return np.asarray(dp, dtype=float) * v


def ttc_dir(dp, v, epsilon: float):
    """Directional time-to-collision TTC_dir = |dp_dir| / (|v_dir| + epsilon) [s].

    Args:
        dp: Relative position (or gap) along the axis [m].
        v: Relative velocity along the axis [m/s].
        epsilon: Stability constant [m/s], > 0.
    """
    return np.abs(dp) / (np.abs(v) + epsilon)


def f_dir(dp, v, epsilon: float):
    """Directional TTC risk, exactly as written in the paper.

    f_dir = 0                   if p_dir = dp_dir * v_dir >= 0 (receding or parallel)
            exp(-TTC_dir)       if p_dir < 0 (approaching)

    A relative speed ``|v_dir| <= V_STILL`` (1e-9 m/s) counts as parallel (see
    :data:`V_STILL`: rounding noise must not switch the factor on).

    Args:
        dp: Relative position along the axis (lon or lat), object minus ego [m].
        v: Relative velocity along the axis, object minus ego [m/s].
        epsilon: Stability constant [m/s].

    Returns:
        The factor in [0, 1].
    """
    dp = np.asarray(dp, dtype=float)
    # exp(-TTC) is finite for every finite input (epsilon > 0); the boolean zeroes receding ones
    approaching = (approach_check(dp, v) < 0.0) & (np.abs(v) > V_STILL)
    return np.exp(-ttc_dir(dp, v, epsilon)) * approaching


def f_speed(v_ego, v_limit, lanes):
    """Logistic speed factor (Kutela et al.), exactly as written in the paper.

    f_speed = 1 / (1 + exp(-(5 * (v_ego - v_limit) / v_limit + 1.5 * X_lane - 2)))

    Args:
        v_ego: Ego speed [m/s].
        v_limit: Speed limit [m/s], > 0.
        lanes: Number of lanes X_lane [-].

    Returns:
        The factor in (0, 1).
    """
    v_limit = np.asarray(v_limit, dtype=float)
    z = 5.0 * (np.asarray(v_ego, dtype=float) - v_limit) / v_limit + 1.5 * np.asarray(lanes) - 2.0
    # written as 0.5 * (1 + tanh(z / 2)), the same logistic without overflow for large |z|
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def f_speed_scalar(v_ego: float, v_limit: float, lanes: float) -> float:
    """:func:`f_speed` for plain floats (the same formula through ``math``, for one scene)."""
    z = 5.0 * (v_ego - v_limit) / v_limit + 1.5 * lanes - 2.0
    return 0.5 * (1.0 + math.tanh(0.5 * z))


def f_spatial(*factors):
    """Cumulative spatial risk f_spatial = 1 - prod_i (1 - f_i), f_i in [0, 1]."""
    out: float | np.ndarray = 1.0
    for f in factors:
        out = out * (1.0 - np.asarray(f, dtype=float))
    return 1.0 - out


def speed_modulation(f_spd, speed_ref: float):
    """Speed modulation of the CRI: exp(f_speed - speed_ref) / exp(speed_ref) [-]."""
    return np.exp(np.asarray(f_spd, dtype=float) - speed_ref) / np.exp(speed_ref)


def object_cri(f_spat, f_peak, modulation, alpha: float):
    """Per-object CRI = [alpha * f_spatial + (1 - alpha) * max_i f_i] * modulation."""
    return (alpha * np.asarray(f_spat, dtype=float) + (1.0 - alpha) * f_peak) * modulation


def sector_index(bearing, n_sectors: int):
    """Sector of a bearing: sector k is centred on k * 2 pi / n and covers [c - pi/n, c + pi/n).

    Args:
        bearing: atan2(lateral, longitudinal) in the ego frame [rad].
        n_sectors: Number of sectors n.

    Returns:
        Integer sector indices in [0, n).
    """
    k = np.floor(np.asarray(bearing, dtype=float) * (n_sectors / (2.0 * np.pi)) + 0.5)
    return k.astype(np.int64) % n_sectors


def vector_max_fusion(sectors, centres, beta: float):
    """R_vector, R_max and CRI_final = beta * R_vector + (1 - beta) * R_max.

    R_vector = sqrt((sum_d R_d cos theta_d)^2 + (sum_d R_d sin theta_d)^2), R_max = max_d R_d.

    Args:
        sectors: Sector risks R_d, shape (..., n).
        centres: Central angles theta_d [rad], shape (n,).
        beta: Fusion weight in [0, 1].

    Returns:
        (r_vector, r_max, cri_final), each of shape (...).
    """
    sectors = np.asarray(sectors, dtype=float)
    c = np.asarray(centres, dtype=float)
    r_vector = np.hypot(sectors @ np.cos(c), sectors @ np.sin(c))
    r_max = sectors.max(axis=-1, initial=0.0)
    return r_vector, r_max, beta * r_vector + (1.0 - beta) * r_max


def wrap_angle(a):
    """Wrap angles to (-pi, pi] [rad]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)
