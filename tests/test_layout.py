"""The house rules of the layout: shield/ knows no env, agent or torch code."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("path", sorted((ROOT / "shield").glob("*.py")), ids=lambda p: p.name)
def test_shield_imports_no_envs_agents_or_torch(path):
    assert not _imports(path) & {"envs", "agents", "torch", "stable_baselines3", "highway_env"}


def test_only_the_wrappers_import_gymnasium():
    users = {p.name for p in (ROOT / "shield").glob("*.py") if "gymnasium" in _imports(p)}
    assert users <= {"wrappers.py"}


def test_defaults_come_from_the_entry_point():
    from envs.actions import HighwayActions
    from envs.providers import highway_scene
    from shield import defaults

    d = defaults.get()
    assert d.provider is highway_scene and isinstance(d.actions(), HighwayActions)
    with pytest.raises(TypeError, match="Defaults"):
        defaults.register(object())
