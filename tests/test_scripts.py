"""Tiny subprocess smoke runs of every script in scripts/."""

import csv
import importlib.util
import os

import numpy as np
import pytest
from helpers import ROOT, run, run_cli, run_ok, run_python

MODELS = sorted(p.parent.name for p in (ROOT / "models").glob("*/policy.pth"))
#: the highway-env policies (record_video on the SUMO policies, which need the [sumo] extra and
#: libsumo's one simulation per process, is tested in tests/test_sumo.py)
HIGHWAY_MODELS = [m for m in MODELS if not m.startswith("ppo_sumo")]


def test_bench_cri():
    out = run_ok("scripts/bench_cri.py", "--repeats", "20", "--batch", "16")
    assert "objects" in out and "M objects/s" in out
    assert len([ln for ln in out.splitlines() if ln.strip().split(" ")[0] in ("1", "10", "50", "200")]) == 4


def test_bench_wrapper():
    pytest.importorskip("numba", reason="the benchmark compares the [fast] extra's kernel")
    import re

    number = r"-?\d+\.\d+"
    component_rows = (
        "scene extraction",
        "track memory update",
        "assessment (shield.cri.assess)",
        "assessment, 10 nearest objects",
        "decision (decider.decide)",
        "adaptation (frame hook's clip work)",
        "per tick: sum of the medians above",
        "per tick in situ",
        "per step, once",
    )
    out = run_ok("scripts/bench_wrapper.py", "--quick", timeout=300)
    lines = [ln.strip() for ln in out.splitlines()]
    for env_id, frames in (("highway-fast-v0", 5), ("highway-v0", 15)):
        assert f"== {env_id}: {frames} simulation frames (control ticks) per step" in out
    for label in component_rows:  # one row per env, a numba and a numpy figure in each
        rows = [ln for ln in lines if ln.startswith(label)]
        assert len(rows) == 2, (label, out)
        for ln in rows:
            values = [float(x) for x in re.findall(number, ln[len(label) :])]
            assert len(values) >= 2 and all(np.isfinite(v) and v > 0 for v in values), ln
    for backend in ("numba", "numpy"):  # overhead of the full stack: min / median / max, per env
        pattern = rf"overhead {backend}: ({number}) / ({number}) / ({number}) %"
        rows = [m for m in (re.match(pattern, ln) for ln in lines) if m]
        assert len(rows) == 2, out
        for m in rows:
            lo, med, hi = (float(x) for x in m.groups())
            assert np.isfinite([lo, med, hi]).all() and lo <= med <= hi
    assert "<= 40 us" in out and "<= 2 % (at most 5 %)" in out and "<= 5 %" in out  # the targets


def _gif_frames(path):
    import imageio.v2 as imageio

    return imageio.mimread(path)


def test_record_video(tmp_path):
    out = run_ok("scripts/record_video.py", "--max-steps", "3", "--out", str(tmp_path / "v.gif"))
    assert "3 frames" in out
    frames = _gif_frames(tmp_path / "v.gif")
    assert len(frames) == 3


def _record_with_model(tmp_path, name):
    gif = tmp_path / f"{name}.gif"
    args = ("--model", f"models/{name}", "--max-steps", "2", "--out", str(gif))
    out = run_ok("scripts/record_video.py", *args)
    assert f"wrote {gif}" in out and "unshielded crashed=" in out
    frames = _gif_frames(gif)
    assert 1 <= len(frames) <= 2
    h, w = frames[0].shape[:2]
    assert w % 2 == 0 and h > 22  # two panels (and a 6 px gap), under a label band


def test_record_video_with_a_shipped_model(tmp_path):
    # the policy gets the (5, 5) observation it was trained on, not a flattened one
    _record_with_model(tmp_path, "ppo_plain_highway")


@pytest.mark.slow
@pytest.mark.parametrize("name", HIGHWAY_MODELS)
def test_record_video_every_shipped_model(tmp_path, name):
    _record_with_model(tmp_path, name)


def test_record_video_bad_model_is_one_line(tmp_path):
    r = run_python("scripts/record_video.py", "--model", str(tmp_path), "--out", str(tmp_path / "v.gif"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "manifest.json" in r.stderr


def _script(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_record_video_labels_and_crash_frame():
    rv = _script("record_video")
    frame = np.full((40, 120, 3), 100, np.uint8)
    ok = rv.annotate(frame, "unshielded", crashed=False)
    hit = rv.annotate(frame, "unshielded", crashed=True)
    assert ok.shape == hit.shape == (40 + rv.BAND, 120, 3)
    assert (ok[: rv.BAND] > 0).any()  # the label is drawn in the band
    np.testing.assert_array_equal(ok[rv.BAND :], frame)  # the picture itself is untouched
    assert tuple(hit[-1, 60]) == rv.CRASH_RED and tuple(hit[30, 0]) == rv.CRASH_RED  # red border
    assert tuple(ok[-1, 60]) == (100, 100, 100)
    both = rv.side_by_side([ok], [hit, hit])
    assert len(both) == 2 and both[0].shape == (40 + rv.BAND, 2 * 120 + 6, 3)


@pytest.mark.slow
def test_calibrate(tmp_path):
    out = run_ok(
        "scripts/calibrate.py",
        "--families",
        "highway",
        "--seeds-per-cell",
        "1",
        "--conditions",
        "cri_paper",
        "--grid",
        '{"decay": [0.6]}',
        "--out",
        str(tmp_path / "cal"),
        "--jobs",
        "1",
    )
    rows = [ln.split() for ln in out.splitlines() if ln.startswith(("(unshielded)", "decay=0.6"))]
    assert [r[:3] for r in rows] == [["(unshielded)", "baseline", "4"], ["decay=0.6", "cri_paper", "4"]]
    assert (tmp_path / "cal" / "baseline" / "settings.json").exists()
    assert (tmp_path / "cal" / "decay=0.6" / "settings.json").exists()


def test_calibrate_bad_grid_is_one_line_before_any_run(tmp_path):
    args = ("--grid", '{"decey": [1]}', "--out", str(tmp_path / "cal"))
    r = run_python("scripts/calibrate.py", *args)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "decey" in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "cal").exists()


def test_cli_rollout():
    r = run_cli("rollout", "--steps", "3", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "CRI" in r.stdout and len(r.stdout.strip().splitlines()) >= 4


def _repo_copy(tmp_path):
    """A folder with the training script and configs only: no .venv, no models, no runs."""
    import shutil

    fake = tmp_path / "repo"
    (fake / "scripts").mkdir(parents=True)
    shutil.copy(ROOT / "scripts" / "train_all.sh", fake / "scripts")
    shutil.copytree(ROOT / "configs", fake / "configs")
    return fake


def _train_all(fake, *args, **env):
    path = {"PATH": os.environ.get("PATH", "/usr/bin:/bin")}  # no VIRTUAL_ENV, no CLI
    return run(
        ["bash", str(fake / "scripts" / "train_all.sh"), *args],
        env={**path, **env},
        inherit_env=False,
        cwd=fake.parent,
        timeout=60,
    )


def test_train_all_without_the_venv_fails_loudly(tmp_path):
    fake = _repo_copy(tmp_path)
    r = _train_all(fake)
    assert r.returncode == 1 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and ".venv/bin/cri-shield" in r.stderr
    assert not (fake / "runs").exists() and not (fake / "models").exists()


def test_train_all_dry_run_is_one_sweep_of_every_config():
    r = run(["bash", "scripts/train_all.sh", "--dry-run"], timeout=60)
    assert r.returncode == 0, r.stderr
    configs = sorted(f"configs/{p.name}" for p in (ROOT / "configs").glob("train_*.yaml"))
    (line,) = r.stdout.strip().splitlines()
    words = line.split()
    assert words[:2] == [".venv/bin/cri-shield", "train"] and len(configs) >= 8
    assert sorted(w for w in words if w.startswith("configs/")) == configs
    assert "--jobs 2" in line and "--models-dir models" in line and "--no-progress" in line


def test_train_all_runs_the_sweep_and_passes_its_exit_status(tmp_path):
    fake = _repo_copy(tmp_path)
    cli = tmp_path / "fake-cli"  # records its arguments, reports one failed run, exits 1
    cli.write_text(
        '#!/usr/bin/env bash\necho "$@" > "$0.args"\necho "failed ppo_x seed 0: boom" >&2\nexit 1\n'
    )
    cli.chmod(0o755)
    r = _train_all(fake, CLI=str(cli))
    assert r.returncode == 1 and "failed ppo_x seed 0: boom" in r.stderr
    args = (tmp_path / "fake-cli.args").read_text().split()
    n = len(list((fake / "configs").glob("train_*.yaml")))
    assert args[0] == "train" and sum(a.startswith("configs/train_") for a in args) == n
    assert args[-5:] == ["--jobs", "2", "--models-dir", "models", "--no-progress"]


@pytest.mark.slow
def test_bench_scale(tmp_path):
    pytest.importorskip("ray")
    import json

    out = run_ok(
        "scripts/bench_scale.py",
        "--families",
        "highway",
        "--seeds-per-cell",
        "1",
        "--conditions",
        "baseline",
        "--workers",
        "1,2",
        "--backends",
        "local,ray",
        "--out",
        str(tmp_path),
    )
    data = json.loads((tmp_path / "scale.json").read_text())
    runs = {(r["backend"], r["workers"]): r for r in data["runs"]}
    assert set(runs) == {("local", 1), ("local", 2), ("ray", 1), ("ray", 2)}
    assert all(r["episodes"] == 4 and r["run_s"] > 0 and r["noop_unit_ms"] > 0 for r in runs.values())
    assert data["meta"]["identical"] is True  # the same rows on every backend and worker count
    assert "speed-up" in out and "Rows identical across all runs (every column but wall_s): True" in out


def test_bench_scale_bad_input_is_one_line(tmp_path):
    r = run_python("scripts/bench_scale.py", "--families", "moon", "--out", str(tmp_path))
    assert r.returncode == 2 and "unknown family 'moon'" in r.stderr and "Traceback" not in r.stderr


def test_family_table():
    out = run_ok("scripts/family_table.py", "results/full", "--conditions", "baseline,cri_paper")
    rows = [ln for ln in out.splitlines() if ln.startswith("| baseline | intersection |")]
    # the committed study: 36 intersection scenarios, 20 of them collided unshielded (0.56)
    assert (
        len(rows) == 1 and rows[0].split("|")[3].strip() == "36" and rows[0].split("|")[4].strip() == "0.56"
    )
    assert sum(ln.startswith("| cri_paper |") for ln in out.splitlines()) == 8  # 6 families, poor, all
    bad = run_python("scripts/family_table.py", "no/such/run")
    assert bad.returncode == 2 and "no/such/run" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    bad = run_python("scripts/family_table.py", "results/full", "--conditions", "nope")
    assert bad.returncode == 2 and "'nope'" in bad.stderr


def test_family_table_timeouts_split_by_the_baselines_outcome():
    out = run_ok(
        "scripts/family_table.py", "results/prediction", "--conditions", "baseline,cri_paper", "--timeouts"
    )
    with open(ROOT / "results" / "prediction" / "episodes.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["family"] == "intersection"]
    base = {r["scenario_id"]: r for r in rows if r["condition"] == "baseline"}
    timed_out = [r for r in rows if r["condition"] == "cri_paper" and float(r["rt"]) > 0]
    after_crash = sum(float(base[r["scenario_id"]]["collision"]) > 0 for r in timed_out)
    timeouts = out.split("\n\n")[-1].splitlines()  # the second table
    assert timeouts[0].startswith("| condition | family | n | timed out |"), timeouts[0]
    line = next(ln for ln in timeouts if ln.startswith("| cri_paper | intersection | 36 | "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[3] == str(len(timed_out)) and cells[4].split(" / ")[0] == str(after_crash), (
        line,
        after_crash,
    )
    assert sum(int(x) for x in cells[4].split(" / ")) == len(timed_out)
    assert not any(ln.startswith("| baseline |") for ln in timeouts)


def test_policy_actions_finds_the_constant_policy():
    out = run_ok("scripts/policy_actions.py", "models/competent/l10", "--families", "highway", "--seeds", "1")
    lines = out.splitlines()
    assert lines[0].split("|")[4:9] == [" LANE_LEFT ", " IDLE ", " LANE_RIGHT ", " FASTER ", " SLOWER "]
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    shares = [float(c) for c in cells[3:8]]
    assert cells[:2] == ["models/competent/l10", "highway"] and int(cells[2]) > 0
    assert abs(sum(shares) - 1) <= 0.03 and float(cells[8]) == max(shares)
    # the gamma-0.95 highway policy at 10 % of its budget holds SLOWER (the lowest target speed)
    assert shares[4] >= 0.95, lines[2]
    bad = run_python("scripts/policy_actions.py", "models", "--families", "moon")
    assert bad.returncode == 2 and "'moon'" in bad.stderr and "Traceback" not in bad.stderr


def test_policy_actions_table_known_values():
    from collections import Counter

    table = _script("policy_actions").action_table(
        [("m", "highway", Counter({"L": 1, "S": 3}), ["L", "I", "R", "F", "S"])]
    )
    assert table.splitlines()[2] == "| m | highway | 4 | 0.25 | 0.00 | 0.00 | 0.00 | 0.75 | 0.75 |"
    two = _script("policy_actions").action_table(
        [
            ("m", "highway", Counter({"L": 2}), ["L", "S"]),
            ("m", "intersection", Counter({"S": 1}), ["S", "F"]),
        ]
    )
    assert two.splitlines()[0] == "| model | family | decisions | L | S | F | modal share |"
    assert two.splitlines()[3] == "| m | intersection | 1 | - | 1.00 | 0.00 | 1.00 |"
