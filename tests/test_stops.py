"""Stop attribution: who keeps the ego slow, the shield's bound or the policy's own command."""

from types import SimpleNamespace

import pytest
from helpers import run_python

from agents.study.stops import SLOW_SPEED, FrameLog, StopCount, count_episode, stop_table
from envs.suite import Scenario


def _log(speeds, counters):
    """A FrameLog over a fake recorder and shield, fed frame by frame (counters after each frame)."""
    log = FrameLog()
    control = SimpleNamespace(frames_bounded=0, frames_bounded_safety=0)
    log.recorder = SimpleNamespace(speeds=[speeds[0]])
    log.shield = SimpleNamespace(frame_control=control)
    log()  # the reset's call: no frame yet
    for v, (bounded, safety) in zip(speeds[1:], counters, strict=True):
        log.recorder.speeds.append(v)
        control.frames_bounded, control.frames_bounded_safety = bounded, safety
        log()
    return log


def test_frames_split_by_who_kept_the_ego_slow():
    # frame starts: 5 (fast), 1.9 (slow, safety), 0.5 (slow, comfort), 0.0 (slow, own), 1.0 (slow, own)
    speeds = [5.0, 1.9, 0.5, 0.0, 1.0, 3.0]
    counters = [(1, 1), (2, 2), (3, 2), (3, 2), (3, 2)]
    log = _log(speeds, counters)
    assert log.frames == 5
    assert log.slow == 4  # 1.9, 0.5, 0.0, 1.0 start below SLOW_SPEED
    assert log.safety == 1 and log.comfort == 1  # the fast frame's safety bound is not counted
    assert SLOW_SPEED == 2.0


def test_a_new_control_starts_from_zero_and_no_shield_counts_slow_only():
    log = _log([0.0, 0.0, 0.0], [(7, 3), (7, 3)])  # the first frame of a control that counted 7 / 3
    assert (log.slow, log.safety, log.comfort) == (2, 1, 0)
    bare = FrameLog()
    bare.recorder, bare.shield = SimpleNamespace(speeds=[0.0]), None
    bare()
    bare.recorder.speeds += [0.5, 4.0]
    bare()
    assert (bare.frames, bare.slow, bare.safety, bare.comfort) == (1, 1, 0, 0)


def _c(sid, cond, slow, safety, comfort, timeout=False, collided=False):
    fam = sid.split("/")[0]
    return StopCount(sid, fam, cond, 150, slow, safety, comfort, 0.1, collided, timeout)


def test_table_by_hand():
    counts = [
        _c("roundabout/good/1", "baseline", 10, 0, 0),
        _c("roundabout/good/1", "cri_paper", 40, 10, 10, timeout=True),
        _c("roundabout/good/2", "baseline", 30, 0, 0, collided=True),
        _c("roundabout/good/2", "cri_paper", 60, 30, 0, timeout=True),
    ]
    text = stop_table(counts)
    # all episodes: slow seconds 2.0 and 5.0; of 100 slow frames 40 safety, 10 comfort, 50 own
    assert "| roundabout | baseline | 2 | 2.00 |  |  |  |" in text
    assert "| roundabout | cri_paper | 2 | 5.00 | 40 % | 10 % | 50 % |" in text
    # added timeouts: scenario 1 only (in 2 the baseline collided)
    added = text.split("baseline completed its route:")[1]
    assert "| roundabout | baseline (the same scenarios) | 1 | 1.00 |  |  |  |" in added
    assert "| roundabout | cri_paper | 1 | 4.00 | 25 % | 25 % | 50 % |" in added


def test_a_real_episode_is_counted_consistently():
    scn = Scenario("roundabout", "good", 2000)
    base = count_episode(scn, "baseline", "configs/shield.yaml")
    cri = count_episode(scn, "cri_paper", "configs/shield.yaml")
    assert base.safety == base.comfort == 0 and base.own == base.slow
    assert base.frames > 0 and cri.frames > 0
    assert cri.slow == cri.safety + cri.comfort + cri.own and min(cri.safety, cri.comfort, cri.own) >= 0
    assert cri.frame_dt == pytest.approx(1.0 / 15.0)
    assert count_episode(scn, "cri_paper", "configs/shield.yaml") == cri  # same seed, same counts


@pytest.mark.slow
def test_script_smoke_and_bad_input(tmp_path):
    out = tmp_path / "stops.md"
    args = ("--families", "roundabout", "--levels", "good", "--seeds-per-cell", "1", "--out", str(out))
    r = run_python("scripts/stop_attribution.py", *args, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "| roundabout | cri_paper | 1 |" in r.stdout and out.read_text() == r.stdout
    for bad, word in (
        (("--families", "moon"), "'moon'"),
        (("--conditions", "baseline"), "'baseline'"),
        (("--jobs", "0"), "--jobs"),
    ):
        r = run_python("scripts/stop_attribution.py", *bad)
        assert r.returncode == 2 and word in r.stderr and "Traceback" not in r.stderr
