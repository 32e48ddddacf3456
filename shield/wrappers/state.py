"""The shared per-tick pipeline of one env: scene provider -> track memory -> assessment.

Every CRI wrapper of a stack reads the same :class:`CRIState`, so a tick's scene is read and
assessed once whatever reads it (observation, reward, cost, shield). The state's owner (the
innermost CRI wrapper) invalidates it after every env step and reset; a per-frame controller
(the highway-env adapter) invalidates it in every new simulation frame. When a shield is in the
stack it installs a :class:`~shield.filter.tracks.TrackMemory`, and every reader then sees the
objects the shield remembers (object permanence), not only the ones perceived this tick.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from shield.cri.assess import Assessment, assess
from shield.cri.params import CRIParams
from shield.cri.scene import Scene
from shield.filter.contracts import SceneProvider
from shield.filter.tracks import TrackMemory


class CRIState:
    """One scene and assessment per tick, shared by the CRI wrappers of one env.

    Args:
        provider: Callable env -> Scene.
        params: CRI parameters.
    """

    def __init__(self, provider: SceneProvider, params: CRIParams) -> None:
        self.provider = provider
        self.params = params
        self.tracker: TrackMemory | None = None
        self._assessment: Assessment | None = None
        self._scene: Scene | None = None
        self._accel: np.ndarray | None = None
        self.clock: Callable[[Any], Any] | None = None
        self._key: Any = None

    def set_tracker(self, tracker: TrackMemory | None) -> None:
        """Use ``tracker`` for object permanence (one per state; a shield installs it)."""
        if self.tracker is not None and tracker is not None and tracker is not self.tracker:
            raise ValueError("this env's CRI state has a track memory already (one shield per stack)")
        self.tracker = tracker

    def reset(self) -> None:
        """A new episode: forget the track memory and the current tick."""
        if self.tracker is not None:
            self.tracker.reset()
        self.invalidate()

    def invalidate(self) -> None:
        """The env moved: the next request reads and assesses anew."""
        self._assessment = None
        self._scene = None
        self._accel = None
        self._key = None

    def get(self, env: Any) -> tuple[Scene, Assessment]:
        """The scene and assessment of the env's current tick (computed at most once a tick).

        With a ``clock`` (a callable env -> tick key, set by a per-frame controller such as the
        highway-env adapter: the simulation frame counter) a new key is a new tick.
        """
        if self.clock is not None:
            key = self.clock(env)
            if key != self._key:
                self.invalidate()
                self._key = key
        if self._assessment is None:
            scene = self.provider(env)
            if self.tracker is not None:
                scene = self.tracker.update(scene)
                acc = self.tracker.accel
                self._accel = np.array([acc.get(i, 0.0) for i in scene.objects.ids], dtype=float)
            self._scene = scene
            self._assessment = assess(scene, self.params)
        return self._scene, self._assessment

    def object_accel(self) -> np.ndarray | None:
        """Observed accelerations of the current tick's objects [m/s^2], or None (no tracker)."""
        return self._accel

    @property
    def time(self) -> float | None:
        """Time of the current tick's scene [s] (the tracker's clock when the scene has none)."""
        if self._scene is not None and self._scene.time is not None:
            return float(self._scene.time)
        return None if self.tracker is None else self.tracker.time
