"""A top-down view of a running SUMO simulation as an RGB array (plain numpy, no display).

North is up and the ego is at the centre: every lane of the network (SUMO's lane shapes and
widths, the lanes inside junctions included) is painted grey, with a light line where two lanes
meet and at the road's edges; every vehicle is a box of its length and width along its heading
(the ego red, the impatient drivers orange, the others blue); a vehicle SUMO reports colliding
is outlined in yellow.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from envs.sumo.env import heading_of

#: Colours (RGB).
GRASS = (96, 140, 80)
MARKING = (225, 225, 225)
ROAD = (100, 100, 100)
COLOURS = {"ego": (220, 30, 30), "impatient": (245, 150, 20)}
OTHER = (40, 90, 220)
COLLIDED = (255, 235, 0)
#: The visible marking between lanes and at the edges [m].
MARKING_M = 0.25


class TopDown:
    """Draws frames of ``size`` pixels (width, height) at ``scale`` pixels a metre.

    Args:
        size: The frame's (width, height) [px].
        scale: Pixels a metre.
    """

    def __init__(self, size: tuple[int, int] = (600, 300), scale: float = 4.0) -> None:
        self.width, self.height = int(size[0]), int(size[1])
        self.scale = float(scale)

    def blank(self) -> np.ndarray:
        """A frame of grass only (before the simulation runs)."""
        return np.full((self.height, self.width, 3), GRASS, np.uint8)

    def _to_px(self, pts: np.ndarray, centre: tuple[float, float]) -> np.ndarray:
        """World points [m] (x east, y north) -> pixel coordinates (column, row), north up."""
        col = (pts[:, 0] - centre[0]) * self.scale + self.width / 2
        row = (centre[1] - pts[:, 1]) * self.scale + self.height / 2
        return np.stack([col, row], axis=1)

    def _capsule(self, img: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float, colour: Any) -> None:
        """Paint every pixel within ``radius`` px of the segment a-b (pixel coordinates)."""
        lo = np.floor(np.minimum(a, b) - radius).astype(int)
        hi = np.ceil(np.maximum(a, b) + radius).astype(int)
        c0, r0 = max(lo[0], 0), max(lo[1], 0)
        c1, r1 = min(hi[0], self.width - 1), min(hi[1], self.height - 1)
        if c0 > c1 or r0 > r1:
            return
        cols, rows = np.meshgrid(np.arange(c0, c1 + 1) + 0.5, np.arange(r0, r1 + 1) + 0.5)
        d = b - a
        t = ((cols - a[0]) * d[0] + (rows - a[1]) * d[1]) / max(float(d @ d), 1e-9)
        t = np.clip(t, 0.0, 1.0)
        dist2 = (cols - a[0] - t * d[0]) ** 2 + (rows - a[1] - t * d[1]) ** 2
        img[r0 : r1 + 1, c0 : c1 + 1][dist2 <= radius * radius] = colour

    def _box(self, img: np.ndarray, corners: np.ndarray, colour: Any, outline: Any = None) -> None:
        """Paint the convex quadrilateral ``corners`` (pixel coordinates, in order, either sense)."""
        lo = np.floor(corners.min(axis=0)).astype(int)
        hi = np.ceil(corners.max(axis=0)).astype(int)
        c0, r0 = max(lo[0], 0), max(lo[1], 0)
        c1, r1 = min(hi[0], self.width - 1), min(hi[1], self.height - 1)
        if c0 > c1 or r0 > r1:
            return
        cols, rows = np.meshgrid(np.arange(c0, c1 + 1) + 0.5, np.arange(r0, r1 + 1) + 0.5)
        sides = []
        for k in range(4):
            p, q = corners[k], corners[(k + 1) % 4]
            cross = (q[0] - p[0]) * (rows - p[1]) - (q[1] - p[1]) * (cols - p[0])
            sides.append(cross / max(math.hypot(*(q - p)), 1e-9))  # signed distance to the edge [px]
        s = np.stack(sides)
        inside = (s >= 0).all(axis=0) | (s <= 0).all(axis=0)
        img[r0 : r1 + 1, c0 : c1 + 1][inside] = colour
        if outline is not None:
            img[r0 : r1 + 1, c0 : c1 + 1][inside & (np.abs(s).min(axis=0) < 1.5)] = outline

    def _roads(self, img: np.ndarray, lanes: Any, centre: tuple[float, float]) -> None:
        """Every lane near the view: first its full width in the marking colour, then grey."""
        half_view = 0.5 * math.hypot(self.width, self.height) / self.scale
        near = []
        for lane in lanes:
            c = lane.centre
            gap = np.hypot(c[:, 0] - centre[0], c[:, 1] - centre[1]).min()
            if gap <= half_view + float(np.hypot(*np.ptp(c, axis=0))):
                near.append((self._to_px(c, centre), lane.width * self.scale / 2))
        for colour, shrink in ((MARKING, 0.0), (ROAD, MARKING_M * self.scale)):
            for px, radius in near:
                for a, b in zip(px[:-1], px[1:]):
                    self._capsule(img, a, b, radius - shrink, colour)

    def frame(self, sim: Any, lanes: Any, ego: str) -> np.ndarray:
        """The view around ``ego`` of the running simulation ``sim`` (libsumo).

        Args:
            sim: The libsumo module, a simulation running.
            lanes: The network's lanes (``LaneMap.lanes.values()``: centre, width).
            ego: The vehicle at the centre (if it has left, the view centres on the origin).
        """
        veh = sim.vehicle
        ids = list(veh.getIDList())
        x, y = veh.getPosition(ego) if ego in ids else (0.0, 0.0)
        centre = (float(x), float(y))
        img = self.blank()
        self._roads(img, lanes, centre)
        collided = set(sim.simulation.getCollidingVehiclesIDList())
        for vid in ids:
            fx, fy = veh.getPosition(vid)
            h = heading_of(veh.getAngle(vid))
            length, width = float(veh.getLength(vid)), float(veh.getWidth(vid))
            u = np.array([math.cos(h), math.sin(h)])
            n = np.array([-u[1], u[0]])
            front = np.array([fx, fy])
            corners = np.array(
                [front + n * width / 2, front - length * u + n * width / 2,
                 front - length * u - n * width / 2, front - n * width / 2]
            )  # fmt: skip
            vtype = "ego" if vid == ego else str(veh.getTypeID(vid))
            outline = COLLIDED if vid in collided else None
            self._box(img, self._to_px(corners, centre), COLOURS.get(vtype, OTHER), outline)
        return img
