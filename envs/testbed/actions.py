"""The testbed's action sets: what each action means, and whether an action lies in its space.

* ``"continuous"``: ``Box(-1, 1, (1,), float32)``, a normalised acceleration ``u``:
  ``u * accel_limits[1]`` for ``u >= 0`` and ``u * -accel_limits[0]`` for ``u < 0``
  (``accel_limits = (-9, 3)`` [m/s^2]: -9 at -1, +3 at +1), held for one control period.
* ``"discrete"``: ``Discrete(3)``, ``{0: IDLE, 1: FASTER, 2: SLOWER}``, each a constant
  acceleration for one control period: by default what ``envs.generic.DEFAULT_ACCELERATIONS``
  declares (``{IDLE: 0, FASTER: +2, SLOWER: -4}`` [m/s^2]), the same numbers the adapter
  assumes, so the testbed drives exactly what the shield is told.
* ``"discrete5"``: ``Discrete(5)`` in highway-env's order ``{0: LANE_LEFT, 1: IDLE, 2: FASTER,
  3: SLOWER, 4: LANE_RIGHT}``; lane changes have acceleration 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from shield.cri.enums import StrEnum


class ActionSet(StrEnum):
    """The action spaces the testbed offers."""

    CONTINUOUS = "continuous"
    DISCRETE = "discrete"
    DISCRETE5 = "discrete5"


DISCRETE_NAMES: dict[ActionSet, dict[int, str]] = {
    ActionSet.DISCRETE: {0: "IDLE", 1: "FASTER", 2: "SLOWER"},
    ActionSet.DISCRETE5: {0: "LANE_LEFT", 1: "IDLE", 2: "FASTER", 3: "SLOWER", 4: "LANE_RIGHT"},
}
#: Lateral direction of the lane changes: LANE_RIGHT moves toward +y (the positive lateral side).
LANE_CHANGE_SIDE = {"LANE_LEFT": -1, "LANE_RIGHT": +1}


def action_in_space(space: spaces.Space, action: Any) -> bool:
    """Whether ``action`` lies in ``space`` with the space's dtype (Box: an ndarray of its dtype)."""
    if isinstance(space, spaces.Box):
        return isinstance(action, np.ndarray) and action.dtype == space.dtype and space.contains(action)
    if isinstance(action, bool) or not isinstance(action, int | np.integer):
        return False
    return space.contains(action)
