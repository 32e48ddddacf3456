"""Where work units run (agents/backends.py) and the study's own shield config (``cri_tuned``)."""

from __future__ import annotations

import csv
import math
import os
import time
from pathlib import Path

import pytest
from helpers import ROOT, run_cli

from agents.backends import (
    BackendKind,
    LocalBackend,
    RayBackend,
    UnitOutcome,
    make_backend,
    noop_unit,
    overhead_per_unit,
)
from envs.suite import build_suite

# ---- unit functions: module level, so that spawned workers import them (tests/ is on sys.path) ---


def _odd_fails(unit, shared):
    if unit % 2:
        raise ValueError(f"unit {unit} is odd\nsecond line")
    return unit * 10


def _with_shared(unit, shared):
    return unit, shared, os.getpid()


def _die_once(unit, shared):
    """Kill the worker the first time this unit runs (the marker file is ``unit``), then succeed."""
    marker = Path(unit)
    if not marker.exists():
        marker.write_text("died once")
        os._exit(3)
    return "survived"


def _die(unit, shared):
    os._exit(3)


def _die_first(unit, shared):
    """Unit 0 kills its worker at once; the others take 0.3 s (still running when it dies)."""
    if unit == 0:
        time.sleep(0.05)
        os._exit(3)
    time.sleep(0.3)
    return unit


# ---- the local pool -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pool():
    backend = LocalBackend(2)
    yield backend
    backend.close()


def test_local_backend_yields_one_outcome_per_unit(pool):
    outs = list(pool.run(noop_unit, ["a", "b", "c", "d", "e"]))
    assert all(isinstance(o, UnitOutcome) and o.error is None for o in outs)
    assert sorted((o.index, o.result) for o in outs) == [(0, "a"), (1, "b"), (2, "c"), (3, "d"), (4, "e")]
    assert list(pool.run(noop_unit, [])) == []


def test_a_raising_unit_is_its_error_and_the_others_succeed(pool):
    outs = {o.index: o for o in pool.run(_odd_fails, [0, 1, 2, 3, 4])}
    assert sorted(outs) == [0, 1, 2, 3, 4]
    for i in (1, 3):
        assert outs[i].result is None
        assert outs[i].error == f"ValueError: unit {i} is odd"  # one line
    assert [(outs[i].result, outs[i].error) for i in (0, 2, 4)] == [(0, None), (20, None), (40, None)]


def test_shared_data_reaches_warm_workers_and_new_data_new_workers(pool):
    shared = {"weights": b"x" * 1000}
    first = list(pool.run(_with_shared, [0, 1, 2, 3], shared))
    second = list(pool.run(_with_shared, [4, 5], shared))  # the same object: the same workers
    assert all(o.result[1] == shared for o in first + second)
    pids = {o.result[2] for o in first}
    assert len(pids) <= 2 and {o.result[2] for o in second} <= pids and os.getpid() not in pids
    other = list(pool.run(_with_shared, [6], {"weights": b"y"}))  # other data: a fresh pool
    assert other[0].result[:2] == (6, {"weights": b"y"})


def test_a_worker_that_dies_is_replaced_and_its_unit_rerun(tmp_path):
    others = [tmp_path / n for n in "abc"]
    for o in others:
        o.write_text("exists")  # these units succeed at once
    backend = LocalBackend(2, retries=1)
    try:
        units = [str(tmp_path / "marker"), *map(str, others)]
        outs = {o.index: o for o in backend.run(_die_once, units)}
    finally:
        backend.close()
    # the dead worker's unit ran again in a fresh pool; units caught in the broken pool too
    assert outs == {i: UnitOutcome(i, result="survived") for i in range(4)}
    assert (tmp_path / "marker").read_text() == "died once"


def test_a_unit_that_always_kills_its_worker_fails_after_its_retries():
    backend = LocalBackend(1, retries=1)
    try:
        (out,) = list(backend.run(_die, [0]))
    finally:
        backend.close()
    assert out.index == 0 and out.result is None
    assert out.error.startswith("worker process died (BrokenProcessPool") and "\n" not in out.error


def test_the_backend_works_after_a_unit_killed_its_workers():
    backend = LocalBackend(1, retries=0)
    try:
        assert list(backend.run(_die, [0]))[0].error is not None
        assert [o.result for o in backend.run(noop_unit, [7])] == [7]
    finally:
        backend.close()


def test_one_unit_that_kills_its_worker_does_not_fail_the_others():
    backend = LocalBackend(2, retries=1)
    try:
        outs = {o.index: o for o in backend.run(_die_first, [0, 1, 2, 3])}
    finally:
        backend.close()
    assert outs[0].error is not None
    assert [outs[i].result for i in (1, 2, 3)] == [1, 2, 3]


@pytest.mark.parametrize("cls", [LocalBackend, RayBackend])
@pytest.mark.parametrize("workers", [0, -1, True, "2", 1.5])
def test_bad_workers_are_one_line(cls, workers):
    # RayBackend checks before it imports or starts Ray
    with pytest.raises(ValueError, match=r"workers \(--jobs\) must be an integer >= 1") as info:
        cls(workers)
    assert str(info.value).endswith(f"got {workers!r}") and "\n" not in str(info.value)


def test_local_backend_needs_a_number_of_workers():
    with pytest.raises(ValueError, match="got None"):
        LocalBackend(None)


@pytest.mark.parametrize("retries", [-1, True, "1"])
def test_bad_retries_are_one_line(retries):
    with pytest.raises(ValueError, match=r"retries must be an integer >= 0"):
        LocalBackend(1, retries=retries)


def test_make_backend_rejects_unknown_kind_and_address_without_ray():
    with pytest.raises(ValueError, match=r"--backend must be one of local, ray, got 'dask'") as info:
        make_backend("dask")
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match=r"--address ray://10\.0\.0\.1:10001: only with --backend ray"):
        make_backend("local", 2, "ray://10.0.0.1:10001")
    backend = make_backend("local", 3)
    assert isinstance(backend, LocalBackend) and backend.kind is BackendKind.LOCAL
    assert backend.workers == 3 and backend._pool is None  # no process started before the first run


def test_overhead_per_unit_is_a_finite_positive_time():
    backend = LocalBackend(1)
    try:
        t = overhead_per_unit(backend, n=5)
    finally:
        backend.close()
    assert math.isfinite(t) and t > 0


# ---- Ray: the same rows as the local pool ---------------------------------------------------------


def _episodes(run: Path) -> list[dict]:
    with open(run / "episodes.csv", newline="", encoding="utf-8") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


@pytest.mark.slow
def test_a_four_episode_evaluation_on_ray_has_the_local_rows(tmp_path):
    pytest.importorskip("ray")
    args = [
        "evaluate",
        "--families",
        "highway",
        "--seeds-per-cell",
        "1",
        "--conditions",
        "baseline",
        "--no-progress",
        "--jobs",
        "2",
    ]
    runs = {}
    for kind in ("ray", "local"):
        runs[kind] = tmp_path / kind
        r = run_cli(*args, "--backend", kind, "--run-dir", str(runs[kind]), timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
    ray_rows, local_rows = _episodes(runs["ray"]), _episodes(runs["local"])
    assert len(local_rows) == 4 and {r["visibility"] for r in local_rows} == {
        "good",
        "moderate",
        "poor",
        "very_poor",
    }
    assert all(r["status"] == "ok" and r["condition"] == "baseline" for r in local_rows)
    assert ray_rows == local_rows


# ---- cri_tuned: a condition with its own shield config --------------------------------------------


def test_cri_tuned_needs_its_config(tmp_path):
    from agents.study.plan import plan_run

    missing = tmp_path / "no" / "chosen.yaml"
    with pytest.raises(ValueError, match="cri_tuned") as info:
        plan_run(tmp_path / "run", build_suite(0, 1, ("highway",)), ["cri_tuned"], tuned_config=missing)
    assert str(missing) in str(info.value) and "--tuned-config" in str(info.value)
    assert "\n" not in str(info.value) and not (tmp_path / "run").exists()


def test_cri_tuned_runs_with_its_config_and_it_is_in_the_fingerprint(tmp_path):
    from agents.study.plan import plan_run

    def plan(text: str, name: str, conditions=("baseline", "cri_tuned")):
        path = tmp_path / name
        path.write_text(text)
        return plan_run(
            tmp_path / "run", build_suite(0, 1, ("highway",)), list(conditions), tuned_config=path
        )

    a = plan("shield:\n  decay: 0.5\n", "a.yaml")
    assert len(a.tasks) == 4 and a.pending == 8
    for t in a.tasks:
        assert t.condition_configs["cri_tuned"].shield.decay == 0.5
        assert t.shield_config.shield.decay == 0.7  # the run's own config is unchanged
        assert set(t.condition_configs) == {"cri_tuned"}
    assert a.settings.info["cri_tuned_shield_config_path"] == str(tmp_path / "a.yaml")
    b = plan("shield:\n  decay: 0.6\n", "b.yaml")
    assert b.settings.condition_defs["cri_tuned"] != a.settings.condition_defs["cri_tuned"]
    assert b.settings.condition_defs["baseline"] == a.settings.condition_defs["baseline"]
    assert b.settings != a.settings
    same = plan("shield: {decay: 0.5}  # the same values, written otherwise\n", "c.yaml")
    assert same.settings.condition_defs == a.settings.condition_defs
    units = a.units(1)
    assert len(units) == 8 and all(len(u.jobs) == 1 for u in units)
    assert [len(u.jobs) for u in a.units(4)] == [2, 2, 2, 2]
    with pytest.raises(ValueError, match="--unit-size must be an integer >= 1, got 0"):
        a.units(0)


def test_conditions_without_their_own_config_ignore_tuned_config(tmp_path):
    from agents.study.plan import plan_run

    plan = plan_run(
        tmp_path / "run",
        build_suite(0, 1, ("highway",)),
        ["baseline"],
        tuned_config=tmp_path / "missing.yaml",
    )
    assert plan.pending == 4 and all(t.condition_configs == {} for t in plan.tasks)
    assert str(ROOT) in plan.settings.info["models_dir"]


@pytest.mark.slow
def test_one_ray_worker_running_intersection_then_merge_gives_the_committed_rows(tmp_path):
    # one Ray worker runs the intersection episodes first, then the merge ones, in the same
    # process (intersection-v0 changes IDMVehicle's constants, which merge's traffic uses): the
    # rows equal the committed study's (which equal the earlier run's, a fresh process per cell)
    pytest.importorskip("ray")
    run = tmp_path / "ray1"
    r = run_cli(
        "evaluate",
        "--families",
        "intersection,merge",
        "--seeds-per-cell",
        "1",
        "--conditions",
        "baseline",
        "--no-progress",
        "--backend",
        "ray",
        "--jobs",
        "1",
        "--unit-size",
        "1",
        "--run-dir",
        str(run),
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    rows = _episodes(run)
    assert len(rows) == 8 and {r_["family"] for r_ in rows} == {"intersection", "merge"}
    with open(ROOT / "results" / "prediction" / "episodes.csv", newline="") as f:
        committed = {(r_["condition"], r_["scenario_id"]): r_ for r_ in csv.DictReader(f)}
    for row in rows:
        ref = {k: v for k, v in committed[(row["condition"], row["scenario_id"])].items() if k != "wall_s"}
        assert row.keys() == ref.keys()
        # the committed rows were made with the [fast] extra's kernel, CI's first stage runs the
        # numpy path: the same to ~1e-16 (the last digit of a mean may differ)
        assert all(_same(row[k], ref[k]) for k in row), (
            row["scenario_id"],
            {k: (row[k], ref[k]) for k in row if not _same(row[k], ref[k])},
        )


def _same(a: str, b: str) -> bool:
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    except ValueError:
        return a == b
