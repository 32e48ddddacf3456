"""The ``cri-shield`` commands: JSON in, JSON out, help texts, one-line errors with exit status 2."""

import argparse
import json
from pathlib import Path

import pytest
from helpers import one_error_line, run_cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "configs" / "examples" / "scenes.jsonl"

GOOD = {
    "ego": {"x": 0, "y": 0, "heading": 0, "speed": 25},
    "road": {"speed_limit": 30, "lanes": 3, "lane_width": 4},
    "objects": [{"id": "lead", "x": 30, "y": 0, "heading": 0, "vx": 15, "vy": 0, "length": 5, "width": 2}],
}


def run(args, stdin=None):
    return run_cli(*args, stdin=stdin, timeout=120)


def test_example_file():
    r = run(["risk", str(EXAMPLE)])
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    scenes = [json.loads(ln) for ln in EXAMPLE.read_text().strip().splitlines()]
    assert len(lines) == len(scenes)
    for line, scene in zip(lines, scenes):
        res = json.loads(line)
        assert res["name"] == scene["name"]  # the scene's label is echoed
        assert set(res) == {
            "name",
            "cri",
            "r_vector",
            "r_max",
            "sectors",
            "dominant_sector",
            "dominant_angle",
            "f_speed",
            "objects",
        }
        assert len(res["sectors"]) == 8
        for o in res["objects"]:
            assert set(o) == {
                "id",
                "f_orientation",
                "f_lon",
                "f_lat",
                "cri",
                "sector",
                "in_envelope",
                "d_rss",
            }


def test_known_value_through_cli():
    r = run(["risk", "-"], stdin=json.dumps(GOOD))
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    # the hand-computed following case (see test_formulas.test_following_slower_car)
    assert res["objects"][0]["cri"] == pytest.approx(0.05637261460851539)
    assert res["objects"][0]["id"] == "lead"
    assert res["dominant_sector"] == 0 and res["dominant_angle"] == 0.0


def test_pretty_printed_single_document():
    r = run(["risk", "-"], stdin=json.dumps(GOOD, indent=2))
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.strip().splitlines()) == 1


def test_params_override():
    scene = {**GOOD, "params": {"alpha": 0.0}}
    r = run(["risk", "-"], stdin=json.dumps(scene))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["objects"][0]["cri"] != pytest.approx(0.05637261460851539)


def _bad(mutate):
    s = json.loads(json.dumps(GOOD))
    mutate(s)
    return json.dumps(s)


BAD = [
    (lambda s: s["ego"].pop("speed"), "ego.speed"),
    (lambda s: s["road"].__setitem__("speed_limit", 0), "road.speed_limit"),
    (lambda s: s["road"].__setitem__("lanes", 0), "road.lanes"),
    (lambda s: s.__setitem__("params", {"alpha": 1.5}), "alpha"),
    (lambda s: s.__setitem__("params", {"nope": 1}), "nope"),
    (lambda s: s["objects"][0].pop("x"), "objects[0].x"),
]


@pytest.mark.parametrize("mutate,field", BAD)
def test_bad_scene_line(mutate, field):
    good = json.dumps(GOOD)
    text = "\n".join([good, _bad(mutate), good]) + "\n"
    r = run(["risk", "-"], stdin=text)
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1
    assert "line 2" in err[0] and field in err[0]
    out = r.stdout.strip().splitlines()
    assert len(out) == 2  # the good lines, nothing for the bad one
    for line in out:
        json.loads(line)


def test_nan_literal_rejected():
    text = json.dumps(GOOD).replace('"vx": 15', '"vx": NaN')
    r = run(["risk", "-"], stdin=text + "\n" + json.dumps(GOOD) + "\n")
    assert r.returncode == 2
    assert "line 1" in r.stderr and "NaN" in r.stderr
    assert "NaN" not in r.stdout
    assert len(r.stdout.strip().splitlines()) == 1


def test_invalid_json_and_missing_file(tmp_path):
    r = run(["risk", "-"], stdin='{"ego": \n')
    assert r.returncode == 2 and "invalid JSON" in r.stderr
    r = run(["risk", str(tmp_path / "missing.json")])
    assert r.returncode == 2 and "cannot read" in r.stderr


@pytest.mark.parametrize(
    "old,new,field",
    [
        ('"speed": 25', '"speed": NaN', "ego.speed"),
        ('"vx": 15', '"vx": Infinity', "objects[0].vx"),
        ('"vy": 0', '"vy": -Infinity', "objects[0].vy"),
        ('"lanes": 3', '"lanes": 1e999', "road.lanes"),
    ],
)
def test_non_finite_number_names_the_field(old, new, field):
    text = json.dumps(GOOD)
    assert old in text
    r = run(["risk", "-"], stdin=text.replace(old, new) + "\n" + json.dumps(GOOD) + "\n")
    line = one_error_line(r, "line 1", field + ": non-finite number")
    assert "json:" not in line
    assert len(r.stdout.strip().splitlines()) == 1  # the good line still runs


def test_params_non_finite_named():
    text = json.dumps({**GOOD, "params": {"alpha": 0.5}}).replace('"alpha": 0.5', '"alpha": NaN')
    one_error_line(run(["risk", "-"], stdin=text), "params.alpha", "NaN")


def test_scene_name_and_id_echoed():
    r = run(["risk", "-"], stdin=json.dumps({"id": 7, "name": "lead car", **GOOD}))
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert (res["id"], res["name"]) == (7, "lead car")
    assert list(res)[:2] == ["name", "id"]
    assert "name" not in json.loads(run(["risk", "-"], stdin=json.dumps(GOOD)).stdout)
    one_error_line(run(["risk", "-"], stdin=json.dumps({"name": [1], **GOOD})), "line 1", "name")


def test_rollout_unknown_env_is_one_line():
    one_error_line(run(["rollout", "--env", "nope-v0"]), "--env nope-v0")
    one_error_line(run(["rollout", "--steps", "0"]), "--steps")


def test_report_of_missing_folder(tmp_path):
    one_error_line(run(["report", str(tmp_path / "nonexistent")]), "no such directory")


def test_evaluate_bad_shield_config_is_one_line_before_anything_is_written(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("shield:\n  decey: 0.7\n")
    out = tmp_path / "run"
    r = run(["evaluate", "--shield-config", str(bad), "--run-dir", str(out), "--no-progress"])
    one_error_line(r, "decey")
    assert r.stdout == ""  # not even the header
    assert not out.exists()  # no run.json, no settings, no rows
    r = run(["evaluate", "--conditions", "baseline,nope", "--run-dir", str(out), "--no-progress"])
    one_error_line(r, "unknown condition 'nope'", "known: baseline, cri_paper")
    defaults = tmp_path / "defaults.yaml"
    defaults.write_text("{}\n")  # every shield setting at its default
    args = [
        "evaluate",
        "--models",
        str(tmp_path / "empty"),
        "--shield-config",
        str(defaults),
        "--run-dir",
        str(out),
        "--no-progress",
    ]
    one_error_line(run(args), "models folder", "no such directory")
    (tmp_path / "empty").mkdir()
    one_error_line(run(args), "no policy weights", "ppo_plain_highway/policy.pth")
    assert not out.exists()


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    raise AssertionError("no subcommands")


def test_every_argument_has_help_and_lists_valid_values():
    from agents.cli import build_parser
    from agents.study.conditions import CONDITIONS
    from envs.suite import FAMILIES

    subs = _subparsers(build_parser())
    for name, sub in subs.items():
        for action in sub._actions:
            if not isinstance(action, argparse._HelpAction):
                assert action.help, f"{name} {action.dest}: no help"
    text = " ".join(subs["evaluate"].format_help().split())
    assert ",".join(FAMILIES) in text
    # argparse wraps long words; compare without the wrapping
    assert ",".join(CONDITIONS) in subs["evaluate"].format_help().replace("\n", "").replace(" ", "")
