"""Behaviour unchanged: the battery and a slice of the study rerun and give the committed rows.

The committed rows (``results/battery/battery.json``, ``results/prediction/episodes.csv``, and
``results/competence/{l100,idm}/episodes.csv`` of the competence study) were
made with the map-aware prediction of issue 15 and the ``[fast]`` extra's compiled kernel. With
the kernel the rerun must give the same values to the last digit; without it (CI's first stage
runs numpy) the assessment's transcendental functions may round differently in the last place,
and a closed-loop episode compounds that, so numbers are compared to :data:`NUMPY_REL_TOL`.
(With the kernel compiled afresh in CI's venv, the study slice differed in the last digit too;
CI runs this file without the kernel.)
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math

import pytest
from helpers import ROOT, run_cli, run_python

EXACT = importlib.util.find_spec("numba") is not None
#: Without the kernel, a float may differ by this much relative to the committed value: a
#: last-place difference of the assessment compounds over a closed-loop episode (measured: 6e-6
#: on intersection/moderate/3100's jerk and distance). Strings (statuses, codes) stay exact, and
#: a count below 10,000 that changes by one is still a difference.
NUMPY_REL_TOL = 1e-4


def _same(a, b) -> bool:
    if EXACT or isinstance(a, bool) or isinstance(b, bool):
        return a == b
    try:
        fa, fb = float(a), float(b)
    except (TypeError, ValueError):
        return a == b
    return fa == fb or math.isclose(fa, fb, rel_tol=NUMPY_REL_TOL, abs_tol=1e-12)


def _differences(row: dict, ref: dict) -> dict:
    assert row.keys() == ref.keys(), sorted(set(row) ^ set(ref))
    return {k: (row[k], ref[k]) for k in row if not _same(row[k], ref[k])}


@pytest.mark.slow
def test_the_battery_gives_the_committed_rows(tmp_path):
    out = tmp_path / "battery.json"
    r = run_python("scripts/battery.py", "--json", str(out), timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    new = json.loads(out.read_text())
    ref = json.loads((ROOT / "results" / "battery" / "battery.json").read_text())
    assert new["settings"] == ref["settings"]
    assert len(new["rows"]) == len(ref["rows"]) == 928  # 58 scenarios x 4 shields x 2 action sets x 2 rates

    def key(row: dict) -> tuple:
        return (row["scenario"], row["action_set"], row["dt"], row["shield"])

    refs = {key(row): row for row in ref["rows"]}
    assert len(refs) == len(ref["rows"])
    bad = {key(row): d for row in new["rows"] if (d := _differences(row, refs[key(row)]))}
    assert not bad, list(bad.items())[:5]


#: Every shield of the study (unshielded, the paper's CRI shield, the kinematic floor alone, the
#: rule shield) on the first seed of every family x visibility cell: 24 scenarios x 4 = 96 rows.
STUDY_CONDITIONS = ("baseline", "cri_paper", "floor", "rule")


@pytest.mark.slow
def test_the_study_gives_the_committed_rows(tmp_path):
    run = tmp_path / "run"
    r = run_cli(
        "evaluate",
        "--seeds-per-cell",
        "1",
        "--conditions",
        ",".join(STUDY_CONDITIONS),
        "--no-progress",
        "--run-dir",
        str(run),
        timeout=1500,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    with open(run / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    with open(ROOT / "results" / "prediction" / "episodes.csv", newline="") as f:
        committed = {(c["condition"], c["scenario_id"]): c for c in csv.DictReader(f)}
    families = {row["family"] for row in rows}
    assert len(rows) == 96 and len(families) == 6, (len(rows), families)
    assert {row["condition"] for row in rows} == set(STUDY_CONDITIONS)
    bad = {}
    for row in rows:
        ref = dict(committed[(row["condition"], row["scenario_id"])])
        row, ref = dict(row), ref
        row.pop("wall_s"), ref.pop("wall_s")
        if d := _differences(row, ref):
            bad[(row["condition"], row["scenario_id"])] = d
    assert not bad, list(bad.items())[:5]


@pytest.mark.slow
def test_the_competence_study_gives_the_committed_rows(tmp_path):
    """The strongest level's policies and the IDM reference on the first seed of two families."""
    out = tmp_path / "out"
    args = ["--runs", "l100,idm", "--families", "highway,intersection", "--seeds-per-cell", "1"]
    args += ["--calibration-seeds", "0", "--skip-export", "--run-root", str(out), "--no-progress"]
    r = run_python("scripts/study_competence.py", *args, "--train-root", str(tmp_path / "none"), timeout=1500)
    assert r.returncode == 0, r.stderr[-3000:]
    bad, n = {}, 0
    for name in ("l100", "idm"):
        with open(out / name / "episodes.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        with open(ROOT / "results" / "competence" / name / "episodes.csv", newline="") as f:
            committed = {(c["condition"], c["scenario_id"]): c for c in csv.DictReader(f)}
        assert len(rows) == 32, (name, len(rows))  # 2 families x 4 visibility levels x 4 conditions
        for row in rows:
            ref = dict(committed[(row["condition"], row["scenario_id"])])
            row = dict(row)
            row.pop("wall_s"), ref.pop("wall_s")
            n += 1
            if d := _differences(row, ref):
                bad[(name, row["condition"], row["scenario_id"])] = d
    assert n == 64 and not bad, list(bad.items())[:5]
