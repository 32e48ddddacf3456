"""Training sweeps (agents/train/sweep.py, ``cri-shield train CONFIG ... --seeds``)."""

from __future__ import annotations

import json
import pickle
from dataclasses import asdict, replace
from pathlib import Path

import pytest
from helpers import ROOT, one_error_line, run_cli

from agents.backends import LocalBackend, UnitOutcome
from agents.train.sweep import (
    RunStatus,
    SweepRun,
    TrainResult,
    finished_manifest,
    parse_seeds,
    plan_sweep,
    run_sweep,
    train_unit,
)
from shield.wrappers.config import ConfigError


def tiny_config(folder: Path, name: str = "tiny", seed: int = 0, env_id: str = "highway-fast-v0") -> Path:
    """A training config of 64 steps (two rollouts of 32) and a 16-unit network."""
    cfg = folder / f"{name}.yaml"
    cfg.write_text(
        f"name: {name}\nenv_id: {env_id}\nvariant: plain\nseed: {seed}\n"
        "total_timesteps: 64\ncheckpoint_every: 32\n"
        "ppo: {n_steps: 32, batch_size: 16, n_epochs: 1, net_arch: [16]}\n"
    )
    return cfg


def fake_manifest(run: SweepRun, steps: int | None = None, **config_changes) -> None:
    """Write what train() leaves in a finished run folder (manifest + a policy file)."""
    cfg = replace(run.cfg, **config_changes)
    run.out_dir.mkdir(parents=True, exist_ok=True)
    manifest = {
        "name": cfg.name,
        "config": asdict(cfg),
        "seed": cfg.seed,
        "steps": cfg.total_timesteps if steps is None else steps,
        "train_wall_s": 1.5,
    }
    (run.out_dir / "manifest.json").write_text(json.dumps(manifest, default=str))
    (run.out_dir / "policy.pth").write_bytes(b"weights of " + run.out_dir.name.encode())


# ---- seeds and planning (no training) ----------------------------------------------------------


def test_parse_seeds():
    assert parse_seeds("0,1,2") == (0, 1, 2)
    assert parse_seeds(" 7 , 3") == (7, 3)
    assert parse_seeds(str(2**32 - 1)) == (2**32 - 1,)


@pytest.mark.parametrize("text", ["", "0,x", "1.5", "-1", str(2**32), "0,,1"])
def test_parse_seeds_rejects_bad_lists(text):
    with pytest.raises(ValueError, match="--seeds") as exc:
        parse_seeds(text)
    assert repr(text) in str(exc.value) and "\n" not in str(exc.value)


def test_parse_seeds_rejects_duplicates():
    with pytest.raises(ValueError, match=r"--seeds: seed 1 given more than once in '1,2,1'"):
        parse_seeds("1,2,1")


def test_plan_with_seeds(tmp_path):
    a, b = tiny_config(tmp_path, "a", seed=5), tiny_config(tmp_path, "b")
    runs = plan_sweep([a, b], "0,1", tmp_path / "out")
    assert [(r.cfg.name, r.cfg.seed) for r in runs] == [("a", 0), ("a", 1), ("b", 0), ("b", 1)]
    assert runs[1].out_dir == tmp_path / "out" / "a" / "seed_1"
    assert runs[1].sweep_file == tmp_path / "out" / "a" / "sweep.json"
    assert [r.model_name for r in runs] == ["a_s0", "a_s1", "b_s0", "b_s1"]
    assert runs[0].cfg.total_timesteps == 64 and runs[0].config_path == a
    pickle.loads(pickle.dumps(runs))  # the units travel to worker processes
    (one,) = plan_sweep([a], [3], tmp_path / "out")
    # one seed given: still <name>_s<seed>, so --models-dir never replaces the config's own model
    assert one.model_name == "a_s3" and one.out_dir == tmp_path / "out" / "a" / "seed_3"


def test_plan_without_seeds_is_todays_layout(tmp_path):
    a = tiny_config(tmp_path, "a", seed=5)
    (run,) = plan_sweep([a], out_root=tmp_path / "out", total_timesteps=96)
    assert run.cfg.seed == 5 and run.cfg.total_timesteps == 96 and run.model_name == "a"
    assert run.out_dir == tmp_path / "out" / "a" and run.sweep_file == run.out_dir / "sweep.json"
    (run,) = plan_sweep([a], run_dir=tmp_path / "exactly_here")
    assert run.out_dir == tmp_path / "exactly_here"


def test_plan_rejects_bad_input_before_anything_runs(tmp_path):
    a = tiny_config(tmp_path, "a")
    copy = tmp_path / "sub"
    copy.mkdir()
    same_name = tiny_config(copy, "a")
    with pytest.raises(ValueError, match="would both train into"):
        plan_sweep([a, same_name], out_root=tmp_path / "out")
    with pytest.raises(ValueError, match="--out is the run folder of one config"):
        plan_sweep([a], [0, 1], run_dir=tmp_path / "x")
    with pytest.raises(ValueError, match="--steps: total_timesteps must be an integer >= 1"):
        plan_sweep([a], total_timesteps=0)
    with pytest.raises(ValueError, match="--seeds"):
        plan_sweep([a], [1, 1])
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nvariant: sideways\n")
    with pytest.raises(ConfigError, match="variant"):
        plan_sweep([a, bad])
    assert not (tmp_path / "out").exists() and not Path("runs/train/a").exists()


def test_plan_refuses_a_folder_trained_with_other_settings(tmp_path):
    a = tiny_config(tmp_path, "a")
    (run,) = plan_sweep([a], [0], tmp_path / "out")
    fake_manifest(run, seed=1)
    with pytest.raises(ValueError, match=r"seed_0 holds a run of other settings \(seed 1 there, 0 here\)"):
        plan_sweep([a], [0], tmp_path / "out")
    fake_manifest(run, ppo=replace(run.cfg.ppo, n_steps=64))
    with pytest.raises(ValueError, match="ppo.n_steps 64 there, 32 here"):
        plan_sweep([a], [0], tmp_path / "out")
    fake_manifest(run, total_timesteps=32)  # a shorter run of the same settings: resumable
    assert plan_sweep([a], [0], tmp_path / "out") == [run]


def test_finished_means_policy_manifest_and_the_same_total(tmp_path):
    (run,) = plan_sweep([tiny_config(tmp_path)], [0], tmp_path / "out")
    assert finished_manifest(run) is None
    fake_manifest(run)
    assert finished_manifest(run)["steps"] == 64
    fake_manifest(run, total_timesteps=32, steps=32)
    assert finished_manifest(run) is None
    fake_manifest(run)
    (run.out_dir / "policy.pth").unlink()
    assert finished_manifest(run) is None


def test_shipped_configs_form_one_sweep_into_the_shipped_model_folders():
    configs = sorted((ROOT / "configs").glob("train_*.yaml"))
    runs = plan_sweep(configs, out_root=ROOT / "no_such_root")
    shipped = sorted(p.parent.name for p in (ROOT / "models").glob("*/policy.pth"))
    # besides: the seed replicates of one config (cri-shield train CONFIG --seeds 1,2)
    replicates = {"ppo_reward_highway_s1", "ppo_reward_highway_s2"}
    assert replicates <= set(shipped)
    assert sorted(r.model_name for r in runs) == sorted(set(shipped) - replicates)
    assert len(runs) == len(configs)
    reward = ROOT / "configs" / "train_reward_highway.yaml"
    again = plan_sweep([reward], "1,2", out_root=ROOT / "no_such_root")
    assert {r.model_name for r in again} == replicates


# ---- the driver, with a backend that trains nothing --------------------------------------------


class ScriptedBackend:
    """A backend whose units 'finish' as scripted: unit 0 fails, the others return a result."""

    kind, workers = "scripted", 2

    def __init__(self) -> None:
        self.calls = []

    def run(self, fn, units, shared=None):
        self.calls.append((fn, list(units), shared))
        for i, (cfg, _out) in reversed(list(enumerate(units))):  # completion order != plan order
            if i == 0:
                yield UnitOutcome(i, error="RuntimeError: boom")
                continue
            manifest = {"steps": cfg.total_timesteps, "train_wall_s": 2.5, "seed": cfg.seed}
            files = {"policy.pth": f"w{cfg.seed}".encode(), "manifest.json": json.dumps(manifest).encode()}
            yield UnitOutcome(i, result=TrainResult(manifest=manifest, files=files))

    def close(self) -> None:
        pass


def test_driver_records_every_run_and_a_failure_stops_nothing(tmp_path):
    runs = plan_sweep([tiny_config(tmp_path)], "0,1,2", tmp_path / "out")
    fake_manifest(runs[2])  # seed 2 finished before: skipped, not sent
    backend, seen = ScriptedBackend(), []
    result = run_sweep(runs, backend, progress=True, models_dir=tmp_path / "models", on_done=seen.append)
    ((fn, units, shared),) = backend.calls
    assert fn is train_unit and shared is True
    assert units == [
        (runs[0].cfg, str(runs[0].out_dir.absolute())),
        (runs[1].cfg, str(runs[1].out_dir.absolute())),
    ]
    assert [o.run.cfg.seed for o in seen] == [2, 1, 0]  # as they finished
    assert [o.status for o in result.outcomes] == [RunStatus.ERROR, RunStatus.OK, RunStatus.OK]
    assert not result.ok and [o.run for o in result.failed] == [runs[0]]
    assert result.outcomes[2].skipped and result.outcomes[1].steps == 64
    assert result.failed[0].line() == f"failed tiny seed 0: RuntimeError: boom ({runs[0].out_dir})"
    sweep = json.loads((tmp_path / "out" / "tiny" / "sweep.json").read_text())
    assert result.sweep_files == (tmp_path / "out" / "tiny" / "sweep.json",)
    assert [
        (e["seed"], e["status"], e["error"], e["steps"], e["train_wall_s"], e["skipped"])
        for e in sweep["runs"]
    ] == [
        (0, "error", "RuntimeError: boom", None, None, False),
        (1, "ok", None, 64, 2.5, False),
        (2, "ok", None, 64, 1.5, True),
    ]
    models = tmp_path / "models"
    assert sorted(p.name for p in models.iterdir()) == ["tiny_s1", "tiny_s2"]  # ok runs only
    assert (models / "tiny_s1" / "policy.pth").read_bytes() == b"w1"
    assert (models / "tiny_s2" / "policy.pth").read_bytes() == b"weights of seed_2"


def test_sweep_json_keeps_seeds_of_an_earlier_sweep(tmp_path):
    cfg = tiny_config(tmp_path)
    first = plan_sweep([cfg], "5", tmp_path / "out")
    fake_manifest(first[0])
    run_sweep(first, ScriptedBackend())
    run_sweep(plan_sweep([cfg], "1", tmp_path / "out"), ScriptedBackend())  # seed 1 fails
    sweep = json.loads((tmp_path / "out" / "tiny" / "sweep.json").read_text())
    assert [(e["seed"], e["status"]) for e in sweep["runs"]] == [(1, "error"), (5, "ok")]


# ---- real (tiny) trainings ---------------------------------------------------------------------


def _weights(folder: Path) -> list:
    from agents.train.ppo import load_policy

    return list(load_policy(folder).state_dict().values())


def _manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


@pytest.mark.slow
def test_two_seeds_in_parallel_then_rerun_skips_then_resumes(tmp_path):
    cfg, out, models = tiny_config(tmp_path), tmp_path / "out", tmp_path / "models"
    args = ("train", str(cfg), "--seeds", "0,1", "--out", str(out), "--jobs", "2", "--no-progress")
    r = run_cli(*args, "--models-dir", str(models), timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "2 worker(s)" in r.stdout and r.stdout.count("ok tiny seed") == 2
    s0, s1 = out / "tiny" / "seed_0", out / "tiny" / "seed_1"
    m0, m1 = _manifest(s0), _manifest(s1)
    assert (m0["seed"], m1["seed"]) == (0, 1) and m0["name"] == m1["name"] == "tiny"
    assert m0["steps"] == m1["steps"] == 64
    w0, w1 = _weights(s0), _weights(s1)
    assert any(not (a == b).all() for a, b in zip(w0, w1, strict=True))  # other seed, other policy
    assert _manifest(models / "tiny_s1") == m1 and (models / "tiny_s0" / "policy.pth").exists()
    sweep = json.loads((out / "tiny" / "sweep.json").read_text())
    assert [(e["seed"], e["status"], e["steps"]) for e in sweep["runs"]] == [(0, "ok", 64), (1, "ok", 64)]

    mtime = (s0 / "policy.pth").stat().st_mtime_ns
    r = run_cli(*args, timeout=600)  # the same command: nothing to do
    assert r.returncode == 0 and r.stdout.count("skipped (already trained) tiny seed") == 2, r.stderr
    assert (s0 / "policy.pth").stat().st_mtime_ns == mtime and "resuming" not in r.stdout

    r = run_cli(*args, "--steps", "96", timeout=600)  # longer: both resume from their checkpoints
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.count("resuming from") == 2
    assert _manifest(s0)["steps"] == _manifest(s1)["steps"] == 96


@pytest.mark.slow
def test_a_failing_run_does_not_stop_the_others(tmp_path):
    good, broken = tiny_config(tmp_path), tiny_config(tmp_path, "broken", env_id="highway-nope-v0")
    out, models = tmp_path / "out", tmp_path / "models"
    r = run_cli(
        "train",
        str(broken),
        str(good),
        "--out",
        str(out),
        "--models-dir",
        str(models),
        "--no-progress",
        timeout=600,
    )
    assert r.returncode == 1, r.stderr[-3000:]
    failed = [ln for ln in r.stderr.splitlines() if ln.startswith("failed")]
    assert len(failed) == 1 and failed[0].startswith("failed broken seed 0: NameNotFound")
    assert "ok tiny seed 0" in r.stdout and "1 ok, 1 failed" in r.stdout
    assert _manifest(models / "tiny")["steps"] == 64 and not (models / "broken").exists()
    entry = json.loads((out / "broken" / "sweep.json").read_text())["runs"][0]
    assert entry["status"] == "error" and "highway-nope" in entry["error"]


@pytest.mark.slow
def test_two_seeds_on_ray(tmp_path):
    pytest.importorskip("ray")
    from agents.backends import RayBackend

    runs = plan_sweep([tiny_config(tmp_path)], "0,1", tmp_path / "out")
    backend = RayBackend(workers=2)
    try:
        result = run_sweep(runs, backend)
    finally:
        backend.close()
    assert result.ok and [o.steps for o in result.outcomes] == [64, 64]
    assert [_manifest(r.out_dir)["seed"] for r in runs] == [0, 1]


def test_local_backend_sweep_of_finished_runs_starts_no_worker(tmp_path):
    runs = plan_sweep([tiny_config(tmp_path)], "0,1", tmp_path / "out")
    for run in runs:
        fake_manifest(run)
    backend = LocalBackend(2)
    result = run_sweep(runs, backend)
    assert result.ok and all(o.skipped for o in result.outcomes) and backend._pool is None


# ---- the command line --------------------------------------------------------------------------


@pytest.mark.parametrize(("seeds", "needle"), [("0,x", "'0,x'"), ("2,2", "seed 2 given more than once")])
def test_cli_bad_seeds_is_one_line_exit_2(tmp_path, seeds, needle):
    r = run_cli("train", str(tiny_config(tmp_path)), "--seeds", seeds, "--out", str(tmp_path / "out"))
    one_error_line(r, "--seeds", needle)
    assert not (tmp_path / "out").exists()


def test_cli_bad_jobs_and_a_missing_config_are_one_line(tmp_path):
    cfg = tiny_config(tmp_path)
    one_error_line(run_cli("train", str(cfg), "--jobs", "0"), "--jobs", "0")
    one_error_line(run_cli("train", str(cfg), str(tmp_path / "nope.yaml")), "nope.yaml", "cannot read")
