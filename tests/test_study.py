"""Metrics, statistics, the suite, perception, and small end-to-end runs of train / evaluate / report."""

import csv
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from helpers import one_error_line, run_cli, run_python

from agents.report.stats import bootstrap_ci, mcnemar_exact_p, relative_change, wilcoxon_p
from agents.study.metrics import episode_metrics, jerk_stats, path_length, score_penalty
from envs.highway.provider import highway_scene
from envs.perception import VISIBILITY, DegradedPerception, perceived_scene
from envs.suite import FAMILIES, SEEDS_PER_CELL, build_suite, parse_names

ROOT = Path(__file__).resolve().parents[1]


# ---- metrics ------------------------------------------------------------------------------------


def test_jerk_known_values():
    # speeds 0, 1, 4, 9 at dt = 0.5: second differences 2, 2 -> jerk = 2 / 0.25 = 8 m/s^3
    assert jerk_stats([0, 1, 4, 9], 0.5) == pytest.approx((8.0, 0.0, 8.0))
    # constant acceleration has zero jerk
    assert jerk_stats([0, 1, 2, 3, 4], 0.1) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    # one kink: v = 0, 0, 1, 1 -> second differences 1, -1 -> |jerk| = 1/dt^2 = 100 at dt 0.1
    maj, saj, mj = jerk_stats([0, 0, 1, 1], 0.1)
    assert (maj, saj, mj) == pytest.approx((100.0, 0.0, 100.0))
    assert jerk_stats([1.0, 2.0], 0.1) == (0.0, 0.0, 0.0)


def test_score_penalty_and_composed_score():
    assert score_penalty(0, 0) == 1.0
    assert score_penalty(1, 0) == pytest.approx(0.6)
    assert score_penalty(1, 1) == pytest.approx(0.6 * 0.65)
    m = episode_metrics(
        speeds=[10, 10, 10],
        positions=[(0, 0), (3, 4), (6, 8)],
        dt=0.5,
        vehicle_collisions=1,
        static_collisions=0,
        completion=0.5,
        truncated=False,
    )
    assert m["distance_m"] == pytest.approx(10.0)  # two steps of 5 m
    assert m["cs"] == pytest.approx(100 * 0.5 * 0.6)
    assert m["cpk"] == pytest.approx(1 / 0.01)  # one collision in 10 m = 100 per km
    assert m["rt"] == 0.0
    t = episode_metrics(
        speeds=[1, 1],
        positions=[(0, 0), (1, 0)],
        dt=1,
        vehicle_collisions=0,
        static_collisions=0,
        completion=0.4,
        truncated=True,
    )
    assert t["rt"] == 1.0 and t["cs"] == pytest.approx(40.0)
    with pytest.raises(ValueError, match="route completion"):
        episode_metrics(
            speeds=[1],
            positions=[(0, 0)],
            dt=1,
            vehicle_collisions=0,
            static_collisions=0,
            completion=1.5,
            truncated=False,
        )
    assert path_length([(0, 0)]) == 0.0


# ---- statistics ---------------------------------------------------------------------------------


def test_mcnemar_exact():
    # 10 scenarios collide only under the baseline, 0 only under the condition: p = 2 * 0.5^10
    base = [True] * 10 + [False] * 5
    cond = [False] * 15
    p, n01, n10 = mcnemar_exact_p(base, cond)
    assert (n01, n10) == (0, 10)
    assert p == pytest.approx(2 * 0.5**10)
    assert mcnemar_exact_p([True, False], [True, False])[0] == 1.0


def test_wilcoxon_and_bootstrap():
    x = np.arange(1, 11, dtype=float)
    # every difference positive, n = 10, no ties: exact two-sided p = 2 / 2^10
    assert wilcoxon_p(x + 1.0 * np.arange(1, 11), x) == pytest.approx(2 / 2**10)
    assert wilcoxon_p(x, x) == 1.0
    lo, hi = bootstrap_ci(np.ones(20) * 3.0)
    assert lo == hi == 3.0
    lo, hi = bootstrap_ci(np.random.default_rng(0).normal(1.0, 0.1, 200))
    assert lo < 1.0 < hi and hi - lo < 0.1
    assert relative_change(0.8, 1.0) == pytest.approx(-20.0)
    assert math.isnan(relative_change(1.0, 0.0))


# ---- suite and perception -----------------------------------------------------------------------


def test_suite_default_size_and_splits():
    suite = build_suite()
    assert len(suite) == len(FAMILIES) * len(VISIBILITY) * SEEDS_PER_CELL == 6 * 4 * 9
    assert len({s.id for s in suite}) == 216
    assert {s.family for s in suite} == set(FAMILIES)
    assert {s.visibility for s in suite} == set(VISIBILITY)
    cal = build_suite(split="calibration")
    assert not {s.seed for s in suite} & {s.seed for s in cal}
    # a scenario's seed does not depend on the subset asked for
    sub = build_suite(families=("merge",), levels=("poor",))
    full = {s.id: s.seed for s in suite}
    assert all(full[s.id] == s.seed for s in sub)
    assert build_suite(base_seed=7)[0].seed == suite[0].seed + 7
    with pytest.raises(ValueError, match="unknown family"):
        build_suite(families=("moon",))


def test_parse_names_and_the_scripts_suite_options():
    import argparse

    from agents.study.suite_args import add_suite_arguments, suite_from_args

    assert parse_names("merge,,poor", ("merge", "poor"), "name") == ("merge", "poor")
    assert parse_names("", ("merge",), "family") is None and parse_names(None, ("merge",), "family") is None
    with pytest.raises(ValueError, match="unknown family 'moon'; known: merge"):
        parse_names("merge,moon", ("merge",), "family")
    ap = argparse.ArgumentParser(prog="x")
    add_suite_arguments(ap, families="merge", split="calibration", seeds_per_cell=2)
    got = suite_from_args(ap, ap.parse_args(["--levels", "poor"]))
    assert got == build_suite(0, 2, ("merge",), ("poor",), "calibration")
    for bad in (["--families", "moon"], ["--levels", "fog"], ["--seeds-per-cell", "0"]):
        with pytest.raises(SystemExit) as e:
            suite_from_args(ap, ap.parse_args(bad))
        assert e.value.code == 2


def test_perception_degrades_policy_and_shield_alike():
    env = DegradedPerception(gym.make("highway-fast-v0"), "very_poor", seed=0)
    obs, _ = env.reset(seed=1)
    truth = gym.make("highway-fast-v0")
    obs_truth, _ = truth.reset(seed=1)
    assert not np.array_equal(obs, obs_truth)
    scene = perceived_scene(env)
    assert len(scene.objects) == len(env.ghosts) < len(highway_scene(env).objects)
    ego = env.unwrapped.vehicle.position
    for g in env.ghosts:
        assert np.linalg.norm(g._real.position - ego) <= VISIBILITY["very_poor"].range_m
    # the policy sees exactly the perceived vehicles: its rows are the ghosts that highway-env's
    # own observation query returns (same distance, side and count rules), no more, no fewer
    for level in ("very_poor", "poor"):
        env = DegradedPerception(gym.make("highway-fast-v0"), level, seed=0)
        for seed in range(4):
            obs, _ = env.reset(seed=seed)
            u = env.unwrapped
            ot = u.observation_type
            query = u.road.close_objects_to(
                u.vehicle,
                u.PERCEPTION_DISTANCE,
                count=None,
                see_behind=ot.see_behind,
                sort=ot.order == "sorted",
                vehicles_only=not ot.include_obstacles,
            )
            seen = {id(getattr(g, "_real", g)) for g in env.ghosts}
            perceived = [o for o in query if id(o) in seen]
            rows = ot.vehicles_count - 1
            assert int(obs[1:, 0].sum()) == min(len(perceived), rows), (level, seed)
            assert len(perceived) < min(len(query), rows)  # degraded: fewer than the truth shows
    good = DegradedPerception(gym.make("highway-fast-v0"), "good", seed=0)
    obs_good, _ = good.reset(seed=1)
    np.testing.assert_array_equal(obs_good, obs_truth)
    with pytest.raises(ValueError, match="unknown visibility"):
        DegradedPerception(gym.make("highway-fast-v0"), "foggy")


def test_perception_same_seed_same_noise():
    def first_obs():
        env = DegradedPerception(gym.make("highway-fast-v0"), "poor", seed=5)
        obs, _ = env.reset(seed=2)
        return obs

    np.testing.assert_array_equal(first_obs(), first_obs())


# ---- end-to-end: train, evaluate, report --------------------------------------------------------


def cli(*args, timeout=600):
    return run_cli(*args, timeout=timeout)


def train_tiny(tmp_path, variant, seed, steps, n_steps):
    """Write a tiny training config and train it; returns (config path, run dir)."""
    cfg = tmp_path / f"{variant}.yaml"
    cfg.write_text(
        f"name: {variant}\nenv_id: highway-fast-v0\nvariant: {variant}\nseed: {seed}\n"
        f"total_timesteps: {steps}\ncheckpoint_every: {n_steps}\n"
        f"ppo: {{n_steps: {n_steps}, batch_size: 16, n_epochs: 1, net_arch: [16]}}\n"
    )
    out = tmp_path / "run"
    r = cli("train", str(cfg), "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    return cfg, out


@pytest.mark.slow
def test_train_tiny_and_resume(tmp_path):
    cfg, out = train_tiny(tmp_path, "shield", seed=3, steps=64, n_steps=32)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["steps"] >= 64 and manifest["variant"] == "shield" and manifest["seed"] == 3
    assert (out / "policy.pth").exists()
    assert list((out / "tb").rglob("events.out.tfevents*"))
    # resume: a longer run starts from the newest checkpoint
    r = cli("train", str(cfg), "--out", str(out), "--steps", "96", "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "resuming from" in r.stdout
    assert json.loads((out / "manifest.json").read_text())["steps"] >= 96


@pytest.mark.slow
def test_plain_training_logs_safety_scalars(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _, out = train_tiny(tmp_path, "plain", seed=1, steps=96, n_steps=48)
    ea = EventAccumulator(str(next((out / "tb").iterdir())))
    ea.Reload()
    tags = ea.Tags()["scalars"]
    assert "safety/collision_rate" in tags and "safety/cri_mean" in tags


def test_train_config_rejects_unknown_keys(tmp_path):
    from agents.train.ppo import load_train_config
    from shield.wrappers.config import ConfigError

    cfg = tmp_path / "bad.yaml"
    cfg.write_text("name: x\nlearning_rat: 0.1\n")
    with pytest.raises(ConfigError, match="learning_rat"):
        load_train_config(cfg)
    cfg.write_text("name: x\nppo: {n_stepz: 3}\n")
    with pytest.raises(ConfigError, match="n_stepz"):
        load_train_config(cfg)
    cfg.write_text("name: x\ncri: {shield: {side_blok: 1}}\n")
    with pytest.raises(ConfigError, match="side_blok"):
        load_train_config(cfg)


def test_shipped_configs_load():
    from agents.train.ppo import load_train_config
    from shield.filter.params import ShieldParams
    from shield.wrappers.config import load_shield_config

    for f in sorted((ROOT / "configs").glob("shield*.yaml")):
        load_shield_config(f)
    # the commented default config is the defaults, key for key
    assert load_shield_config(ROOT / "configs" / "shield.yaml").shield == ShieldParams()
    for f in sorted((ROOT / "configs").glob("train_*.yaml")):
        cfg = load_train_config(f)
        assert cfg.name == f.stem.replace("train_", "ppo_")


@pytest.mark.slow
def test_evaluate_resume_and_report(tmp_path):
    run = tmp_path / "eval"
    args = [
        "evaluate",
        "--families",
        "highway",
        "--seeds-per-cell",
        "1",
        "--conditions",
        "baseline,cri_paper",
        "--run-dir",
        str(run),
        "--no-progress",
        "--jobs",
        "1",
    ]
    r = cli(*args)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = list(csv.DictReader(open(run / "episodes.csv")))
    assert len(rows) == 4 * 2  # 4 visibility levels x 1 seed x 2 conditions
    assert all(row["status"] == "ok" for row in rows), [row["error"] for row in rows]
    settings = json.loads((run / "settings.json").read_text())
    assert settings["conditions"] == ["baseline", "cri_paper"] and settings["n_scenarios"] == 4
    assert set(settings["models"]) == {"ppo_plain_highway"}
    # resume: nothing left to run, no duplicates
    r = cli(*args)
    assert r.returncode == 0
    assert "8 episodes done, retrying 0 that failed, 0 to run" in r.stdout
    assert len(list(csv.DictReader(open(run / "episodes.csv")))) == 8
    report = (run / "report.md").read_text()
    assert "baseline_ALL" in report and "cri_paper_ALL" in report
    assert (run / "figures" / "per_family.png").exists()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["n_all"] == 4
    r = cli("report", str(run))
    assert r.returncode == 0 and "CpR" in r.stdout
    # other settings into the same folder: one line naming the difference, nothing written
    before = (run / "episodes.csv").read_bytes(), (run / "run.json").read_bytes()
    r = cli(*[a if a != "baseline,cri_paper" else "baseline" for a in args])
    one_error_line(r, "conditions", "baseline,cri_paper", "--new")
    assert ((run / "episodes.csv").read_bytes(), (run / "run.json").read_bytes()) == before
    # an episode that errored is run again on resume, and the CLI says so
    part = run / "parts" / "highway_good.csv"
    lines = part.read_text().splitlines()
    head, first = lines[0].split(","), lines[1].split(",")
    first[head.index("status")], first[head.index("error")] = "error", "RuntimeError: injected"
    part.write_text("\n".join([lines[0], ",".join(first), *lines[2:]]) + "\n")
    r = cli(*args)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "7 episodes done, retrying 1 that failed, 1 to run" in r.stdout
    rows = list(csv.DictReader(open(run / "episodes.csv")))
    assert len(rows) == 8 and all(row["status"] == "ok" for row in rows)
    assert len(json.loads((run / "run.json").read_text())["resumed"]) == 2
    # --new: the old folder is moved aside whole, the new run starts afresh
    r = cli(*[a if a != "baseline,cri_paper" else "baseline" for a in args], "--new")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "moved the old run folder" in r.stdout
    assert len(list(csv.DictReader(open(run / "episodes.csv")))) == 4
    (old,) = tmp_path.glob("eval.old-*")
    assert len(list(csv.DictReader(open(old / "episodes.csv")))) == 8


# ---- run folders: settings fingerprint, validation before writing, retries ----------------------


@pytest.fixture
def defaults_yaml(tmp_path):
    path = tmp_path / "defaults.yaml"
    path.write_text("{}\n")  # every shield setting at its default
    return path


def _row(scn, cond, status):
    from agents.study.rows import EpisodeRow

    return EpisodeRow(scn.id, scn.family, scn.visibility, scn.seed, cond, status=status)


def _append_row(path, row):
    from agents.study.rows import append_rows

    append_rows(path, [row])


def test_plan_counts_done_and_retries_errors(tmp_path, defaults_yaml):
    from agents.study.plan import plan_run
    from agents.study.rows import merge_rows, read_rows
    from agents.study.runs import write_settings

    run = tmp_path / "run"
    scns = build_suite(0, 1, ("highway",))
    plan = plan_run(run, scns, ["baseline", "cri_paper"], shield_config=defaults_yaml)
    assert (plan.action, plan.done, plan.retry, plan.pending) == ("fresh", 0, 0, 8)
    assert not run.exists()  # planning writes nothing
    write_settings(run, plan.settings)
    part = run / "parts" / "highway_good.csv"
    part.parent.mkdir()
    _append_row(part, _row(scns[0], "baseline", "ok"))
    _append_row(part, _row(scns[0], "cri_paper", "error"))
    plan = plan_run(run, scns, ["cri_paper", "baseline"], shield_config=defaults_yaml)
    assert (plan.action, plan.done, plan.retry, plan.pending) == ("resume", 1, 1, 7)
    jobs = [(j.scenario.seed, j.condition) for t in plan.tasks for j in t.jobs]
    assert (scns[0].seed, "cri_paper") in jobs and (scns[0].seed, "baseline") not in jobs
    assert "retrying 1 that failed" in plan.describe()
    # the retried episode's new row supersedes the error in episodes.csv
    _append_row(part, _row(scns[0], "cri_paper", "ok"))
    merge_rows(run)
    assert len(read_rows(run)) == 3
    merged = list(csv.DictReader(open(run / "episodes.csv")))
    assert [r["status"] for r in merged] == ["ok", "ok"]
    plan = plan_run(run, scns, ["baseline", "cri_paper"], shield_config=defaults_yaml)
    assert (plan.done, plan.retry, plan.pending) == (2, 0, 6)


def _copy_models(src, dst, names):
    import shutil

    for n in names:
        shutil.copytree(src / n, dst / n)
    return dst


@pytest.mark.parametrize(
    "change", ["conditions", "definition", "shield", "scenarios", "models", "suite", "copy"]
)
def test_other_settings_are_refused(tmp_path, defaults_yaml, change, monkeypatch):
    from agents.study.plan import plan_run
    from agents.study.runs import SettingsMismatch, write_settings

    models = _copy_models(ROOT / "models", tmp_path / "models", ["ppo_plain_highway"])
    run = tmp_path / "run"
    scns = build_suite(0, 1, ("highway",))
    suite = {"seeds_per_cell": 1}
    kw = {"models": models, "shield_config": defaults_yaml, "suite": suite}
    write_settings(run, plan_run(run, scns, ["baseline"], **kw).settings)
    conds = ["baseline"]
    if change == "conditions":
        conds, named = ["baseline", "authority"], "conditions: the folder's rows have baseline, this command"
    elif change == "definition":  # the code redefines a condition under the same name
        import dataclasses

        from agents.study import conditions

        redefined = dataclasses.replace(conditions.CONDITIONS["baseline"], extended_speeds=True)
        monkeypatch.setitem(conditions.CONDITIONS, "baseline", redefined)
        named = "conditions: baseline is defined differently"
    elif change == "shield":
        other = tmp_path / "other.yaml"
        other.write_text("shield:\n  decay: 0.5\n")
        kw["shield_config"], named = other, "shield config"
    elif change == "scenarios":
        scns, named = build_suite(0, 1, ("highway",), split="calibration"), "scenarios"
    elif change == "models":
        manifest = models / "ppo_plain_highway" / "manifest.json"
        manifest.write_text(manifest.read_text() + " ")
        named = "models: ppo_plain_highway is not the policy"
    elif change == "suite":
        kw["suite"], named = {"seeds_per_cell": 2}, "seeds_per_cell: the folder's rows have 1, this command 2"
    else:  # the same models in another folder: the same settings
        kw["models"] = _copy_models(ROOT / "models", tmp_path / "models2", ["ppo_plain_highway"])
        assert plan_run(run, scns, conds, **kw).action == "resume"
        return
    with pytest.raises(SettingsMismatch, match="--new") as info:
        plan_run(run, scns, conds, **kw)
    assert named in str(info.value) and "\n" not in str(info.value)
    assert plan_run(run, scns, conds, new=True, **kw).action == "replace"


def test_rows_without_settings_are_refused(tmp_path, defaults_yaml):
    from agents.study.plan import plan_run
    from agents.study.runs import SettingsMismatch, move_aside

    run = tmp_path / "run"
    scns = build_suite(0, 1, ("highway",))
    (run / "parts").mkdir(parents=True)
    _append_row(run / "parts" / "highway_good.csv", _row(scns[0], "baseline", "ok"))
    with pytest.raises(SettingsMismatch, match="without a settings.json"):
        plan_run(run, scns, ["baseline"], shield_config=defaults_yaml)
    moved = move_aside(run)
    assert not run.exists() and (moved / "parts" / "highway_good.csv").exists()
    assert moved.name.startswith("run.old-")
    assert move_aside(_mk(run)) != moved  # the same second: a new name, nothing overwritten


def _mk(path):
    path.mkdir()
    return path


def test_validation_before_anything_is_written(tmp_path, defaults_yaml):
    from agents.study.plan import plan_run
    from shield.wrappers.config import ConfigError

    run = tmp_path / "run"
    bad = tmp_path / "bad.yaml"
    bad.write_text("shield:\n  decey: 0.7\n")
    scns = build_suite(0, 1, ("highway",))
    with pytest.raises(ConfigError, match="decey"):
        plan_run(run, scns, ["baseline"], shield_config=bad)
    with pytest.raises(ValueError, match="no policy weights ppo_observation_highway"):
        plan_run(run, scns, ["trained_obs"], models=_mk(tmp_path / "m"), shield_config=defaults_yaml)
    with pytest.raises(ValueError, match="no scenario"):
        plan_run(run, [], ["baseline"], shield_config=defaults_yaml)
    with pytest.raises(ValueError, match="no condition"):
        plan_run(run, scns, [], shield_config=defaults_yaml)
    assert not run.exists()


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    from agents.fsutil import atomic_path, atomic_write_text

    path = atomic_write_text(tmp_path / "sub" / "a.json", "old")
    assert path.read_text() == "old"
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert path.read_text() == "old" and not tmp.exists()
    assert sorted(p.name for p in path.parent.iterdir()) == ["a.json"]
    atomic_write_text(path, "new")
    assert path.read_text() == "new"


def test_failing_episode_is_recorded(tmp_path):
    from agents.study.plan import Job, WorkUnit
    from agents.study.workers import run_unit
    from envs.suite import Scenario
    from shield.wrappers.config import load_shield_config

    unit = WorkUnit(
        "highway",
        "good",
        (Job(Scenario("highway", "good", 0), "baseline"),),
        run_dir=tmp_path / "eval",
        models=tmp_path / "no_models",
        shield_config=load_shield_config(ROOT / "configs/shield.yaml"),
    )
    out = run_unit(unit)
    assert out.traces == () and len(out.rows) == 1
    row = out.rows[0]
    assert row.status == "error" and "no policy weights" in row.error
    assert row.scenario_id == "highway/good/0" and row.condition == "baseline"
    assert not (tmp_path / "eval").exists()  # a unit writes nothing: the driver does


def test_evaluate_rejects_unknown_condition(tmp_path):
    from agents.study.evaluate import evaluate

    with pytest.raises(ValueError, match="unknown condition 'nope'"):
        evaluate(tmp_path / "x", build_suite(seeds_per_cell=1)[:1], ["nope"])


def test_cli_bad_input_is_one_clear_line(tmp_path):
    r = cli("evaluate", "--families", "moon", "--run-dir", str(tmp_path / "x"), "--no-progress")
    assert r.returncode == 2 and "unknown family 'moon'" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nvariant: sideways\n")
    r = cli("train", str(bad))
    assert r.returncode == 2 and "variant" in r.stderr and "Traceback" not in r.stderr


_RESTORE_CHECK = """
import gymnasium as gym
from highway_env.vehicle.behavior import IDMVehicle
from envs.highway.patches import restore_vehicle_classes

restore_vehicle_classes()  # the first call, before any env: the import-time values
before = IDMVehicle.DISTANCE_WANTED, IDMVehicle.COMFORT_ACC_MAX, IDMVehicle.COMFORT_ACC_MIN
env = gym.make("intersection-v0")
env.reset(seed=0)
env.close()
changed = IDMVehicle.DISTANCE_WANTED, IDMVehicle.COMFORT_ACC_MAX, IDMVehicle.COMFORT_ACC_MIN
IDMVehicle.NEW_CONSTANT = 1
n = restore_vehicle_classes()
after = IDMVehicle.DISTANCE_WANTED, IDMVehicle.COMFORT_ACC_MAX, IDMVehicle.COMFORT_ACC_MIN
print(changed != before, n >= 3, after == before, hasattr(IDMVehicle, "NEW_CONSTANT"),
      restore_vehicle_classes())
"""


def test_vehicle_class_constants_are_restored_between_episodes():
    # intersection-v0 writes IDMVehicle class attributes for the whole process (a fresh process
    # here: the snapshot is taken at the first call, as in a worker)
    r = run_python("-c", _RESTORE_CHECK)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["True", "True", "True", "False", "0"]


def test_an_episode_row_does_not_depend_on_what_the_worker_ran_before(tmp_path):
    # a highway episode after an intersection episode in the same process == alone in a new one

    def script(jobs):
        return (
            "import json\nfrom pathlib import Path\nfrom agents.study.plan import Job, WorkUnit\n"
            "from agents.study.workers import run_unit\nfrom envs.suite import Scenario\n"
            "from shield.wrappers.config import load_shield_config\n"
            f"jobs = tuple(Job(Scenario(*s), c) for s, c in {jobs!r})\n"
            f"unit = WorkUnit('highway', 'good', jobs, Path({str(tmp_path)!r}), "
            f"Path({str(ROOT / 'models')!r}), "
            f"load_shield_config({str(ROOT / 'configs/shield.yaml')!r}))\n"
            "print(json.dumps(run_unit(unit).rows[-1].cells()))\n"
        )

    hw = (("highway", "good", 3), "cri_paper")
    it = (("intersection", "good", 3), "baseline")

    def last_row(jobs):  # in a fresh process, as a worker
        r = run_python("-c", script(jobs))
        assert r.returncode == 0, r.stderr[-2000:]
        return json.loads(r.stdout.strip().splitlines()[-1])

    after, alone = last_row([it, hw]), last_row([hw])
    keep = [k for k in alone if k != "wall_s"]
    assert {k: after[k] for k in keep} == {k: alone[k] for k in keep}


class _CrashAt(gym.Env):
    """A one-dimensional stub whose step ``crash_at`` (1-based) reports a crash, reward 1 a step."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, crash_at: int) -> None:
        self.crash_at, self.steps = crash_at, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.steps = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.steps += 1
        crashed = self.steps == self.crash_at
        return np.zeros(1, np.float32), 1.0, crashed, False, {"crashed": crashed}


def test_collision_penalty_only_on_the_crash_step():
    from agents.train.rewards import CollisionPenalty

    env = CollisionPenalty(_CrashAt(crash_at=3), penalty=5.0)
    env.reset(seed=0)
    rewards = [env.step(0)[1] for _ in range(3)]
    assert rewards == [1.0, 1.0, -4.0]
    assert CollisionPenalty(_CrashAt(1), penalty=0).step(0)[1] == 1.0
    for bad in (-1.0, float("nan"), "5"):
        with pytest.raises(ValueError, match="CollisionPenalty.penalty"):
            CollisionPenalty(_CrashAt(1), penalty=bad)


def test_train_config_collision_penalty(tmp_path):
    from agents.train.ppo import _training_env, load_train_config
    from agents.train.rewards import CollisionPenalty
    from shield.wrappers.chain import find_wrapper
    from shield.wrappers.config import ConfigError

    cfg = tmp_path / "c.yaml"
    cfg.write_text("name: x\nenv_id: two-way-v0\ncollision_penalty: -2\n")
    with pytest.raises(ConfigError, match="collision_penalty"):
        load_train_config(cfg)
    for line, want in (("collision_penalty: 5\n", 5.0), ("", None)):  # set; the default: none
        cfg.write_text("name: x\nenv_id: two-way-v0\n" + line)
        venv = _training_env(load_train_config(cfg))
        try:
            found = find_wrapper(venv.envs[0], CollisionPenalty)
            assert (None if found is None else found.penalty) == want
        finally:
            venv.close()
