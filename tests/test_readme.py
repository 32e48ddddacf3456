"""The README's Python example runs as written."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_python_example_runs(capsys):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has a Python example"
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})
    out = capsys.readouterr().out
    assert "intervention rate" in out


def test_readme_has_exactly_two_setup_commands():
    text = (ROOT / "README.md").read_text()
    setup = text.split("## Set up", 1)[1].split("\n## ", 1)[0]
    cmds = re.findall(r"```bash\n(.*?)```", setup, flags=re.S)
    assert len(cmds) == 2
    ci = (ROOT / ".ci" / "run").read_text()
    assert ".venv/bin/python -m pytest" in cmds[1] and ".venv/bin/python -m pytest" in ci
    assert 'pip install -q -e ".[test]"' in cmds[0] and 'pip install -q -e ".[test]"' in ci
