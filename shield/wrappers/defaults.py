"""Default scene provider and action adapter, supplied by a plugin (``shield`` never imports them).

The wrappers need a scene provider and an action adapter when the user gives none. ``shield``
knows no env: the defaults are *registered* by the package that knows one, either by calling
:func:`register` or through the ``cri_shield.defaults`` entry point group (this project's
``envs`` package registers highway-env's, see ``pyproject.toml``). The first entry point found
is loaded the first time a default is needed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

from shield.filter.contracts import ActionAdapter, SceneProvider

GROUP = "cri_shield.defaults"


#: Whether the env step just taken ended in a collision: (env, the step's info) -> bool.
CollisionCheck = Callable[[Any, Mapping[str, Any]], bool]


def info_collision(env: Any, info: Mapping[str, Any]) -> bool:
    """Any env's convention: the step reports its collisions as ``info["crashed"]`` (False when absent)."""
    return bool(info.get("crashed", False))


@dataclass(frozen=True)
class Defaults:
    """What a plugin supplies.

    Attributes:
        provider: The default scene provider (callable env -> Scene).
        actions: A factory of the default action adapter.
        collision: How the wrappers tell a collision (``info["cost_collision"]``); the
            plugin's simulator may know better than ``info["crashed"]``.
        name: Which plugin supplied them (for messages).
    """

    provider: SceneProvider
    actions: Callable[[], ActionAdapter]
    collision: CollisionCheck = info_collision
    name: str = ""


_registered: Defaults | None = None


def register(defaults: Defaults) -> None:
    """Make ``defaults`` the wrappers' defaults (replaces any registered before)."""
    if not isinstance(defaults, Defaults):
        raise TypeError(
            f"register() takes a shield.wrappers.defaults.Defaults, got {type(defaults).__name__}"
        )
    global _registered
    _registered = defaults


def get() -> Defaults:
    """The registered defaults, loading the first ``cri_shield.defaults`` entry point if needed.

    Raises:
        LookupError: If nothing is registered and no entry point is installed.
    """
    global _registered
    if _registered is None:
        for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
            found = ep.load()
            register(found() if callable(found) and not isinstance(found, Defaults) else found)
            break
    if _registered is None:
        raise LookupError(
            "no default scene provider / action adapter is registered (entry point group "
            f"{GROUP!r}); pass scene_provider= and action_adapter= explicitly"
        )
    return _registered


def collision_check() -> CollisionCheck:
    """The registered plugin's collision check, or :func:`info_collision` when none is registered."""
    try:
        return get().collision
    except LookupError:
        return info_collision
