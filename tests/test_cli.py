"""The ``cri-shield risk`` command: JSON in, JSON out, one-line errors with exit status 2."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "configs" / "examples" / "scenes.jsonl"

GOOD = {
    "ego": {"x": 0, "y": 0, "heading": 0, "speed": 25},
    "road": {"speed_limit": 30, "lanes": 3, "lane_width": 4},
    "objects": [{"id": "lead", "x": 30, "y": 0, "heading": 0, "vx": 15, "vy": 0, "length": 5, "width": 2}],
}


def run(args, stdin=None):
    return subprocess.run(
        [sys.executable, "-m", "agents.cli", *args],
        input=stdin,
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )


def test_example_file():
    r = run(["risk", str(EXAMPLE)])
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == len(EXAMPLE.read_text().strip().splitlines())
    for line in lines:
        res = json.loads(line)
        assert set(res) == {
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
