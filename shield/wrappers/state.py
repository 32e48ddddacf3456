"""The shared per-tick pipeline of one env: scene provider -> track memory -> assessment.

Every CRI wrapper of a stack reads the same :class:`CRIState`, so a tick's scene is read and
assessed once whatever reads it (observation, reward, cost, shield). The state's owner (the
innermost CRI wrapper) invalidates it after every env step and reset. A shield in the stack
registers itself once, at construction (:meth:`CRIState.attach_shield`): its
:class:`~shield.filter.tracks.TrackMemory`, so that every reader sees the objects the shield
remembers (object permanence), not only the ones perceived this tick, and its adapter's
``frame_key``, from which the state itself tells a new simulation frame (a new tick) below the
env step. How a tick runs frame by frame is explained once, in :mod:`shield.wrappers.shield`.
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
        self._yaw_rate: np.ndarray | None = None
        self._velocity_std: np.ndarray | None = None
        self._frame_key: Callable[[Any], Any] | None = None
        self._key: Any = None

    def attach_shield(self, tracker: TrackMemory, frame_key: Callable[[Any], Any]) -> None:
        """Register the stack's shield: its track memory and its adapter's tick key.

        Args:
            tracker: Object permanence for every reader of this state.
            frame_key: ``ActionAdapter.frame_key``: env -> the key of the current control tick
                below the env step (a simulation frame), or None; a new key is a new tick.

        Raises:
            ValueError: If another shield registered already (one shield per stack).
        """
        if self.tracker is not None and tracker is not self.tracker:
            raise ValueError("this env's CRI state has a track memory already (one shield per stack)")
        self.tracker = tracker
        self._frame_key = frame_key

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
        self._yaw_rate = None
        self._velocity_std = None
        self._key = None

    def get(self, env: Any) -> tuple[Scene, Assessment]:
        """The scene and assessment of the env's current tick (computed at most once a tick).

        With a shield's ``frame_key`` (:meth:`attach_shield`) a new key is a new tick.
        """
        if self._frame_key is not None:
            key = self._frame_key(env)
            if key != self._key:
                self.invalidate()
                self._key = key
        scene, a = self._scene, self._assessment
        if scene is None or a is None:
            scene = self.provider(env)
            if self.tracker is not None:
                scene = self.tracker.update(scene)
                est = self.tracker.estimates
                self._accel, self._yaw_rate, self._velocity_std = est.accel, est.yaw_rate, est.velocity_std
            a = assess(scene, self.params)
            self._scene, self._assessment = scene, a
        return scene, a

    def object_accel(self) -> np.ndarray | None:
        """Observed accelerations of the current tick's objects [m/s^2], or None (no tracker)."""
        return self._accel

    def object_yaw_rate(self) -> np.ndarray | None:
        """Observed yaw rates of the current tick's objects [rad/s], or None (no tracker)."""
        return self._yaw_rate

    def object_velocity_std(self) -> np.ndarray | None:
        """Velocity uncertainties of the current tick's objects [m/s], or None (no tracker)."""
        return self._velocity_std

    @property
    def time(self) -> float | None:
        """Time of the current tick's scene [s] (the tracker's clock when the scene has none)."""
        if self._scene is not None and self._scene.time is not None:
            return float(self._scene.time)
        return None if self.tracker is None else self.tracker.time
