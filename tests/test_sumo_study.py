"""The study on SUMO: ``cri-shield evaluate --suite sumo`` and ``scripts/study_sumo.py`` (issue 16)."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

pytest.importorskip("libsumo", reason="install the [sumo] extra: pip install -e '.[sumo]'")

from helpers import one_error_line, run_cli, run_python  # noqa: E402

from agents.study.conditions import CONDITIONS  # noqa: E402
from agents.study.sumo import (  # noqa: E402
    SUMO_CONDITIONS,
    build_sumo_suite,
    run_sumo_episode,
    sumo_policy,
)


def test_the_sumo_suite_keeps_the_scenarios_of_the_study_script():
    # the ids and seeds results/sumo was made with (base + 1000 x family index + i)
    ids = [s.id for s in build_sumo_suite(0, 2)]
    assert ids == [
        "sumo_motorway/good/0",
        "sumo_motorway/good/1",
        "sumo_merge/good/1000",
        "sumo_merge/good/1001",
        "sumo_junction/good/2000",
        "sumo_junction/good/2001",
        "sumo_roundabout/good/3000",
        "sumo_roundabout/good/3001",
        "sumo_grid/good/4000",
        "sumo_grid/good/4001",
    ]
    assert [s.id for s in build_sumo_suite(5, 1, ["junction", "sumo_merge"])] == [
        "sumo_junction/good/2005",
        "sumo_merge/good/1005",
    ]
    assert build_sumo_suite(0, 1, ["merge"], split="calibration")[0].seed == 101000
    # other visibility levels: 100 seeds apart, ground truth keeping its seeds
    assert [s.id for s in build_sumo_suite(0, 1, ["junction"], levels=("good", "poor"))] == [
        "sumo_junction/good/2000",
        "sumo_junction/poor/2200",
    ]
    with pytest.raises(ValueError, match="--levels: unknown visibility 'foggy'"):
        build_sumo_suite(0, 1, ["junction"], levels=("foggy",))
    assert sumo_policy("sumo_junction") == "ppo_sumo_junction"
    assert CONDITIONS["floor"].policy_dir(Path("m"), "sumo_merge") == Path("m/ppo_sumo_merge")
    assert "authority" not in SUMO_CONDITIONS and "trained_obs" not in SUMO_CONDITIONS
    assert {"baseline", "cri_paper", "floor", "rule", "paper_modes"} <= set(SUMO_CONDITIONS)
    with pytest.raises(ValueError, match="unknown SUMO family 'moon'"):
        build_sumo_suite(0, 1, ["moon"])


def test_same_scenario_same_row():
    from agents.train.ppo import load_policy
    from shield.wrappers.config import load_shield_config

    scn = build_sumo_suite(0, 1, ["junction"])[0]
    policy = load_policy("models/ppo_sumo_junction")
    cfg = load_shield_config("configs/shield.yaml")
    runs = [run_sumo_episode(scn, CONDITIONS["cri_paper"], policy, cfg, trace=True) for _ in range(2)]
    (a, ta), (b, tb) = runs
    assert replace(a, wall_s=0.0) == replace(b, wall_s=0.0) and ta == tb
    assert a.ok and a.family == "sumo_junction" and a.visibility == "good" and a.steps > 10
    assert 0.0 <= a.safety_intervention_rate <= a.intervention_rate <= 1.0
    assert len(ta.cri) == a.steps and len(ta.speeds) in (a.steps, a.steps + 1)  # one a SUMO step


def test_evaluate_suite_sumo_runs_resumes_and_refuses_other_settings(tmp_path):
    out = tmp_path / "run"
    args = ["evaluate", "--suite", "sumo", "--seeds-per-cell", "1", "--families", "motorway"]
    args += ["--run-dir", str(out), "--no-progress", "--jobs", "1"]
    r = run_cli(*args, "--conditions", "baseline,cri_paper", timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "1 scenarios (quick subset (use --full for all 170 scenarios))" in r.stdout, r.stdout
    rows = (out / "episodes.csv").read_text().strip().splitlines()
    assert len(rows) == 3 and (out / "report.md").exists()  # header + 2 episodes, the report
    settings = json.loads((out / "settings.json").read_text())
    assert settings["suite"]["families"] == ["sumo_motorway"] and settings["suite"]["levels"] == ["good"]
    assert list(settings["models"]) == ["ppo_sumo_motorway"]
    again = run_cli(*args, "--conditions", "cri_paper,baseline", timeout=600)  # the same set
    assert again.returncode == 0 and "2 episodes done" in again.stdout, again.stderr[-2000:]
    assert len((out / "episodes.csv").read_text().strip().splitlines()) == 3
    line = one_error_line(run_cli(*args, "--conditions", "baseline,floor", timeout=120), "conditions")
    assert "--new" in line


@pytest.mark.parametrize(
    "extra, needles",
    [
        (["--suite", "moon"], ["--suite", "moon", "highway, sumo"]),
        (["--suite", "sumo", "--families", "moon"], ["--families", "moon", "motorway"]),
        (["--suite", "sumo", "--levels", "foggy"], ["--levels", "foggy", "very_poor"]),
        (["--suite", "sumo", "--families", "highway"], ["--families", "highway"]),
        (["--suite", "sumo", "--conditions", "authority"], ["--conditions", "authority", "SUMO"]),
        (["--suite", "sumo", "--conditions", "trained_obs"], ["trained_obs"]),
        (["--suite", "sumo", "--seeds-per-cell", "0"], ["--seeds-per-cell", "0"]),
    ],
    ids=["suite", "family", "level", "highway-family", "authority", "trained", "seeds"],
)
def test_evaluate_suite_sumo_bad_input_is_one_line(tmp_path, extra, needles):
    out = tmp_path / "run"
    one_error_line(run_cli("evaluate", *extra, "--run-dir", str(out), "--no-progress", timeout=120), *needles)
    assert not out.exists()


def test_study_sumo_script_is_evaluate_and_a_family_table(tmp_path):
    out = tmp_path / "run"
    args = ["scripts/study_sumo.py", "--seeds-per-cell", "1", "--families", "junction", "--run-dir", str(out)]
    args += ["--levels", "good,very_poor"]
    r = run_python(*args, "--conditions", "baseline,floor", "--no-progress", "--jobs", "1", timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    table = (out / "families.md").read_text()
    assert "| sumo_junction | baseline | 2 |" in table and "| sumo_junction | floor | 2 |" in table
    levels = (out / "levels.md").read_text().splitlines()
    assert "floor collided (p)" in levels[2], levels  # the shield column falls back to the one given
    assert [line.split(" | ")[0] for line in levels[4:]] == ["| good", "| very_poor", "| all"], levels
    run_info = json.loads((out / "run.json").read_text())
    assert run_info["command"].startswith("cri-shield evaluate --seeds-per-cell 1"), run_info
    assert run_info["command"].endswith("--suite sumo")
    one_error_line(run_python("scripts/study_sumo.py", "--families", "moon", timeout=120), "moon")
