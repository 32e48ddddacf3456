"""The README's and docs/*.md's examples run, their links resolve, their file copies are copies.

Every fenced ``python`` block of ``README.md`` and ``docs/*.md`` runs as a script of its own in a
fresh interpreter (cwd: the repository root), so a block must be self-contained. A comment line
right above the opening fence changes that:

* ``<!-- slow -->``: the block takes more than about 10 s; it runs under the ``slow`` marker.
* ``<!-- no-test: why -->``: the block is not run (a fragment, or it needs what a test may not
  have); the reason is required and there may be at most :data:`MAX_NO_TEST` of them.
* ``<!-- file: PATH -->`` (any language): the block is a copy of the repository file PATH.

No test here asserts wording: only that code runs, links point at files and copies match.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: Seconds a block may run: an ordinary one, and one marked slow.
TIMEOUT_S, SLOW_TIMEOUT_S = 60, 600
#: Python blocks that may be left out (each with its reason).
MAX_NO_TEST = 3

_FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
_MARKER = re.compile(r"^<!--\s*(slow|no-test|file)\s*(?::\s*(.*?))?\s*-->$")
_LINK = re.compile(r"(?<!!)\[[^\]\n]*\]\(([^)\s]+)\)|!\[[^\]\n]*\]\(([^)\s]+)\)")


@dataclass(frozen=True)
class Block:
    """One fenced code block and the marker comment above it."""

    path: Path
    line: int
    lang: str
    code: str
    marker: str | None
    arg: str | None

    @property
    def name(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def _blocks(path: Path) -> list[Block]:
    text = path.read_text()
    out = []
    for m in _FENCE.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1].strip()
        marker = _MARKER.match(before)
        out.append(
            Block(
                path=path,
                line=line,
                lang=m.group(1),
                code=m.group(2),
                marker=marker.group(1) if marker else None,
                arg=marker.group(2) if marker else None,
            )
        )
    return out


BLOCKS = [b for p in DOCS for b in _blocks(p)]
PYTHON = [b for b in BLOCKS if b.lang == "python"]
RUN = [
    pytest.param(b, id=b.name, marks=[pytest.mark.slow] if b.marker == "slow" else [])
    for b in PYTHON
    if b.marker != "no-test"
]


def test_there_are_examples_and_few_are_left_out():
    assert RUN, "README.md and docs/*.md hold runnable Python blocks"
    left_out = [b for b in PYTHON if b.marker == "no-test"]
    assert len(left_out) <= MAX_NO_TEST, [b.name for b in left_out]
    assert all(b.arg for b in left_out), "every <!-- no-test: why --> gives its reason"


def test_markers_are_known_and_placed_on_the_right_blocks():
    for path in DOCS:
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if line.strip().startswith("<!--") and re.search(r"\b(slow|no-test|file)\b", line):
                assert _MARKER.match(line.strip()), f"{path.name}:{i}: malformed marker {line!r}"
    for b in BLOCKS:
        if b.marker in ("slow", "no-test"):
            assert b.lang == "python", f"{b.name}: {b.marker} marks a {b.lang or 'plain'} block"


@pytest.mark.parametrize("block", RUN)
def test_python_block_runs(block: Block, tmp_path: Path):
    script = tmp_path / "block.py"
    script.write_text(block.code)
    env = {**os.environ, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "offscreen", "PYTHONPATH": str(ROOT)}
    timeout = SLOW_TIMEOUT_S if block.marker == "slow" else TIMEOUT_S
    try:
        proc = subprocess.run(
            [sys.executable, str(script)],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{block.name} ran past {timeout} s (mark it <!-- slow --> or make it shorter)")
    assert proc.returncode == 0, f"{block.name} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"


@pytest.mark.parametrize("block", [b for b in BLOCKS if b.marker == "file"], ids=lambda b: b.name)
def test_file_copies_match_the_file(block: Block):
    target = ROOT / block.arg
    assert target.is_file(), f"{block.name}: no file {block.arg}"
    assert block.code == target.read_text(), f"{block.name} differs from {block.arg}"


def _slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[`*]|\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = _FENCE.sub("", path.read_text())
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.*?)\s*#*\s*$", text, flags=re.M)}


def _links(path: Path) -> list[str]:
    text = _FENCE.sub("", path.read_text())
    text = re.sub(r"`[^`\n]*`", "", text)
    return [m.group(1) or m.group(2) for m in _LINK.finditer(text)]


@pytest.mark.parametrize("path", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_point_at_files(path: Path):
    bad = []
    for link in _links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", link):  # https:, mailto:, ...
            continue
        target, _, anchor = link.partition("#")
        file = (path.parent / target).resolve() if target else path
        if not file.exists():
            bad.append(f"{link} (no such file)")
        elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
            bad.append(f"{link} (no such heading)")
    assert not bad, f"{path.name}: {bad}"


def test_the_readme_links_every_doc():
    linked = {(ROOT / link.partition("#")[0]).resolve() for link in _links(ROOT / "README.md")}
    missing = [p.name for p in DOCS[1:] if p.resolve() not in linked]
    assert not missing, f"README.md does not link {missing}"


def test_the_readme_set_up_commands_are_the_ones_ci_runs():
    """Two set-up commands: install + the main job, and the tests, both as CI runs them."""
    text = (ROOT / "README.md").read_text()
    setup = text.split("\n## Set up", 1)[1].split("\n## ", 1)[0]
    cmds = [m.group(2).strip() for m in _FENCE.finditer(setup) if m.group(1) in ("bash", "sh")]
    assert len(cmds) == 2, cmds
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install -q -e ".[test]"' in cmds[0] and 'pip install -q -e ".[test]"' in ci
    assert cmds[0].endswith(".venv/bin/cri-shield evaluate")
    assert cmds[1] == ".venv/bin/python -m pytest" and ".venv/bin/python -m pytest\n" in ci


def test_the_cpu_torch_command_names_the_pinned_version():
    pin = re.search(r'"torch==([0-9.]+)"', (ROOT / "pyproject.toml").read_text()).group(1)
    cmds = "".join(b.code for b in _blocks(ROOT / "docs" / "install.md"))
    assert f"pip install torch=={pin} --index-url https://download.pytorch.org/whl/cpu" in cmds
