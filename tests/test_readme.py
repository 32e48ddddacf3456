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


def _setup_section():
    return (ROOT / "README.md").read_text().split("## Set up", 1)[1].split("\n## ", 1)[0]


def test_readme_says_how_to_get_the_cpu_torch_wheel():
    setup = " ".join(_setup_section().split())
    pin = re.search(r'"torch==([0-9.]+)"', (ROOT / "pyproject.toml").read_text()).group(1)
    assert f"`torch` is pinned to `{pin}`" in setup
    assert "CUDA" in setup and "several GB" in setup  # what a stock Linux x86_64 machine gets
    assert f"pip install torch=={pin} --index-url https://download.pytorch.org/whl/cpu" in setup
    assert "before" in setup


def test_full_suite_by_default_and_a_documented_fast_selection():
    pyproject = (ROOT / "pyproject.toml").read_text()
    addopts = re.search(r'^addopts = "(.*)"$', pyproject, flags=re.M).group(1)
    assert "-m" not in addopts.split()  # `python -m pytest` runs everything
    assert re.search(r'^markers = \[\n\s+"slow: ', pyproject, flags=re.M)
    setup = _setup_section()
    assert '`.venv/bin/python -m pytest -m "not slow"`' in setup
    cmds = re.findall(r"```bash\n(.*?)```", setup, flags=re.S)
    assert cmds[1].strip() == ".venv/bin/python -m pytest"  # the README's (and CI's) test command
    # the slow end-to-end tests carry the marker
    tests = {p.name: p.read_text() for p in (ROOT / "tests").glob("test_*.py")}
    for file, name in [("test_study.py", "test_evaluate_resume_and_report"),
                       ("test_study.py", "test_train_tiny_and_resume"),
                       ("test_study.py", "test_plain_training_logs_safety_scalars"),
                       ("test_scripts.py", "test_calibrate"),
                       ("test_scripts.py", "test_record_video_every_shipped_model")]:  # fmt: skip
        marked = rf"@pytest\.mark\.slow\n(@pytest\.mark\.\w+\(.*\)\n)*def {name}\("
        assert re.search(marked, tests[file]), name
