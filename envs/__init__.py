"""Scene providers, perception degradation, scenario suites and the env factory."""

from envs.highway.provider import HIGHWAY_SECTOR_NAMES, SceneProviderError, highway_scene

__all__ = ["HIGHWAY_SECTOR_NAMES", "SceneProviderError", "highway_scene"]

#: highway-env environments with traffic that the default provider reads.
HIGHWAY_TRAFFIC_ENVS = (
    "highway-v0",
    "highway-fast-v0",
    "merge-v0",
    "roundabout-v0",
    "intersection-v0",
    "exit-v0",
    "two-way-v0",
    "u-turn-v0",
    "racetrack-v0",
)
__all__.append("HIGHWAY_TRAFFIC_ENVS")
