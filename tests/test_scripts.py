"""Tiny subprocess smoke runs of every script in scripts/."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(*args, timeout=600):
    r = subprocess.run(
        [sys.executable, *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def test_bench_cri():
    out = run("scripts/bench_cri.py", "--repeats", "20", "--batch", "16")
    assert "objects" in out and "M objects/s" in out
    assert len([ln for ln in out.splitlines() if ln.strip().split(" ")[0] in ("1", "10", "50", "200")]) == 4


def test_bench_wrapper():
    out = run("scripts/bench_wrapper.py", "--steps", "8")
    assert "overhead ratio" in out


def test_record_video(tmp_path):
    out = run("scripts/record_video.py", "--max-steps", "3", "--out", str(tmp_path / "v.gif"))
    assert (tmp_path / "v.gif").stat().st_size > 0 and "frames" in out


def test_calibrate(tmp_path):
    out = run(
        "scripts/calibrate.py",
        "--families",
        "highway",
        "--seeds-per-cell",
        "1",
        "--conditions",
        "cri_paper",
        "--grid",
        '{"brake_step": [5]}',
        "--out",
        str(tmp_path / "cal"),
        "--jobs",
        "1",
    )
    assert "brake_step=5" in out and "cri_paper" in out


def test_cli_rollout():
    r = subprocess.run(
        [sys.executable, "-m", "agents.cli", "rollout", "--steps", "3"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "CRI" in r.stdout and len(r.stdout.strip().splitlines()) >= 4
