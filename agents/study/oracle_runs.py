"""The route oracle's run folder and report: resumable, one settings fingerprint, rows per scenario.

A folder holds ``settings.json`` (the oracle's settings, the scenario list's SHA-256, the
highway-env version), ``parts/<scenario>.json`` (one :class:`~agents.study.route_oracle.OracleResult`
each, written atomically as it finishes), ``oracle.csv`` (the results merged) and ``report.md``.
A command resumes a folder only with the same settings (else one line names the first
difference); a scenario whose search raised is retried once in the same command and, if it fails
again, is left without a part, so the next command retries it.

The report puts the oracle beside a study run's rows (``--against``): per family and condition,
the collided share and the route-timeout rate (RT), the timeouts split into those in scenarios
the oracle completes (avoidable by a driver of the family's meta-actions) and the rest, and the
share of scenarios the oracle does not complete (what no driver the search covers did in time
and without a collision).
"""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from agents.fsutil import atomic_write_text
from agents.study.route_oracle import OracleResult, OracleSettings, search
from agents.study.runs import SettingsMismatch, scenarios_hash
from envs.suite import Scenario

SETTINGS_FILE = "settings.json"
SETTINGS_FORMAT = 1


def folder_settings(scenarios: Sequence[Scenario], settings: OracleSettings) -> dict[str, Any]:
    """What a folder's results depend on (compared key by key when a command resumes it)."""
    import highway_env

    return {
        "format": SETTINGS_FORMAT,
        **asdict(settings),
        "scenarios": scenarios_hash(scenarios),
        "n_scenarios": len(scenarios),
        "highway_env": highway_env.__version__,
    }


def check_folder(run: Path, wanted: dict[str, Any]) -> str:
    """``"fresh"`` or ``"resume"``; raises :class:`SettingsMismatch` on another run's folder."""
    path = run / SETTINGS_FILE
    if not path.exists():
        if (run / "parts").exists() and any((run / "parts").iterdir()):
            raise SettingsMismatch(
                f"{run}: holds oracle results without a {SETTINGS_FILE}; use another --run-dir"
            )
        return "fresh"
    old = json.loads(path.read_text(encoding="utf-8"))
    for k in sorted(set(old) | set(wanted)):
        if old.get(k) != wanted.get(k):
            raise SettingsMismatch(
                f"{run}: other settings: {k}: the folder's results have {old.get(k)!r}, "
                f"this command {wanted.get(k)!r}; use another --run-dir"
            )
    return "resume"


def _part(run: Path, scn: Scenario) -> Path:
    return run / "parts" / (scn.id.replace("/", "_") + ".json")


def _write_part(run: Path, scn: Scenario, result: OracleResult) -> None:
    atomic_write_text(_part(run, scn), json.dumps(asdict(result)) + "\n")


def read_results(run: Path) -> list[OracleResult]:
    """Every result written so far, in scenario-id order."""
    out = []
    for f in sorted((run / "parts").glob("*.json")) if (run / "parts").exists() else []:
        d = json.loads(f.read_text(encoding="utf-8"))
        d["actions"] = tuple(d["actions"])
        out.append(OracleResult(**d))
    return sorted(out, key=lambda r: r.scenario_id)


def _search_twice(scn: Scenario, settings: OracleSettings) -> OracleResult | str:
    """The search's result, retried once; the error's text if both tries raise."""
    err = ""
    for _ in range(2):
        try:
            return search(scn, settings)
        except Exception as exc:  # noqa: BLE001 - reported, and retried by the next command
            err = f"{type(exc).__name__}: {exc}"
    return err


def run(
    run_dir: str | Path,
    scenarios: Sequence[Scenario],
    settings: OracleSettings,
    jobs: int = 1,
    on_done: Callable[[Scenario, OracleResult | str], None] | None = None,
) -> list[str]:
    """Search every scenario not yet in the folder; returns the errors (``id: text``).

    Args:
        run_dir: The run folder (created; resumed with the same settings).
        scenarios: The scenarios.
        settings: The oracle's settings.
        jobs: Worker processes (1: in this process).
        on_done: Called after each scenario (progress).
    """
    folder = Path(run_dir)
    wanted = folder_settings(scenarios, settings)
    if check_folder(folder, wanted) == "fresh":
        atomic_write_text(folder / SETTINGS_FILE, json.dumps(wanted, indent=2) + "\n")
    todo = [s for s in scenarios if not _part(folder, s).exists()]
    errors: list[str] = []

    def done(scn: Scenario, res: OracleResult | str) -> None:
        if isinstance(res, OracleResult):
            _write_part(folder, scn, res)
        else:
            errors.append(f"{scn.id}: {res}")
        if on_done is not None:
            on_done(scn, res)

    if jobs <= 1:
        for scn in todo:
            done(scn, _search_twice(scn, settings))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {s: pool.submit(_search_twice, s, settings) for s in todo}
            for scn, fut in futures.items():
                done(scn, fut.result())
    write_csv(folder, read_results(folder))
    return errors


def write_csv(run: Path, results: Iterable[OracleResult]) -> Path:
    """``oracle.csv``: one row a scenario (atomically)."""
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=[f.name for f in fields(OracleResult)], lineterminator="\n")
    w.writeheader()
    for r in results:
        w.writerow(r.to_row())
    return atomic_write_text(run / "oracle.csv", buf.getvalue())


def _fmt(x: float) -> str:
    return f"{x:.2f}"


def oracle_table(results: Sequence[OracleResult]) -> str:
    """Per family: scenarios, the oracle's completed share, found share, mean distance."""
    by: dict[str, list[OracleResult]] = defaultdict(list)
    for r in results:
        by[r.family].append(r)
    lines = [
        "| family | scenarios | oracle completed | a collision-free end found | oracle dist [m] |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for fam, rs in sorted(by.items()):
        n = len(rs)
        completed, found = sum(r.completed for r in rs) / n, sum(r.found for r in rs) / n
        lines.append(
            f"| {fam} | {n} | {_fmt(completed)} | {_fmt(found)} | {sum(r.distance_m for r in rs) / n:.0f} |"
        )
    return "\n".join(lines)


def against_table(results: Sequence[OracleResult], rows: Sequence[Any], conditions: Sequence[str]) -> str:
    """Each condition's collided share and RT per family, RT split by whether the oracle completes.

    Args:
        results: The oracle's results.
        rows: A study run's :class:`~agents.study.rows.EpisodeRow` s (finished ones).
        conditions: The conditions to show, in order.
    """
    oracle = {r.scenario_id: r for r in results}
    lines = [
        "| condition | family | scenarios | collided | RT | RT where the oracle completes | RT elsewhere "
        "| not completed by the oracle | completed here, not by the oracle | dist [m] | oracle dist [m] |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for cond in conditions:
        by: dict[str, list[Any]] = defaultdict(list)
        for r in rows:
            if r.condition == cond and r.scenario_id in oracle:
                by[r.family].append(r)
        for fam, rs in sorted(by.items()):
            n = len(rs)
            pairs = [(r, oracle[r.scenario_id]) for r in rs]
            orc = [o for _, o in pairs]
            rt_ok = sum(r.rt >= 1 and o.completed for r, o in pairs)
            rt_else = sum(r.rt >= 1 and not o.completed for r, o in pairs)
            missed = sum(r.completion >= 1 and r.collision == 0 and not o.completed for r, o in pairs)
            lines.append(
                f"| {cond} | {fam} | {n} | {_fmt(sum(r.collision > 0 for r in rs) / n)} "
                f"| {_fmt(sum(r.rt >= 1 for r in rs) / n)} | {_fmt(rt_ok / n)} | {_fmt(rt_else / n)} "
                f"| {_fmt(sum(not o.completed for o in orc) / n)} | {_fmt(missed / n)} "
                f"| {sum(r.distance_m for r in rs) / n:.0f} "
                f"| {sum(o.distance_m for o in orc) / n:.0f} |"
            )
    return "\n".join(lines)
