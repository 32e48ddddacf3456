"""The intent oracle: each vehicle's true route as its only hypothesis (privileged analysis)."""

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np
import pytest
from helpers import run_python

import agents.study.episode as episode
import shield.filter.deciders as deciders
from agents.study.intent_oracle import TOLERANCE, Pair, on_true_route, route_points, table, true_routes
from envs.highway.provider import highway_scene
from shield.filter.params import ShieldParams
from shield.filter.prediction import HYPOTHESIS_KINDS, HypothesisKind, predict

LANE = HYPOTHESIS_KINDS.index(HypothesisKind.LANE)


@pytest.fixture(scope="module")
def junction():
    """intersection-v0 after 1 s: every other vehicle on its way, with its planned route."""
    env = gym.make("intersection-v0")
    env.reset(seed=3)
    for _ in range(1):
        env.step(1)
    scene = highway_scene(env)
    hyp = predict(scene, None, ShieldParams())
    yield env.unwrapped.road, scene, hyp
    env.close()


def test_each_vehicle_keeps_what_its_route_says_and_something_is_dropped(junction):
    road, scene, hyp = junction
    keep = on_true_route(hyp, scene, road)
    assert keep.shape == (len(hyp),) and not keep.all()  # the hedge over routes exists here
    by_id = {v.__dict__.get("_cri_track_id"): v for v in road.vehicles}
    for j in range(len(scene.objects)):
        rows = hyp.obj == j
        assert (keep & rows).any(), j  # never an object without a hypothesis
        kept_lane = np.flatnonzero(keep & rows & (hyp.kind == LANE))
        if kept_lane.size:  # its route is a lane hypothesis: nothing else of it stays
            assert not (keep & rows & (hyp.kind != LANE)).any()
            pts = route_points(by_id[scene.objects.ids[j]], road)
            for r in kept_lane:
                end = np.hypot(pts[:, 0] - hyp.x[r, -1], pts[:, 1] - hyp.y[r, -1]).min()
                assert end < TOLERANCE
        else:  # its route is the straight line: no lane hypothesis of it stays
            assert not (keep & rows & (hyp.kind == LANE)).any()


def test_true_routes_patches_only_within_the_block():
    make_env, predict_ = episode.scenario_env, deciders.predict
    with true_routes():
        assert episode.scenario_env is not make_env and deciders.predict is not predict_
    assert episode.scenario_env is make_env and deciders.predict is predict_


def test_table_by_hand():
    pairs = [
        Pair("intersection/good/1", "intersection", (False, True), (True, False), (40.0, 80.0)),
        Pair("intersection/good/2", "intersection", (True, True), (False, False), (30.0, 30.0)),
        Pair("roundabout/good/3", "roundabout", (False, False), (True, True), (20.0, 60.0)),
    ]
    text = table(pairs)
    assert "| intersection | 2 | 1 / 2 | 1 / 0 | 35.0 / 55.0 | 1 | 1 |" in text
    assert "| roundabout | 1 | 0 / 0 | 1 / 1 | 20.0 / 60.0 | 0 | 0 |" in text
    assert "| all | 3 | 1 / 2 | 2 / 1 | 30.0 / 56.7 | 1 | 1 |" in text


@pytest.mark.slow
def test_script_smoke_and_bad_input(tmp_path):
    out = tmp_path / "intent.md"
    args = ("--families", "intersection", "--levels", "good", "--seeds-per-cell", "1", "--out", str(out))
    r = run_python("scripts/intent_oracle.py", *args, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "| intersection | 1 |" in r.stdout and out.read_text() == r.stdout
    for bad, word in (
        (("--families", "moon"), "'moon'"),
        (("--condition", "baseline"), "'baseline'"),
        (("--jobs", "0"), "--jobs"),
    ):
        r = run_python("scripts/intent_oracle.py", *bad)
        assert r.returncode == 2 and word in r.stderr and "Traceback" not in r.stderr
