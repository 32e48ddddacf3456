"""Boxes on the testbed's road: the ego's size, oriented-box overlap and distance.

A box is ``(x, y, heading, length, width)``: centre [m], heading [rad], size [m].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

EGO_LENGTH, EGO_WIDTH = 5.0, 2.0  # [m]


def half_extents(length: float, width: float, heading: float) -> tuple[float, float]:
    """Half size [m] along x and y of the axis-aligned hull of a box with this heading."""
    c, s = abs(math.cos(heading)), abs(math.sin(heading))
    return 0.5 * (length * c + width * s), 0.5 * (length * s + width * c)


def boxes_overlap(a: Sequence[float], b: Sequence[float]) -> bool:
    """Whether two oriented boxes ``(x, y, heading, length, width)`` overlap (separating axes)."""
    ax, ay, ah, al, aw = a
    bx, by, bh, bl, bw = b
    d = np.array([bx - ax, by - ay])
    if d @ d > 0.25 * (math.hypot(al, aw) + math.hypot(bl, bw)) ** 2:
        return False
    for h in (ah, ah + math.pi / 2, bh, bh + math.pi / 2):
        axis = np.array([math.cos(h), math.sin(h)])
        ra = 0.5 * (al * abs(math.cos(h - ah)) + aw * abs(math.sin(h - ah)))
        rb = 0.5 * (bl * abs(math.cos(h - bh)) + bw * abs(math.sin(h - bh)))
        if abs(float(d @ axis)) > ra + rb:
            return False
    return True


def box_distance(a: Sequence[float], b: Sequence[float]) -> float:
    """Distance [m] between the axis-aligned hulls of two boxes (exact for headings k*pi/2)."""
    ax, ay, ah, al, aw = a
    bx, by, bh, bl, bw = b
    ahx, ahy = half_extents(al, aw, ah)
    bhx, bhy = half_extents(bl, bw, bh)
    dx = max(abs(bx - ax) - ahx - bhx, 0.0)
    dy = max(abs(by - ay) - ahy - bhy, 0.0)
    return math.hypot(dx, dy)


def corners(box: Sequence[float]) -> np.ndarray:
    """The four corners [m] of a box ``(x, y, heading, length, width)``, in order around it (4 x 2)."""
    x, y, h, length, width = box
    c, s = math.cos(h), math.sin(h)
    local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float) * [0.5 * length, 0.5 * width]
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def _points_to_edges(p: np.ndarray, q: np.ndarray) -> float:
    """Smallest distance [m] from the points ``p`` (n x 2) to the closed polygon ``q``'s edges."""
    a, b = q, np.roll(q, -1, axis=0)
    ab = b - a  # (m, 2)
    ap = p[:, None, :] - a[None, :, :]  # (n, m, 2)
    t = np.clip((ap * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    d = ap - t[..., None] * ab
    return float(np.sqrt((d * d).sum(-1).min()))


def box_gap(a: Sequence[float], b: Sequence[float]) -> float:
    """Exact distance [m] between two oriented boxes ``(x, y, heading, length, width)``; 0 if they overlap.

    Two convex polygons that do not overlap are nearest at a corner of one and an edge of the
    other, so the gap is the smallest corner-to-edge distance both ways.
    """
    if boxes_overlap(a, b):
        return 0.0
    ca, cb = corners(a), corners(b)
    return min(_points_to_edges(ca, cb), _points_to_edges(cb, ca))
