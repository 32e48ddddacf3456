"""``cri-shield tune`` (agents/tune/study.py, agents/tune/output.py): space, choice, folder, study."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import socket
import subprocess
import sys
from dataclasses import fields, is_dataclass
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from helpers import ROOT, one_error_line, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.study.rows import COLUMNS, EpisodeRow, append_rows
from agents.tune.output import choose, config_yaml
from agents.tune.study import (
    OBJECTIVES,
    SPACE,
    TuneSettings,
    check_tune_folder,
    default_params,
    objective_values,
    open_study,
    recover_stale,
    suggest,
    to_overrides,
    trial_config,
)
from shield.wrappers.config import ShieldConfig, load_shield_config

BASE = load_shield_config(ROOT / "configs" / "shield.yaml")


def _on_grid(p, v: float) -> bool:
    k = (v - p.low) / p.step
    return p.low - 1e-9 <= v <= p.high + 1e-9 and abs(k - round(k)) < 1e-6


# ---- the search space ---------------------------------------------------------------------------


def test_the_hand_set_defaults_are_a_point_of_the_space():
    params = default_params(BASE)
    assert list(params) == [p.key for p in SPACE]
    for p in SPACE:
        assert _on_grid(p, params[p.key]), (p.key, params[p.key])
    assert params["shield.conservative_front_ratio"] == 2.0 and params["shield.headway_scale"] == 1.0
    assert trial_config(params, BASE) == BASE


def test_a_base_config_outside_the_space_is_one_line(tmp_path):
    path = tmp_path / "far.yaml"
    path.write_text("shield:\n  decay: 0.2\n")
    with pytest.raises(
        ValueError, match=r"base config shield.decay = 0.2 lies outside .*\[0.5, 0.9\]"
    ) as info:
        default_params(load_shield_config(path))
    assert "\n" not in str(info.value)


def test_derived_knobs_keep_the_order_of_the_modes():
    params = {
        **default_params(BASE),
        "shield.headway_scale": 0.5,
        "shield.jerk_scale": 1.5,
        "shield.neutral_front": 0.04,
        "shield.conservative_front_ratio": 2.5,
    }
    ov = to_overrides(params, BASE)["shield"]
    assert ov["headway"] == {"aggressive": 0.4, "neutral": 0.6, "conservative": 0.8}
    assert ov["jerk_limit"] == {"aggressive": 7.5, "neutral": 6.0, "conservative": 4.5}
    assert ov["conservative_front"] == 0.1  # 0.04 x 2.5
    assert not any(k.endswith(("_ratio", "_scale")) for k in ov)


@st.composite
def grid_points(draw):
    """A point of SPACE: each parameter at low + k * step, as Optuna's suggest_float(step=) gives it."""
    out = {}
    for p in SPACE:
        k = draw(st.integers(0, round((p.high - p.low) / p.step)))
        out[p.key] = p.low + k * p.step
    return out


def _close(a, b) -> bool:
    if is_dataclass(a):
        return type(a) is type(b) and all(_close(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


@settings(max_examples=30, deadline=None)
@given(grid_points())
def test_every_point_of_the_space_is_a_valid_config_that_survives_its_yaml(tmp_path_factory, point):
    cfg = trial_config(point, BASE)  # validated by the dataclasses
    assert isinstance(cfg, ShieldConfig)
    sh = cfg.shield
    assert sh.conservative_front >= sh.neutral_front and sh.conservative_cri >= sh.neutral_cri
    assert sh.headway["aggressive"] <= sh.headway["neutral"] <= sh.headway["conservative"]
    assert sh.jerk_limit["aggressive"] >= sh.jerk_limit["neutral"] >= sh.jerk_limit["conservative"]
    path = tmp_path_factory.mktemp("yaml") / "trial.yaml"
    path.write_text(config_yaml(cfg, BASE, header=["a trial", "second header line"]))
    assert path.read_text().startswith("# a trial\n# second header line\n")
    assert _close(load_shield_config(path), cfg)  # Optuna's floats (0.8500000000000001) are written rounded
    decimal = {k: round(v, 6) for k, v in point.items()}  # the same point as decimals: exactly
    cfg = trial_config(decimal, BASE)
    path.write_text(config_yaml(cfg, BASE, header=["exact"]))
    assert load_shield_config(path) == cfg


def test_config_yaml_marks_what_differs_from_the_base():
    cfg = trial_config({**default_params(BASE), "shield.decay": 0.55}, BASE)
    text = config_yaml(cfg, BASE, header=["h"])
    (line,) = [ln for ln in text.splitlines() if ln.strip().startswith("decay:")]
    assert line == "  decay: 0.55  # was 0.7"
    assert sum("# was" in ln for ln in text.splitlines()) == 1
    assert set(yaml.safe_load(text)) == {"cri", "shield", "reward"}


def test_suggest_asks_every_parameter_on_its_grid():
    optuna = pytest.importorskip("optuna")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        directions=[o.direction for o in OBJECTIVES], sampler=optuna.samplers.RandomSampler(0)
    )
    params = suggest(study.ask())
    assert list(params) == [p.key for p in SPACE]
    assert all(_on_grid(p, params[p.key]) for p in SPACE)


# ---- choosing the point of the front ------------------------------------------------------------


def _trial(number: int, cpr: float, cs: float, maj: float):
    return SimpleNamespace(number=number, values=(cpr, cs, maj))


def test_safety_first_is_collisions_then_score_then_jerk():
    front = [
        _trial(0, 0.2, 90, 1.0),
        _trial(1, 0.1, 60, 3.0),
        _trial(2, 0.1, 70, 3.0),
        _trial(3, 0.1, 70, 2.0),
        _trial(4, 0.3, 99, 0.1),
    ]
    assert choose(front, "safety_first").number == 3
    assert choose(front).number == 3  # the default rule
    assert choose(front[:3]).number == 2  # the same CpR: the higher CS
    assert choose([_trial(5, 0.1, 70, 2.0), *front]).number == 3  # a full tie: the earlier trial


def test_balanced_is_nearest_the_scaled_ideal():
    # scaled over the front: CpR 0..0.4, CS 50..90, MAJ 1..3
    front = [
        _trial(0, 0.0, 50, 3.0),  # (0, 0, 1): 1.414 from the ideal (0, 1, 0)
        _trial(1, 0.4, 90, 1.0),  # (1, 1, 0): 1.0
        _trial(2, 0.1, 80, 1.5),  # (0.25, 0.75, 0.25): 0.433
        _trial(3, 0.2, 70, 2.0),
    ]  # (0.5, 0.5, 0.5): 0.866
    assert choose(front, "balanced").number == 2
    assert choose(front, "safety_first").number == 0
    assert choose(front[:1], "balanced").number == 0  # one point: every objective scales to 0


def test_choose_rejects_unknown_rules_and_empty_fronts():
    with pytest.raises(ValueError, match=r"--choose must be one of safety_first, balanced, got 'fastest'"):
        choose([_trial(0, 0, 0, 0)], "fastest")
    with pytest.raises(ValueError, match="no complete trial"):
        choose([], "safety_first")


# ---- the tuning folder --------------------------------------------------------------------------


def _settings(**changes) -> TuneSettings:
    kw = {
        "split": "calibration",
        "base_seed": 0,
        "seeds_per_cell": 1,
        "families": ("highway",),
        "levels": ("good",),
        "base_config": "b" * 16,
        "space": "s" * 16,
        "models": "m" * 16,
    }
    return TuneSettings(**{**kw, **changes})


def test_check_tune_folder(tmp_path):
    run = tmp_path / "tune"
    assert check_tune_folder(run, _settings(), new=False) == "fresh"  # missing
    run.mkdir()
    assert check_tune_folder(run, _settings(), new=False) == "fresh"  # empty
    (run / "tune.json").write_text(json.dumps({"settings": _settings().as_dict()}))
    assert check_tune_folder(run, _settings(), new=False) == "resume"
    for change, field_ in (
        ({"seeds_per_cell": 2}, "seeds_per_cell"),
        ({"levels": ("good", "poor")}, "levels"),
        ({"space": "x" * 16}, "space"),
    ):
        with pytest.raises(ValueError, match="--new") as info:
            check_tune_folder(run, _settings(**change), new=False)
        msg = str(info.value)
        assert "\n" not in msg and f"other settings ({field_}: the folder has" in msg, msg
        assert check_tune_folder(run, _settings(**change), new=True) == "replace"
    (run / "tune.json").unlink()
    (run / "notes.txt").write_text("someone else's folder")
    with pytest.raises(ValueError, match="not a tuning folder"):
        check_tune_folder(run, _settings(), new=False)


def test_objective_values_of_a_trial_folder(tmp_path):
    run = tmp_path / "trial"
    part = run / "parts" / "highway_good.csv"
    part.parent.mkdir(parents=True)
    assert objective_values(run) is None  # nothing ran
    cells = {k: "0" for k in COLUMNS} | {
        "family": "highway",
        "visibility": "good",
        "condition": "cri_paper",
        "status": "ok",
        "error": "",
        "distance_m": "100",
    }
    base = EpisodeRow.from_csv(cells)
    for seed, cpr, cs, maj in ((0, 0, 50, 1.0), (1, 1, 70, 2.0)):
        sid = f"highway/good/{seed}"
        row = dataclasses.replace(base, scenario_id=sid, seed=seed, cpr=cpr, cs=cs, maj=maj)
        append_rows(part, [row])
    assert objective_values(run) == (0.5, 60.0, 1.5)
    append_rows(part, [dataclasses.replace(base, scenario_id="highway/good/2", seed=2, status="error")])
    assert objective_values(run) is None  # an episode failed: the trial has no values


# ---- the study: storage, stale trials -----------------------------------------------------------


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_recover_stale_reruns_the_trials_of_dead_processes(tmp_path):
    optuna = pytest.importorskip("optuna")
    from optuna.trial import TrialState

    study = open_study(tmp_path, None, seed=0, parallel=1)  # the journal file in the folder
    assert [d.name.lower() for d in study.directions] == [o.direction for o in OBJECTIVES]
    assert (tmp_path / "study.journal").exists()
    here = socket.gethostname()
    owners = {"dead": (here, _dead_pid()), "alive": (here, 1), "elsewhere": ("another-host", _dead_pid())}
    asked = {}
    for name, (host, pid) in owners.items():
        trial = study.ask()
        trial.set_user_attr("host", host)
        trial.set_user_attr("pid", pid)
        asked[name] = (trial.number, suggest(trial))
    assert recover_stale(study) == 1
    states = {t.number: t.state for t in study.get_trials(deepcopy=False)}
    assert states[asked["dead"][0]] == TrialState.FAIL
    assert states[asked["alive"][0]] == states[asked["elsewhere"][0]] == TrialState.RUNNING
    (waiting,) = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
    assert waiting.user_attrs["rerun_of"] == asked["dead"][0]
    rerun = study.ask()  # the enqueued trial comes first, with the dead trial's parameters
    assert rerun.number == waiting.number and suggest(rerun) == asked["dead"][1]
    assert recover_stale(study) == 0  # nothing else is stale (trials without an owner: assumed alive)
    again = open_study(tmp_path, None, seed=0, parallel=2)  # reloaded from the journal
    assert len(again.trials) == 4 and isinstance(again.sampler, optuna.samplers.TPESampler)


def test_a_rerun_keeps_the_defaults_marker(tmp_path):
    pytest.importorskip("optuna")
    from optuna.trial import TrialState

    study = open_study(tmp_path, None, seed=0, parallel=1)
    study.enqueue_trial(default_params(BASE), user_attrs={"defaults": True})
    trial = study.ask()
    trial.set_user_attr("host", socket.gethostname())
    trial.set_user_attr("pid", _dead_pid())
    assert trial.user_attrs["defaults"] is True
    assert recover_stale(study) == 1
    (waiting,) = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
    assert waiting.user_attrs["defaults"] is True and waiting.user_attrs["rerun_of"] == trial.number
    assert "pid" not in waiting.user_attrs


def test_one_tune_a_folder(tmp_path):
    from agents.tune.study import _lock_folder

    held = _lock_folder(tmp_path)
    with pytest.raises(ValueError, match="another cri-shield tune is running") as info:
        _lock_folder(tmp_path)
    assert "\n" not in str(info.value)
    held.close()
    _lock_folder(tmp_path).close()  # free again


def test_a_shared_storage_refuses_other_settings(tmp_path):
    pytest.importorskip("optuna")
    from agents.tune.study import _claim_study

    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = open_study(tmp_path / "a", storage, seed=0, parallel=1)
    _claim_study(study, _settings())
    _claim_study(open_study(tmp_path / "b", storage, seed=0, parallel=1), _settings())  # same: fine
    other = open_study(tmp_path / "c", storage, seed=0, parallel=1)
    with pytest.raises(ValueError, match="seeds_per_cell") as info:
        _claim_study(other, _settings(seeds_per_cell=7))
    assert "--storage" in str(info.value) and "\n" not in str(info.value)


# ---- the command line, end to end ---------------------------------------------------------------


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_tune_end_to_end_resume_refusals_and_the_tuned_condition(tmp_path):
    d, e = tmp_path / "tune", tmp_path / "eval"
    args = ["tune", "--run-dir", str(d), "--families", "highway", "--levels", "good", "--no-progress"]
    r = run_cli(*args, "--trials", "3", "--seeds-per-cell", "1")
    assert r.returncode == 0, r.stderr[-3000:]
    rows = _rows(d / "pareto.csv")
    assert len(rows) == 3 and [r_["trial"] for r_ in rows] == ["0", "1", "2"]
    assert rows[0]["defaults"] == "True"  # trial 0: the hand-set config
    assert all(r_[p.key] != "" for r_ in rows for p in SPACE)
    (chosen_row,) = [r_ for r_ in rows if r_["chosen"] == "True"]
    assert chosen_row["pareto"] == "True"
    assert (d / "pareto.md").read_text().startswith("# Tuning: the Pareto front (3 complete trials")
    assert (d / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    chosen = d / "chosen.yaml"
    cfg = load_shield_config(chosen)
    header = [ln for ln in chosen.read_text().splitlines() if ln.startswith("#")]
    assert any("split: calibration" in ln for ln in header)
    assert any(f"trial {chosen_row['trial']}" in ln and "safety_first" in ln for ln in header)
    assert cfg == load_shield_config(d / chosen_row["folder"] / "shield.yaml")  # what the trial ran

    r = run_cli(*args, "--trials", "4", "--seeds-per-cell", "1")  # resumes: exactly one more trial
    assert r.returncode == 0, r.stderr[-3000:]
    assert "3 complete trial(s); running to 4" in r.stdout
    assert sum(ln.startswith("trial ") for ln in r.stdout.splitlines()) == 1
    assert len(_rows(d / "pareto.csv")) == 4

    one_error_line(run_cli(*args, "--trials", "4", "--seeds-per-cell", "2"), "seeds_per_cell", "--new")
    one_error_line(run_cli(*args, "--trials", "0", "--seeds-per-cell", "1"), "--trials", "got 0")
    assert len(_rows(d / "pareto.csv")) == 4  # the refused commands changed nothing

    # the report compares with the baseline, so the study runs it beside cri_tuned
    r = run_cli(
        "evaluate",
        "--conditions",
        "baseline,cri_tuned",
        "--tuned-config",
        str(chosen),
        "--families",
        "highway",
        "--seeds-per-cell",
        "1",
        "--run-dir",
        str(e),
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-3000:]
    rows = [r_ for r_ in _rows(e / "episodes.csv") if r_["condition"] == "cri_tuned"]
    assert len(rows) == 4 and all(r_["status"] == "ok" for r_ in rows)
    assert "cri_tuned" in (e / "report.md").read_text()
    info = json.loads((e / "settings.json").read_text())
    assert str(chosen) in json.dumps(info)


@pytest.mark.slow
def test_parallel_trials_on_ray(tmp_path):
    # two trials at once, their episodes together on a local Ray of 2 CPUs; a journal on disk
    pytest.importorskip("ray")
    d = tmp_path / "tune"
    r = run_cli(
        "tune",
        "--run-dir",
        str(d),
        "--families",
        "highway",
        "--levels",
        "good,poor",
        "--seeds-per-cell",
        "1",
        "--trials",
        "3",
        "--parallel",
        "2",
        "--backend",
        "ray",
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-3000:]
    rows = _rows(d / "pareto.csv")
    assert [r_["trial"] for r_ in rows] == ["0", "1", "2"]
    folders = {r_["folder"] for r_ in rows}
    assert len(folders) == 3  # three configs, one run folder each, 2 episodes each
    for f in folders:
        with open(d / f / "episodes.csv", newline="") as fh:
            ep = list(csv.DictReader(fh))
        assert [e["status"] for e in ep] == ["ok", "ok"] and {e["condition"] for e in ep} == {"cri_paper"}
    assert "trial 1:" in r.stdout and "trial 2:" in r.stdout
