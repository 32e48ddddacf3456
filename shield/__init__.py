"""cri-shield: the Context-aware Risk Index (CRI) as a numpy core and gymnasium wrappers.

The numeric core (params, scene, risk, assess) imports numpy only.
"""

from .assess import Assessment, assess, assess_batch
from .params import CRIParams
from .scene import Ego, Objects, Road, Scene, SceneBatch, SceneError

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
