"""Applying an envelope to an action (numpy only; adapters call these).

Continuous. The acceleration component ``u`` (normalised by the space's bounds: ``u = x / high``
for ``x > 0``, ``u = x / -low`` for ``x < 0``) means the physical acceleration
``u * max_accel`` for ``u >= 0`` and ``u * max_brake`` for ``u < 0`` (``ActionSpec.accel_limits``,
declared by the adapter). It is clipped into ``[a_low, a_high]`` and mapped back. Steering
toward the envelope's ``risk_side`` is bounded to ``steer_limit`` of the range on that side. A
lane-change component (``ActionSpec.lane_index``) whose request the envelope refuses is set to 0.
The result is clipped to the space and has its dtype.

Discrete. Every meta-action declares the acceleration it asks for; the allowed ones have it
inside ``[a_low - tolerance, a_high + tolerance]`` and, for lane changes, a permitted side (the
tolerance, 1 m/s^2 by default, is the quantisation a few meta-actions force: a mild bound such as
a speed cap's -1 m/s^2 should not turn into a -4 m/s^2 SLOWER). The policy's action is kept when
allowed; otherwise the allowed action whose acceleration is closest to the policy's clipped into
the envelope (ties: the same lane change side, then no lane change); when none is allowed, the
action whose acceleration is nearest to the envelope, among those whose lane change (if any) is
permitted.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shield.filter.contracts import ActionKind, ActionSpec, Envelope, InterventionKind


def accel_of(u: float, spec: ActionSpec) -> float:
    """Physical acceleration [m/s^2] of a normalised acceleration action ``u`` in [-1, 1]."""
    return u * spec.max_accel if u >= 0 else u * spec.max_brake


def action_of(a: float, spec: ActionSpec) -> float:
    """Normalised acceleration action in [-1, 1] of a physical acceleration ``a`` [m/s^2]."""
    return min(a / spec.max_accel, 1.0) if a >= 0 else max(a / spec.max_brake, -1.0)


def apply_continuous(action: Any, env: Envelope, spec: ActionSpec) -> tuple[np.ndarray, bool]:
    """Clip a continuous action into the envelope; returns (action, changed).

    Raises:
        ValueError: If the action has the wrong shape or is not finite.
    """
    low = np.asarray(spec.low, dtype=float)
    high = np.asarray(spec.high, dtype=float)
    x = np.array(action, dtype=float).reshape(-1)
    if x.shape != low.shape:
        raise ValueError(f"action shape {np.shape(action)} does not match the space's {low.shape}")
    if not np.isfinite(x).all():
        raise ValueError(f"action {action!r} is not finite")
    x = np.clip(x, low, high)
    before = x.copy()
    i = spec.accel_index
    if i is not None:
        xi = float(x[i])
        u = xi / high[i] if xi > 0 and high[i] > 0 else (xi / -low[i] if xi < 0 and low[i] < 0 else 0.0)
        a = env.clip(accel_of(u, spec))
        u2 = action_of(a, spec)
        x[i] = u2 * high[i] if u2 > 0 else (-u2 * low[i] if u2 < 0 else 0.0)
    j = spec.steer_index
    if j is not None and env.risk_side and env.steer_limit < 1.0:
        if env.risk_side > 0:
            x[j] = min(x[j], env.steer_limit * max(high[j], 0.0))
        else:
            x[j] = max(x[j], env.steer_limit * min(low[j], 0.0))
    side = spec.lane_request(x)
    if side and not env.lane_change_allowed(side):
        x[spec.lane_index] = 0.0  # the refused lane change: stay in the lane
    out = np.clip(x, low, high).astype(spec.dtype)
    changed = not np.allclose(out.astype(float), before, rtol=0.0, atol=1e-6)
    return out, changed


def _allowed(name: str, env: Envelope, spec: ActionSpec, tolerance: float) -> tuple[bool, float]:
    acc = float((spec.accelerations or {}).get(name, 0.0))
    side = spec.lane_change_side.get(name)
    lane_ok = side is None or env.lane_change_allowed(side)
    inside = env.a_low - tolerance <= acc <= env.a_high + tolerance
    return lane_ok and inside, acc


def apply_discrete(action: int, env: Envelope, spec: ActionSpec, tolerance: float = 1.0) -> tuple[int, bool]:
    """Choose the meta-action to carry out; returns (index, changed from the policy's).

    Raises:
        ValueError: If ``action`` is not one of the env's actions.
    """
    policy = spec.effective(int(action))
    names = spec.names or {}
    ok, a_pol = _allowed(names[policy], env, spec, tolerance)
    if ok:
        return policy, False  # an unavailable action taken as IDLE is the env's doing, not ours
    pol_side = spec.lane_change_side.get(names[policy])
    target = env.clip(a_pol)
    candidates = sorted(spec.available) if spec.available is not None else sorted(names)
    best, best_key = None, None
    for i in candidates:
        allowed, acc = _allowed(names[i], env, spec, tolerance)
        side = spec.lane_change_side.get(names[i])
        if side is not None and not env.lane_change_allowed(side):
            continue
        outside = max(env.a_low - tolerance - acc, acc - env.a_high - tolerance, 0.0)
        key = (not allowed, outside, abs(acc - target), side != pol_side, side is not None, i)
        if best_key is None or key < best_key:
            best, best_key = i, key
    if best is None:  # nothing permitted at all: the policy's action, lane change taken as IDLE
        idle = spec.index_of("IDLE")
        best = idle if idle is not None else policy
    return int(best), int(best) != policy


def action_accel(action: Any, spec: ActionSpec) -> float:
    """The longitudinal acceleration [m/s^2] an action asks for (0 where it declares none).

    Continuous: the acceleration component through :func:`accel_of`; discrete: the
    meta-action's declared acceleration.
    """
    if spec.kind == ActionKind.CONTINUOUS:
        i = spec.accel_index
        if i is None or spec.low is None or spec.high is None:
            return 0.0
        x = float(np.asarray(action, dtype=float).reshape(-1)[i])
        lo, hi = float(spec.low[i]), float(spec.high[i])
        u = x / hi if x > 0 and hi > 0 else (x / -lo if x < 0 and lo < 0 else 0.0)
        return accel_of(u, spec)
    names = spec.names or {}
    name = names.get(int(np.asarray(action).reshape(-1)[0]), "")
    return float((spec.accelerations or {}).get(name, 0.0))


def decision_intervention(
    policy: Any, applied: Any, env: Envelope, spec: ActionSpec, lane_refused: bool
) -> InterventionKind:
    """What changing the policy's action into ``applied`` under ``env`` was: safety or comfort.

    A lower acceleration was set by the rule behind ``a_high``, a higher one by the rule
    behind ``a_low``, a refused lane change by the lane rule (:meth:`Envelope.cause`); any other
    change (a steering bound) shapes comfort.
    """
    a0, a1 = action_accel(policy, spec), action_accel(applied, spec)
    kind = env.cause(a1 < a0 - 1e-6, a1 > a0 + 1e-6, lane_refused)
    if kind is InterventionKind.NONE and not np.allclose(
        np.asarray(policy, dtype=float), np.asarray(applied, dtype=float), rtol=0.0, atol=1e-6
    ):
        return InterventionKind.COMFORT
    return kind


def is_finite_action(action: Any) -> bool:
    """Whether every entry of ``action`` is a finite number."""
    try:
        return bool(np.isfinite(np.asarray(action, dtype=float)).all())
    except (TypeError, ValueError):
        return False


__all__ = [
    "accel_of",
    "action_accel",
    "action_of",
    "apply_continuous",
    "apply_discrete",
    "decision_intervention",
    "is_finite_action",
]
