"""The JSON contract: scenes in, results out (used by ``cri-shield risk``).

A scene is ``{"ego": {...}, "road": {...}, "objects": [...], "params": {...}}`` (see
:mod:`shield.scene`); ``params`` optionally overrides :class:`~shield.params.CRIParams` fields by
name. A result is ``{"cri", "r_vector", "r_max", "sectors", "dominant_sector", "dominant_angle",
"f_speed", "objects": [...]}``; ``dominant_angle`` is null when no sector has risk.
"""

from __future__ import annotations

import json
import math
from typing import Any

from .assess import Assessment, assess
from .params import CRIParams
from .scene import Scene, SceneError


def _reject_constant(name: str) -> float:
    raise SceneError("json", f"non-finite number {name} is not allowed")


def parse_scene_json(text: str, base: CRIParams | None = None) -> tuple[Scene, CRIParams]:
    """Parse one JSON scene; returns the scene and its parameters (``base`` with overrides).

    Raises:
        SceneError: On malformed JSON, a missing field, a non-finite number or a value out of
            range, naming the field.
    """
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise SceneError("json", f"invalid JSON ({exc.msg} at column {exc.colno})") from None
    scene = Scene.from_dict(data)
    overrides = data.get("params") or {}
    if not isinstance(overrides, dict):
        raise SceneError("params", f"must be an object, got {overrides!r}")
    params = base or CRIParams()
    if overrides:
        try:
            params = CRIParams.from_dict({**params.to_dict(), **overrides})
        except (TypeError, ValueError) as exc:
            raise SceneError("params", str(exc)) from None
    return scene, params


def _num(v: float) -> float:
    v = float(v)
    if not math.isfinite(v):  # cannot happen for validated scenes; never emit NaN or Infinity
        raise SceneError("result", f"non-finite value {v!r}")
    return v


def result_dict(scene: Scene, a: Assessment) -> dict[str, Any]:
    """The JSON result of one assessment of ``scene``."""
    objs = scene.objects
    return {
        "cri": _num(a.cri),
        "r_vector": _num(a.r_vector),
        "r_max": _num(a.r_max),
        "sectors": [_num(v) for v in a.sectors],
        "dominant_sector": int(a.dominant_sector),
        "dominant_angle": _num(a.dominant_angle) if a.dominant_sector >= 0 else None,
        "f_speed": _num(a.f_speed),
        "objects": [
            {
                "id": objs.ids[i],
                "f_orientation": _num(a.f_orientation[i]),
                "f_lon": _num(a.f_lon[i]),
                "f_lat": _num(a.f_lat[i]),
                "cri": _num(a.cri_objects[i]),
                "sector": int(a.sector[i]),
                "in_envelope": bool(a.in_envelope[i]),
                "d_rss": _num(a.d_rss[i]),
            }
            for i in range(len(objs))
        ],
    }


def assess_json_line(text: str, base: CRIParams | None = None) -> str:
    """Assess one JSON scene and return its JSON result (one line)."""
    scene, params = parse_scene_json(text, base)
    return json.dumps(result_dict(scene, assess(scene, params)), allow_nan=False)
