"""Shared test helpers: one way to run the project's commands and scripts in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(
    cmd: list[str],
    *,
    stdin: str | None = None,
    timeout: float = 600,
    env: dict | None = None,
    cwd: Path = ROOT,
    inherit_env: bool = True,
):
    """Run ``cmd`` (PYTHONPATH = the repository root); returns the CompletedProcess.

    Args:
        cmd: The command and its arguments.
        stdin: Text fed to its standard input.
        timeout: Seconds before it is killed.
        env: Variables added to (or, with ``inherit_env=False``, making up) the environment.
        cwd: Working folder (default: the repository root).
        inherit_env: Start from this process's environment.
    """
    base = dict(os.environ) if inherit_env else {}
    return subprocess.run(
        cmd,
        input=stdin,
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        env={**base, "PYTHONPATH": str(ROOT), **(env or {})},
    )


def run_python(*args: str, **kw):
    """``python ARGS`` from the repository root; returns the CompletedProcess (see :func:`run`)."""
    return run([sys.executable, *args], **kw)


def run_cli(*args: str, **kw):
    """``cri-shield ARGS`` (as ``python -m agents.cli``); returns the CompletedProcess."""
    return run_python("-m", "agents.cli", *args, **kw)


def run_ok(*args: str, **kw) -> str:
    """``python ARGS`` that must exit 0; returns its stdout."""
    r = run_python(*args, **kw)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def one_error_line(r, *needles: str) -> str:
    """Assert a command failed as bad input: exit 2, one stderr line, no traceback, naming ``needles``."""
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def pid_of(task) -> tuple:
    """A worker for process tests: (this process's id, the task)."""
    return os.getpid(), task
