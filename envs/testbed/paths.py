"""Curved paths on the testbed: a polyline with arc length, and the pieces roads are built of.

A :class:`Path` is a polyline of points ``(x, y)`` [m] in the testbed's frame (x along the road,
y to the ego's right; headings in the atan2 sense of that frame, see :mod:`envs.testbed.env`).
A road user on a path is at arc length ``s`` [m]: :meth:`Path.pose` gives its centre and
heading (positions linear between the points, the heading interpolated between the points'
tangents, so it turns smoothly). Beyond either end the path goes on straight.

Pieces: :func:`straight`, :func:`arc` (a circle's arc, travelled clockwise or anticlockwise)
and :func:`connector` (a cubic Bezier curve between two poses, a circular arc's close
approximation for a symmetric turn). Lanes' centrelines (:mod:`envs.testbed.roads`) and the
paths road users follow are the same polylines, so a road user drives exactly on its lanes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

#: Sampling step of curved pieces [m].
STEP = 0.5


@dataclass(frozen=True)
class Path:
    """A polyline path with arc length (see the module docstring).

    Attributes:
        points: Shape (M, 2), M >= 2, consecutive points distinct [m].
        s: Arc length of each point [m], from 0 (computed).
        tangents: Unwrapped heading [rad] of the path at each point (computed).
    """

    points: np.ndarray
    s: np.ndarray = field(init=False, repr=False, compare=False)
    tangents: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2 or not np.isfinite(p).all():
            raise ValueError(f"Path.points must be finite with shape (M >= 2, 2), got shape {p.shape}")
        d = np.diff(p, axis=0)
        seg = np.hypot(d[:, 0], d[:, 1])
        if (seg <= 1e-9).any():
            raise ValueError(f"Path.points has a repeated point at index {int(np.argmax(seg <= 1e-9)) + 1}")
        h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        tang = np.concatenate([[h[0]], 0.5 * (h[:-1] + h[1:]), [h[-1]]])
        for name, arr in (("points", p), ("s", np.concatenate([[0.0], np.cumsum(seg)])), ("tangents", tang)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def length(self) -> float:
        """Arc length of the whole path [m]."""
        return float(self.s[-1])

    def pose(self, s: float) -> tuple[float, float, float]:
        """Centre x, y [m] and heading [rad] at arc length ``s`` [m] (straight on beyond the ends)."""
        if s <= 0.0 or s >= self.length:
            i, h = (0, self.tangents[0]) if s <= 0.0 else (-1, self.tangents[-1])
            base = s if s <= 0.0 else s - self.length
            x, y = self.points[i]
            return float(x + base * math.cos(h)), float(y + base * math.sin(h)), float(h)
        k = int(np.searchsorted(self.s, s, side="right")) - 1
        f = (s - self.s[k]) / (self.s[k + 1] - self.s[k])
        x, y = self.points[k] + f * (self.points[k + 1] - self.points[k])
        h = self.tangents[k] + f * (self.tangents[k + 1] - self.tangents[k])
        return float(x), float(y), float(h)

    def end_pose(self) -> tuple[float, float, float]:
        """Last point and the heading there."""
        x, y = self.points[-1]
        return float(x), float(y), float(self.tangents[-1])

    def s_where(self, y: float) -> float:
        """Smallest arc length [m] at which the path crosses the line of constant ``y`` [m].

        Raises:
            ValueError: If the path never reaches that ``y``.
        """
        ys = self.points[:, 1] - y
        hit = np.flatnonzero(ys[:-1] * ys[1:] <= 0.0)
        if hit.size == 0:
            raise ValueError(f"Path.s_where: the path never reaches y = {y!r}")
        k = int(hit[0])
        f = 0.0 if ys[k] == ys[k + 1] else ys[k] / (ys[k] - ys[k + 1])
        return float(self.s[k] + f * (self.s[k + 1] - self.s[k]))


def join(paths: Sequence[Path]) -> Path:
    """The paths one after another (a point shared by consecutive paths is kept once)."""
    if not paths:
        raise ValueError("join: no paths given")
    pts = [paths[0].points]
    for p in paths[1:]:
        gap = float(np.hypot(*(p.points[0] - pts[-1][-1])))
        if gap > 1e-6:
            raise ValueError(f"join: consecutive paths are {gap:.3f} m apart")
        pts.append(p.points[1:])
    return Path(np.concatenate(pts))


def straight(x0: float, y0: float, x1: float, y1: float) -> Path:
    """The segment from ``(x0, y0)`` to ``(x1, y1)`` [m]."""
    return Path(np.array([[x0, y0], [x1, y1]], dtype=float))


def arc(cx: float, cy: float, radius: float, theta0: float, theta1: float) -> Path:
    """The circle around ``(cx, cy)`` of ``radius`` [m] from angle ``theta0`` to ``theta1`` [rad].

    The point at angle ``t`` is ``(cx + r cos t, cy + r sin t)``; the path runs from ``theta0``
    to ``theta1`` in whichever sense their difference has.
    """
    if not radius > 0:
        raise ValueError(f"arc: radius must be > 0, got {radius!r}")
    n = max(2, math.ceil(abs(theta1 - theta0) * radius / STEP) + 1)
    t = np.linspace(theta0, theta1, n)
    return Path(np.column_stack([cx + radius * np.cos(t), cy + radius * np.sin(t)]))


def connector(start: Sequence[float], end: Sequence[float]) -> Path:
    """A cubic Bezier curve from pose ``start`` to pose ``end``, each ``(x, y, heading)``.

    The handles lie along the headings, ``4/3 tan(turn / 4)`` times the radius of the circle
    through both ends: a symmetric turn is then a circular arc to within 0.03 %.
    """
    p0, p3 = np.array(start[:2], dtype=float), np.array(end[:2], dtype=float)
    h0, h1 = float(start[2]), float(end[2])
    chord = float(np.hypot(*(p3 - p0)))
    if chord <= 1e-9:
        raise ValueError(f"connector: start and end coincide at {tuple(p0)}")
    turn = abs(math.remainder(h1 - h0, 2 * math.pi))
    handle = chord / 3 if turn < 1e-6 else 4 / 3 * math.tan(turn / 4) * chord / (2 * math.sin(turn / 2))
    p1 = p0 + handle * np.array([math.cos(h0), math.sin(h0)])
    p2 = p3 - handle * np.array([math.cos(h1), math.sin(h1)])
    n = max(2, math.ceil(chord * (1 + turn) / STEP) + 1)
    u = np.linspace(0.0, 1.0, n)[:, None]
    pts = (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * p1 + 3 * (1 - u) * u**2 * p2 + u**3 * p3
    return Path(pts)
