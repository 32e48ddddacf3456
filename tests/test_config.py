"""resolve_config: one ShieldConfig from nothing, a dataclass, a YAML path or a mapping."""

from pathlib import Path

import pytest

from shield import CRIParams
from shield.filter.params import ShieldParams
from shield.wrappers.config import ConfigError, RewardParams, ShieldConfig, load_shield_config, resolve_config

ROOT = Path(__file__).resolve().parents[1]
YAML = ROOT / "configs" / "shield.yaml"


def test_sources_agree():
    from_file = load_shield_config(YAML)
    assert resolve_config() == ShieldConfig()
    assert resolve_config(from_file) is not None and resolve_config(from_file) == from_file
    assert resolve_config(str(YAML)) == from_file
    assert resolve_config(YAML) == from_file
    mapping = {"cri": {"alpha": 0.5}, "shield": {"decay": 0.5}, "reward": {"k": 0.1, "form": "penalty"}}
    cfg = resolve_config(mapping)
    assert cfg.cri == CRIParams(alpha=0.5)
    assert cfg.shield == ShieldParams(decay=0.5)
    assert cfg.reward == RewardParams(k=0.1, form="penalty")


def test_overrides():
    base = load_shield_config(YAML)
    # a mapping changes only the named fields of the config's section
    cfg = resolve_config(YAML, cri_params={"ttc_mode": "extent"}, shield_params={"decay": 0.2})
    assert cfg.cri == base.cri.replace(ttc_mode="extent")
    assert cfg.shield.decay == 0.2 and cfg.shield.headway == base.shield.headway
    # a dataclass replaces the section
    cfg = resolve_config({"cri": {"alpha": 0.1}}, cri_params=CRIParams(), reward_params=RewardParams(k=2.0))
    assert cfg.cri == CRIParams() and cfg.reward.k == 2.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"config": 3}, r"^config: must be None, a ShieldConfig, a YAML path or a mapping"),
        ({"config": {"cry": {}}}, r"unknown section\(s\) cry"),
        ({"config": {"cri": {"alpah": 1}}}, r"config: cri: unknown key\(s\) alpah"),
        ({"config": {"cri": {"alpha": 2.0}}}, r"config: cri: .*alpha"),
        ({"config": "/nonexistent.yaml"}, r"/nonexistent.yaml: cannot read"),
        ({"cri_params": {"alpah": 1}}, r"^cri_params: unknown key\(s\) alpah"),
        ({"cri_params": {"alpha": -1}}, r"^cri_params: .*alpha"),
        ({"shield_params": {"decey": 0.1}}, r"^shield_params: unknown key\(s\) decey"),
        ({"shield_params": [1]}, r"^shield_params: must be ShieldParams or a mapping"),
        ({"shield_params": {"conflict_std_k": -1.0}}, r"^shield_params: .*conflict_std_k"),
        ({"shield_params": {"track_coast_others": "no"}}, r"^shield_params: .*track_coast_others"),
        ({"reward_params": {"form": "negative"}}, r"^reward_params: .*form"),
        ({"reward_params": CRIParams()}, r"^reward_params: must be RewardParams"),
    ],
)
def test_bad_input_is_one_clear_error(kwargs, match):
    with pytest.raises(ConfigError, match=match) as exc:
        resolve_config(**kwargs)
    assert "\n" not in str(exc.value)


def test_config_sections_are_typed():
    with pytest.raises(ConfigError, match="ShieldConfig.cri must be CRIParams"):
        ShieldConfig(cri={"alpha": 0.5})
