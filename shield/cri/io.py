"""The JSON contract: scenes in, results out (used by ``cri-shield risk``).

A scene is ``{"ego": {...}, "road": {...}, "objects": [...], "params": {...}}`` (see
:mod:`shield.cri.scene`); ``params`` optionally overrides :class:`~shield.cri.params.CRIParams` fields by
name; an optional top-level ``name`` and ``id`` (a string or an integer) label the scene. A result
is ``{"name", "id" (each only if the scene has it), "cri", "r_vector", "r_max", "sectors",
"dominant_sector", "dominant_angle", "f_speed", "objects": [...]}``; ``dominant_angle`` is null
when no sector has risk. A non-finite number (``NaN``, ``Infinity``, or one too large for a
float) anywhere in a scene is an error naming its field, e.g. ``ego.speed``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from shield.cri.assess import Assessment, assess
from shield.cri.params import CRIParams
from shield.cri.scene import Scene, SceneError

LABELS = ("name", "id")


def _non_finite(data: Any, path: str = "") -> tuple[str, float] | None:
    """The first non-finite number in parsed JSON, as (field path, value), or None."""
    if isinstance(data, float) and not math.isfinite(data):
        return path or "json", data
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        sub = f"{path}[{k}]" if isinstance(k, int) else (f"{path}.{k}" if path else str(k))
        found = _non_finite(v, sub)
        if found is not None:
            return found
    return None


def _load(text: str) -> dict[str, Any]:
    try:
        data = json.loads(text)  # NaN, Infinity and 1e999 parse to floats, found below by field
    except json.JSONDecodeError as exc:
        raise SceneError("json", f"invalid JSON ({exc.msg} at column {exc.colno})") from None
    if not isinstance(data, dict):
        raise SceneError("json", f"a scene must be a JSON object, got {type(data).__name__}")
    bad = _non_finite(data)
    if bad is not None:
        path, v = bad
        literal = "NaN" if math.isnan(v) else ("Infinity" if v > 0 else "-Infinity")
        raise SceneError(path, f"non-finite number {literal} is not allowed")
    for key in LABELS:
        label = data.get(key)
        if label is not None and (isinstance(label, bool) or not isinstance(label, str | int)):
            raise SceneError(key, f"must be a string or an integer, got {label!r}")
    return data


def _parse(text: str, base: CRIParams | None) -> tuple[dict[str, Any], Scene, CRIParams]:
    data = _load(text)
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
    return data, scene, params


def parse_scene_json(text: str, base: CRIParams | None = None) -> tuple[Scene, CRIParams]:
    """Parse one JSON scene; returns the scene and its parameters (``base`` with overrides).

    Raises:
        SceneError: On malformed JSON, a missing field, a non-finite number or a value out of
            range, naming the field.
    """
    _, scene, params = _parse(text, base)
    return scene, params


def _num(v: float | np.ndarray) -> float:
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
    """Assess one JSON scene and return its JSON result (one line), led by its name and id."""
    data, scene, params = _parse(text, base)
    labels = {k: data[k] for k in LABELS if data.get(k) is not None}
    return json.dumps({**labels, **result_dict(scene, assess(scene, params))}, allow_nan=False)
