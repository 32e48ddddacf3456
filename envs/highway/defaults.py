"""highway-env defaults for the CRI wrappers (the ``cri_shield.defaults`` entry point)."""

from __future__ import annotations

from shield.wrappers.defaults import Defaults


def highway_defaults() -> Defaults:
    """highway-env's scene provider and action adapter."""
    from envs.highway.actions import HighwayActions
    from envs.highway.provider import highway_collision, highway_scene

    return Defaults(
        provider=highway_scene, actions=HighwayActions, collision=highway_collision, name="envs (highway-env)"
    )
