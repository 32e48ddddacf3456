"""The house rules of the layout: the arrows between the rooms point one way.

* ``shield/cri`` (the paper's index) imports numpy, the standard library and, optionally,
  numba: nothing else, not even the rest of ``shield``.
* ``shield/filter`` (the safety filter) imports no gymnasium and no wrapper code.
* ``shield`` imports nothing of ``envs`` or ``agents`` (nor torch, SB3, highway-env).
* ``envs`` imports nothing of ``agents``.
"""

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STDLIB = set(sys.stdlib_module_names)


def _modules(path: Path) -> set[str]:
    """Every absolute module a file imports (relative imports are not used in the project)."""
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import"
            names.add(node.module)
    return names


def _files(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


def _top(names: set[str]) -> set[str]:
    return {n.split(".")[0] for n in names}


def _id(p: Path) -> str:
    return str(p.relative_to(ROOT))


@pytest.mark.parametrize("path", _files("shield/cri"), ids=_id)
def test_the_index_imports_numpy_only(path):
    mods = _modules(path)
    outside = {m for m in mods if not m.startswith("shield.cri")} - {"shield"}
    assert _top(outside) <= STDLIB | {"numpy", "numba"}, outside


@pytest.mark.parametrize("path", _files("shield/filter"), ids=_id)
def test_the_filter_imports_no_gymnasium_and_no_wrapper(path):
    mods = _modules(path)
    assert "gymnasium" not in _top(mods)
    assert not any(m.startswith("shield.wrappers") for m in mods), mods
    assert _top(mods) <= STDLIB | {"numpy", "shield"}, mods


@pytest.mark.parametrize("path", _files("shield"), ids=_id)
def test_shield_imports_no_envs_agents_or_learning_code(path):
    assert not _top(_modules(path)) & {"envs", "agents", "torch", "stable_baselines3", "highway_env"}


@pytest.mark.parametrize("path", _files("envs"), ids=_id)
def test_envs_import_no_agents(path):
    assert "agents" not in _top(_modules(path))


def test_only_the_wrappers_import_gymnasium_in_shield():
    users = {_id(p) for p in _files("shield") if "gymnasium" in _top(_modules(p))}
    assert users and all(u.startswith("shield/wrappers/") for u in users), users


def test_defaults_come_from_the_entry_point():
    from envs.highway.actions import HighwayActions
    from envs.highway.provider import highway_collision, highway_scene
    from shield.wrappers import defaults

    d = defaults.get()
    assert d.provider is highway_scene and isinstance(d.actions(), HighwayActions)
    assert d.collision is highway_collision is defaults.collision_check()
    with pytest.raises(TypeError, match="Defaults"):
        defaults.register(object())


def test_the_wrappers_know_no_simulator():
    # highway-env's objects are read in envs/highway only (the plugin's provider, adapter and
    # collision check); the wrappers see scenes, envelopes and info
    for p in _files("shield"):
        attrs = {n.attr for n in ast.walk(ast.parse(p.read_text())) if isinstance(n, ast.Attribute)}
        names = {n.value for n in ast.walk(ast.parse(p.read_text())) if isinstance(n, ast.Constant)}
        assert "vehicle" not in attrs | names, _id(p)
