"""Episode rows: the study's one result type, its CSV columns, and the run folder's row files.

A row is one (scenario, condition) episode (:class:`EpisodeRow`); a finished one has
``status = ok`` and every metric, a failed one ``status = error``, the error and empty metric
cells. Rows are appended to ``RUN_DIR/parts/<family>_<visibility>.csv`` as they finish (flushed
and synced) and merged into ``RUN_DIR/episodes.csv``. The CSV form is fixed: the columns in
:data:`COLUMNS` order, integers as integers, floats as Python writes them (``repr``), missing
values as empty cells, so a row read back and written again is the same bytes.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from agents.fsutil import atomic_write_text

if TYPE_CHECKING:
    from envs.suite import Scenario

OK = "ok"
ERROR = "error"
MAX_ERROR_CHARS = 300


@dataclass(frozen=True)
class EpisodeRow:
    """One episode's row (the CSV columns, in order).

    The metrics are those of :func:`agents.study.metrics.episode_metrics` and of the episode's
    :class:`~shield.wrappers.episode.EpisodeStats` summary; None in an error row.
    """

    scenario_id: str
    family: str
    visibility: str
    seed: int
    condition: str
    status: str = OK
    error: str = ""
    steps: int | None = None
    collisions: float | None = None
    collision: float | None = None
    vehicle_collisions: int | None = None
    static_collisions: int | None = None
    cpr: float | None = None
    cpk: float | None = None
    distance_m: float | None = None
    completion: float | None = None
    sp: float | None = None
    cs: float | None = None
    rt: float | None = None
    maj: float | None = None
    saj: float | None = None
    mj: float | None = None
    mean_speed: float | None = None
    duration_s: float | None = None
    cri_mean: float | None = None
    cri_max: float | None = None
    intervention_rate: float | None = None
    safety_intervention_rate: float | None = None
    comfort_intervention_rate: float | None = None
    mode_share_aggressive: float | None = None
    mode_share_neutral: float | None = None
    mode_share_conservative: float | None = None
    wall_s: float | None = None

    @classmethod
    def failed(cls, scenario: Scenario, condition: str, error: str) -> EpisodeRow:
        """The row of an episode that failed (``status = error``, the first 300 characters of ``error``)."""
        return cls(
            scenario_id=scenario.id,
            family=scenario.family,
            visibility=scenario.visibility,
            seed=scenario.seed,
            condition=condition,
            status=ERROR,
            error=error[:MAX_ERROR_CHARS],
        )

    @classmethod
    def from_csv(cls, cells: Mapping[str, str | None]) -> EpisodeRow:
        """A row from its CSV cells (``csv.DictReader``); an empty or absent cell is None."""
        values: dict[str, Any] = {}
        for f in fields(cls):
            text = cells.get(f.name)
            if f.name in _TEXT:
                values[f.name] = text or ""
            else:
                values[f.name] = None if text in (None, "") else _PARSE[f.name](text)
        return cls(**values)

    @property
    def ok(self) -> bool:
        """Whether the episode finished (``status = ok``)."""
        return self.status == OK

    @property
    def key(self) -> tuple[str, str]:
        """``(condition, scenario_id)``: what a retried episode's new row supersedes."""
        return self.condition, self.scenario_id

    def value(self, name: str) -> float:
        """A numeric column as a float (NaN when the row has no value there)."""
        v = getattr(self, name)
        return math.nan if v is None else float(v)

    def cells(self) -> dict[str, Any]:
        """``{column: value}`` in column order (None: an empty cell)."""
        return asdict(self)


COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(EpisodeRow))
_TEXT = frozenset({"scenario_id", "family", "visibility", "condition", "status", "error"})
_INTS = frozenset({"seed", "steps", "vehicle_collisions", "static_collisions"})
_PARSE = {c: (int if c in _INTS else float) for c in COLUMNS if c not in _TEXT}


@dataclass(frozen=True)
class EpisodeTrace:
    """Speed, CRI and mode over one episode (``RUN_DIR/traces/<cell>.jsonl``, the report's case study).

    Attributes:
        scenario_id: The scenario.
        condition: The condition.
        dt: Simulation step of ``speeds`` [s].
        policy_dt: Policy step of ``cri`` and ``modes`` [s].
        speeds: Ego speed after every simulation step [m/s], rounded to 3 decimals.
        cri: The passive (paper) CRI before every policy step, rounded to 5 decimals.
        modes: The shield's mode after every policy step (shielded conditions).
        collision: Whether the ego collided.
    """

    scenario_id: str
    condition: str
    dt: float
    policy_dt: float
    speeds: list[float]
    cri: list[float]
    modes: list[str]
    collision: bool

    def json_line(self) -> str:
        """The trace as one JSON line (no newline)."""
        return json.dumps(asdict(self))


def _writer(f: Any) -> csv.DictWriter:
    return csv.DictWriter(f, fieldnames=COLUMNS)


def append_rows(path: Path, rows: Iterable[EpisodeRow]) -> None:
    """Append rows to a CSV file (with the header when it is new), flushed and synced."""
    new = not path.exists()
    with open(path, "a", newline="", encoding="utf-8") as f:
        w = _writer(f)
        if new:
            w.writeheader()
        for row in rows:
            w.writerow(row.cells())
        f.flush()
        os.fsync(f.fileno())


def append_traces(path: Path, traces: Iterable[EpisodeTrace]) -> None:
    """Append traces to a JSON Lines file, flushed and synced."""
    with open(path, "a", encoding="utf-8") as f:
        for tr in traces:
            f.write(tr.json_line() + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_rows(run_dir: str | Path) -> list[EpisodeRow]:
    """All rows written so far (the parts, or the merged episodes.csv)."""
    run = Path(run_dir)
    files = sorted((run / "parts").glob("*.csv")) if (run / "parts").exists() else []
    if not files and (run / "episodes.csv").exists():
        files = [run / "episodes.csv"]
    rows: list[EpisodeRow] = []
    for f in files:
        with open(f, newline="", encoding="utf-8") as fh:
            rows.extend(EpisodeRow.from_csv(r) for r in csv.DictReader(fh))
    return rows


def latest_rows(rows: Iterable[EpisodeRow]) -> dict[tuple[str, str], EpisodeRow]:
    """The latest row of each (condition, scenario_id): a retried error's new row supersedes it."""
    latest: dict[tuple[str, str], EpisodeRow] = {}
    for r in rows:  # rows of one key live in one part file, in the order they were written
        latest[r.key] = r
    return latest


def merge_rows(run_dir: str | Path) -> Path:
    """Merge the part files into ``episodes.csv`` (atomically), sorted by condition and scenario."""
    run = Path(run_dir)
    latest = latest_rows(read_rows(run))
    buf = io.StringIO(newline="")
    w = _writer(buf)
    w.writeheader()
    for key in sorted(latest):
        w.writerow(latest[key].cells())
    return atomic_write_text(run / "episodes.csv", buf.getvalue())
