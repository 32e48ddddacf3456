"""The scenario suite: the Bench2Drive analogue on highway-env.

216 scenarios by default: six families x four visibility levels x 9 seeds. A scenario is
``(family, visibility, seed)``; its id is ``family/visibility/seed``. Seeds come from a base seed
given on the command line: the evaluation split uses ``base + i``, the calibration split
(for tuning thresholds, never the evaluation) ``base + 100000 + i``.

Families (highway-env envs; the route is what "route completion" measures; where the env has
no destination, the route is the distance at 16 m/s over the episode's duration, so a driver
slower than that on average times out):

=============  ====================================================  ==========================
family         env and config                                        route
=============  ====================================================  ==========================
highway        highway-fast-v0, dense traffic (vehicles_density 1.25) 480 m (16 m/s for 30 s)
merge          merge-v0, time limit 40 s                             to x = 370 m (the end)
roundabout     roundabout-v0                                         80 m
intersection   intersection-v0                                       arrival (highway-env's
                                                                     ``has_arrived``), else 75 m
exit           exit-v0                                               288 m (16 m/s for 18 s)
two_way        two-way-v0 (Kinematics observation), 15 s             240 m (16 m/s for 15 s)
=============  ====================================================  ==========================

``exit`` measures what the shield costs in benign traffic; ``two_way`` (overtaking against
oncoming traffic) is where the paper's f_orientation is weakest (0.036 head-on).

Creating intersection-v0 changes IDMVehicle class attributes for the whole process; the
evaluation's workers restore them before every episode (:mod:`envs.highway.patches`), so any worker
can run any family.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from envs.perception import VISIBILITY


@dataclass(frozen=True)
class Family:
    """One scenario family.

    Attributes:
        name: Family name.
        env_id: highway-env id.
        env_config: Config overrides.
        max_episode_steps: Time limit in env steps (None: the env's own).
        route_m: Route length for route completion [m] (distance driven / route_m, capped at 1).
        end_x: If set, the route ends at this x [m] (completion by x progress).
        policy: Shipped plain policy for this family (``models/<policy>``).
    """

    name: str
    env_id: str
    env_config: dict = field(default_factory=dict)
    max_episode_steps: int | None = None
    route_m: float = 100.0
    end_x: float | None = None
    policy: str = ""


FAMILIES = {
    "highway": Family(
        "highway", "highway-fast-v0", {"vehicles_density": 1.25}, None, 480.0, None, "ppo_plain_highway"
    ),
    "merge": Family("merge", "merge-v0", {}, 40, 340.0, 370.0, "ppo_plain_merge"),
    "roundabout": Family("roundabout", "roundabout-v0", {}, None, 80.0, None, "ppo_plain_roundabout"),
    "intersection": Family("intersection", "intersection-v0", {}, None, 75.0, None, "ppo_plain_intersection"),
    "exit": Family("exit", "exit-v0", {}, None, 288.0, None, "ppo_plain_exit"),
    "two_way": Family(
        "two_way", "two-way-v0", {"observation": {"type": "Kinematics"}}, 15, 240.0, None, "ppo_plain_twoway"
    ),
}
#: Seeds per (family, visibility) cell of the full suite (6 x 4 x 9 = 216 scenarios).
SEEDS_PER_CELL = 9

LEVELS = tuple(VISIBILITY)
CALIBRATION_OFFSET = 100000


@dataclass(frozen=True)
class Scenario:
    """One scenario of the suite."""

    family: str
    visibility: str
    seed: int

    @property
    def id(self) -> str:
        """``family/visibility/seed``."""
        return f"{self.family}/{self.visibility}/{self.seed}"


def scenario_seed(offset: int, family_index: int, level_index: int, i: int) -> int:
    """A scenario's seed: ``offset + 1000 * family index + 100 * level index + i``.

    It depends on the family, the level and the index only, not on which subset was asked for
    (the SUMO suite numbers its families and levels the same way).
    """
    return offset + family_index * 1000 + level_index * 100 + i


def parse_names(text: str | None, known: Sequence[str], what: str) -> tuple[str, ...] | None:
    """A comma-separated list of names, each one of ``known`` (None where ``text`` names none).

    Raises:
        ValueError: An unknown name, naming it (as a ``what``) and the known ones.
    """
    names = tuple(n for n in (text or "").split(",") if n)
    for n in names:
        if n not in known:
            raise ValueError(f"unknown {what} {n!r}; known: {', '.join(known)}")
    return names or None


def build_suite(
    base_seed: int = 0,
    seeds_per_cell: int = SEEDS_PER_CELL,
    families: tuple[str, ...] | None = None,
    levels: tuple[str, ...] | None = None,
    split: str = "evaluation",
) -> list[Scenario]:
    """The scenarios of the suite (default 6 x 4 x 9 = 216).

    Args:
        base_seed: Base seed.
        seeds_per_cell: Seeds per (family, visibility) cell.
        families: Families to include (default all).
        levels: Visibility levels to include (default all).
        split: ``"evaluation"`` or ``"calibration"`` (disjoint seeds).
    """
    if split not in ("evaluation", "calibration"):
        raise ValueError(f"split must be evaluation or calibration, got {split!r}")
    fams = families or tuple(FAMILIES)
    lv = levels or LEVELS
    for f in fams:
        if f not in FAMILIES:
            raise ValueError(f"unknown family {f!r}; known: {', '.join(FAMILIES)}")
    for v in lv:
        if v not in VISIBILITY:
            raise ValueError(f"unknown visibility {v!r}; known: {', '.join(VISIBILITY)}")
    if seeds_per_cell < 1:
        raise ValueError(f"seeds_per_cell must be >= 1, got {seeds_per_cell}")
    offset = base_seed + (CALIBRATION_OFFSET if split == "calibration" else 0)
    fam_index = {f: i for i, f in enumerate(FAMILIES)}
    lv_index = {v: i for i, v in enumerate(LEVELS)}
    return [
        Scenario(f, v, scenario_seed(offset, fam_index[f], lv_index[v], i))
        for f in fams
        for v in lv
        for i in range(seeds_per_cell)
    ]
