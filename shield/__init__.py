"""cri-shield: the Context-aware Risk Index (CRI) and a control-rate safety shield for gymnasium.

Three layers, each importing only the ones above it:

* :mod:`shield.cri`: the paper's index (numpy only).
* :mod:`shield.filter`: the safety filter, risk -> action envelope (no gymnasium).
* :mod:`shield.wrappers`: the gymnasium wrappers ``CRIShield``, ``CRIObservation``,
  ``CRIReward``, ``CRIInfo``.

The index's public names are re-exported here; the wrappers are one import away
(``from shield.wrappers import CRIShield``), so ``import shield`` needs no gymnasium.
"""

from shield.cri import (
    Assessment,
    CRIParams,
    Ego,
    Objects,
    Road,
    Scene,
    SceneBatch,
    SceneError,
    assess,
    assess_batch,
)

__all__ = [
    "Assessment",
    "CRIParams",
    "Ego",
    "Objects",
    "Road",
    "Scene",
    "SceneBatch",
    "SceneError",
    "assess",
    "assess_batch",
]
__version__ = "0.1.0"
