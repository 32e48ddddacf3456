"""The paper's Context-aware Risk Index: parameters, scene, formulas, assessment (numpy only).

``risk`` holds one vectorised function per formula, ``assess`` turns a :class:`Scene` into an
:class:`Assessment` (per-object factors, sector risks, CRI_final, dominant direction), ``fast``
is the optional compiled kernel of the same assessment, ``io`` the JSON contract.
"""

from shield.cri.assess import Assessment, assess, assess_batch
from shield.cri.params import CRIParams
from shield.cri.scene import Ego, Objects, Road, Scene, SceneBatch, SceneError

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
