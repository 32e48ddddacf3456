"""Object permanence: the shield keeps objects that left the scene for a short horizon.

A missed detection, a perception range edge or an occlusion can make an object vanish for a
frame or two; a safety layer must not take that as a clear road. :class:`TrackMemory` follows
objects by their ``ids`` from one control tick to the next and, while an object is missing for
at most ``horizon`` seconds, puts it back into the scene predicted at constant velocity from its
last sighting:

    x(t) = x(t_seen) + vx * (t - t_seen),   y(t) = y(t_seen) + vy * (t - t_seen)

It also estimates each tracked object's acceleration along its own velocity and its yaw rate
from its speed and heading ``window`` seconds earlier (plain finite differences over the
window; the heading difference wrapped to (-pi, pi]):

    a = (|v|(t) - |v|(t - window)) / window                [m/s^2]
    omega = wrap(heading(t) - heading(t - window)) / window  [rad/s]
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from shield.cri.scene import Objects, Scene
from shield.filter.params import TrackParams


class _Track:
    __slots__ = ("state", "seen", "speeds")

    def __init__(self, state: np.ndarray, t: float) -> None:
        self.state = state  # x, y, heading, vx, vy, length, width
        self.seen = t
        self.speeds: deque[tuple[float, float, float]] = deque()  # (t, speed, heading)


class TrackMemory:
    """Follows objects by id across ticks; see the module docstring.

    Args:
        params: Permanence settings.
    """

    def __init__(self, params: TrackParams | None = None) -> None:
        self.params = params or TrackParams()
        self._tracks: dict = {}
        self._ticks = 0
        self.time: float | None = None
        self.accel: dict = {}
        self.yaw_rate: dict = {}

    def reset(self) -> None:
        """Forget every track (a new episode)."""
        self._tracks.clear()
        self.accel = {}
        self.yaw_rate = {}
        self._ticks = 0
        self.time = None

    def _clock(self, scene: Scene) -> float:
        self._ticks += 1
        if scene.time is not None:
            return float(scene.time)
        return self._ticks * self.params.fallback_dt

    def update(self, scene: Scene) -> Scene:
        """Fold in one scene; return it with the remembered objects added (predicted)."""
        p = self.params
        t = self._clock(scene)
        self.time = t
        o = scene.objects
        state = o.state  # (7, N)
        seen = set()
        accel, yaw = {}, {}
        for i, oid in enumerate(o.ids):
            seen.add(oid)
            col = state[:, i].copy()
            tr = self._tracks.get(oid)
            if tr is None:
                tr = self._tracks[oid] = _Track(col, t)
            tr.state, tr.seen = col, t
            speed = math.hypot(col[3], col[4])
            tr.speeds.append((t, speed, float(col[2])))
            while len(tr.speeds) > 1 and t - tr.speeds[1][0] >= p.window:
                tr.speeds.popleft()
            t0, v0, h0 = tr.speeds[0]
            filled = t - t0 >= p.window * 0.999
            accel[oid] = (speed - v0) / (t - t0) if filled else 0.0
            yaw[oid] = math.remainder(float(col[2]) - h0, 2.0 * math.pi) / (t - t0) if filled else 0.0
        kept, kept_ids = [], []
        for oid in list(self._tracks):
            if oid in seen:
                continue
            tr = self._tracks[oid]
            age = t - tr.seen
            if age > p.horizon or age < 0:
                del self._tracks[oid]
                continue
            s = tr.state.copy()
            s[0] += s[3] * age
            s[1] += s[4] * age
            kept.append(s)
            kept_ids.append(oid)
            accel[oid] = 0.0
            yaw[oid] = 0.0
        self.accel, self.yaw_rate = accel, yaw
        if not kept:
            return scene
        extra = np.stack(kept, axis=1)
        full = np.concatenate([state, extra], axis=1)
        x, y, heading, vx, vy, length, width = full
        objects = Objects(x, y, heading, vx, vy, length, width, ids=tuple(o.ids) + tuple(kept_ids))
        return scene.replace_objects(objects)
