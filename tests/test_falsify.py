"""The falsifier (issue 17): spaces, robustness, oracle, resumable searches, counterexamples, corpus."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import one_error_line, run_cli, run_python

from agents.falsify.counterexample import Counterexample, load, replay, reproduces
from agents.falsify.episode import EPS, Trace, evaluate, oracle, robustness
from agents.falsify.report import SearchRows, summarise
from agents.falsify.search import Sampler, make_sampler, open_study, rows, run_search, settings_for
from agents.falsify.space import SPACES, CutInActor, Faults, Target, build, check_params
from envs.testbed.cases import Actor, BatteryCase, Group
from envs.testbed.catalogue import ccrb
from envs.testbed.profiles import constant
from shield.filter.contracts import ShieldKind

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "falsified"


def _mid(target: Target) -> dict[str, float]:
    """The middle of ``target``'s space (no perception fault)."""
    p = {q.name: (q.low + q.high) / 2 for q in SPACES[target]}
    p.update(dropout_len=0.0, noise_pos=0.0, noise_vel=0.0)
    if "from_right" in p:
        p["from_right"] = 0.0
    return p


def test_robustness_is_negative_exactly_on_a_collision():
    assert robustness(Trace(min_gap=1.5)) == 1.5
    assert robustness(Trace(min_gap=1e-9)) > 0
    hit = Trace(min_gap=0.0, crashed=True, impact_relative_speed=9.0)
    assert robustness(hit) == pytest.approx(-(81 / 18 + EPS))  # v^2 / (2 * 9 m/s^2) + EPS
    assert robustness(Trace(min_gap=0.0, crashed=True, impact_relative_speed=0.0)) == -EPS


def test_params_are_checked_by_name():
    p = _mid(Target.REAR)
    assert check_params(Target.REAR, p) == p
    with pytest.raises(ValueError, match=r"params\.gap must be .*got 500"):
        check_params(Target.REAR, {**p, "gap": 500})
    with pytest.raises(ValueError, match=r"params\.nope: not a parameter of target rear"):
        check_params(Target.REAR, {**p, "nope": 1})
    with pytest.raises(ValueError, match=r"params\.decel: missing"):
        check_params(Target.REAR, {k: v for k, v in p.items() if k != "decel"})
    with pytest.raises(ValueError, match=r"params\.from_right must be an integer"):
        check_params(Target.CROSSING, {**_mid(Target.CROSSING), "from_right": 0.5})


def test_faults_and_cut_in_geometry():
    assert Faults(dropout_start=1.0, dropout_len=0.3).missed_ticks(0.1) == (10, 11, 12)
    assert Faults().missed_ticks(0.1) == ()
    car = CutInActor("c", 20.0, 0.0, constant(10.0), y_to=3.5, t_cut=1.0, v_lat=1.0)
    assert car.pose(0.5) == (25.0, 0.0, 10.0, 0.0)  # before the cut: in its lane
    x, y, _, vy = car.pose(2.0)
    assert (x, y, vy) == (40.0, 1.0, 1.0)  # one second into the cut at 1 m/s
    assert car.pose(10.0)[1:] == (3.5, 10.0, 0.0)  # in the ego's lane, moving along it
    case, faults = build(Target.CUT_IN, {**_mid(Target.CUT_IN), "dropout_len": 0.5})
    assert case.ego_lane == 1 and case.actors[0].y_to == case.ego_y and faults.dropout_len == 0.5


def test_oracle_feasible_and_infeasible():
    # the never-braking driver runs into a lead braking at 6 m/s^2; full braking avoids it
    assert oracle(ccrb(40.0, 6.0)) is not None
    # a car 1 m beside the ego driving into its side at 10 m/s: nothing the ego does avoids it
    side = Actor("side", 0.0, -3.0, constant(10.0), heading=math.pi / 2)
    case = BatteryCase("side-hit", Group.CROSSING, 10.0, (side,), 3.0)
    assert oracle(case) is None


def test_evaluate_unshielded_crash_is_feasible_and_shielded_is_not_a_crash():
    p = {**_mid(Target.REAR), "v_kmh": 50.0, "gap": 40.0, "decel": 4.0, "t_brake": 2.0}
    bare = evaluate(Target.REAR, ShieldKind.NONE, p, seed=0)
    assert bare.crashed and bare.feasible and bare.failure and bare.robustness < 0
    cri = evaluate(Target.REAR, ShieldKind.CRI, p, seed=0)
    assert not cri.crashed and cri.robustness > 0 and cri.feasible is None


def test_search_resumes_and_refuses_other_settings(tmp_path):
    run = tmp_path / "s"
    study = run_search(run, "crossing", "rule", "random", 6, seed=1)
    first = rows(study)
    assert len(first) == 6 and (run / "evaluations.csv").read_text().count("\n") == 7
    study = run_search(run, "crossing", "rule", "random", 9, seed=1)
    again = rows(study)
    assert len(again) == 9 and again[:6] == first  # the same six, three more
    with pytest.raises(
        ValueError, match=r"other settings \(shield: the folder has 'rule', this command 'cri'\)"
    ):
        run_search(run, "crossing", "cri", "random", 9, seed=1)
    with pytest.raises(ValueError, match="--sampler must be one of"):
        run_search(run, "crossing", "rule", "bogus", 9, seed=1)
    moved = run_search(run, "crossing", "cri", "random", 2, seed=1, new=True)
    assert len(rows(moved)) == 2 and len(list(tmp_path.glob("s.old-*"))) == 1


def test_the_gp_sampler_searches_after_its_start_up_trials_with_the_same_seed_the_same_points(tmp_path):
    import optuna

    assert isinstance(make_sampler(Sampler.GP, 0), optuna.samplers.GPSampler)
    a = run_search(tmp_path / "a", "rear", "rule", "gp", 11)
    b = run_search(tmp_path / "b", "rear", "rule", "gp", 11)
    assert [t.state.name for t in a.trials] == ["COMPLETE"] * 11
    assert [t.params for t in a.trials] == [t.params for t in b.trials]  # the GP's 11th too


def test_a_trial_left_running_by_a_dead_process_is_run_again(tmp_path):
    run = tmp_path / "s"
    run_search(run, "rear", "floor", "tpe", 3)
    study = open_study(run, settings_for(Target.REAR, ShieldKind.FLOOR, Sampler.TPE, 0))
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    t = study.ask()
    t.suggest_float("v_kmh", 20.0, 80.0)
    t.set_user_attr("host", os.uname().nodename)
    t.set_user_attr("pid", int(dead.stdout))
    study = run_search(run, "rear", "floor", "tpe", 5)
    states = [s.state.name for s in study.trials]
    assert states.count("FAIL") == 1 and states.count("COMPLETE") == 5


def test_counterexample_round_trip_and_replay(tmp_path):
    p = {**_mid(Target.REAR), "v_kmh": 50.0, "gap": 40.0, "decel": 4.0, "t_brake": 2.0}
    ev = evaluate(Target.REAR, ShieldKind.NONE, p, seed=3)
    cx = Counterexample(Target.REAR, ShieldKind.NONE, p, 3, ev.robustness, ev.feasible, ev.oracle_plan)
    path = tmp_path / "cx.yaml"
    path.write_text(cx.to_yaml())
    back = load(path)
    assert back == cx
    assert reproduces(back, replay(back))
    path.write_text(cx.to_yaml().replace("target: rear", "target: sideways"))
    with pytest.raises(ValueError, match="target must be one of"):
        load(path)


def test_report_first_failure_and_speedup():
    fail, miss = (True, True), (False, False)
    s = [
        SearchRows("rear", "cri", "tpe", 0, (miss, fail, fail)),
        SearchRows("rear", "cri", "random", 0, (miss, miss, (True, False))),
    ]
    assert s[0].first_failure(3) == 2 and s[1].first_failure(3) == 4  # none: budget + 1
    assert s[1].counts(3) == (0, 1)
    by = {r.sampler: r for r in summarise(s, 3)}
    assert by["tpe"].speedup == 2.0 and by["random"].speedup is None
    assert by["tpe"].failures_per_100 == pytest.approx(200 / 3, abs=0.01)
    assert by["random"].first_failures == ">3" and by["random"].infeasible_per_100 == pytest.approx(33.33)
    # both medians censored (no failure within the budget): no speedup to report (not 1x)
    none = [SearchRows("merge", "cri", sm, 0, (miss, miss, miss)) for sm in ("tpe", "random")]
    assert [r.speedup for r in summarise(none, 3)] == [None, None]


def test_cli_errors_are_one_line(tmp_path):
    one_error_line(
        run_cli("falsify", "--target", "nope", "--run-dir", str(tmp_path / "x")), "--target", "nope"
    )
    one_error_line(
        run_cli("falsify", "--target", "rear", "--shield", "none", "--run-dir", str(tmp_path / "x")),
        "--shield none",
    )
    one_error_line(
        run_cli("falsify", "--target", "rear", "--budget", "0", "--run-dir", str(tmp_path / "x")), "--budget"
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: 1\ntarget: rear\nshield: cri\nparams: {}\nseed: 0\nrobustness: 1.0\n")
    one_error_line(run_cli("rollout", "--scenario", str(bad)), "params.v_kmh: missing")
    one_error_line(run_cli("rollout", "--scenario", str(tmp_path / "none.yaml")), "cannot read")


def _corpus() -> list[Path]:
    return sorted(CORPUS.glob("*/*.yaml"))


@pytest.mark.parametrize("path", _corpus(), ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_corpus_replays(path):
    """``known/``: documented feasible failures, still failing as recorded; ``fixed/``: no collision now."""
    cx = load(path)
    ev = replay(cx)
    if path.parent.name == "known":
        assert ev.crashed and ev.feasible and reproduces(cx, ev), (ev.robustness, cx.robustness)
    else:
        assert path.parent.name == "fixed", path
        assert not ev.crashed and ev.robustness > 0


@pytest.mark.slow
def test_cli_search_killed_then_resumed_and_replay_with_figure(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "agents.cli", "falsify", "--target", "crossing", "--shield", "rule"]
    cmd += ["--sampler", "cmaes", "--budget", "400", "--run-dir", str(run)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = run / "study.journal"
    deadline = time.time() + 60
    while time.time() < deadline and (not journal.exists() or journal.read_text().count('"state":1') < 8):
        time.sleep(0.5)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    r = run_cli(
        "falsify",
        "--target",
        "crossing",
        "--shield",
        "rule",
        "--sampler",
        "cmaes",
        "--budget",
        "20",
        "--run-dir",
        str(run),
    )
    assert r.returncode == 0, r.stderr
    table = (run / "evaluations.csv").read_text().strip().splitlines()
    assert len(table) - 1 == 20  # the killed run's finished evaluations, and the rest
    found = sorted((run / "counterexamples").glob("*.yaml"))
    assert found, "the rule shield collides on the crossing target within 20 evaluations"
    r = run_cli("rollout", "--scenario", str(found[0]), "--record")
    assert r.returncode == 0 and "reproduced" in r.stdout, r.stdout + r.stderr
    assert found[0].with_suffix(".png").stat().st_size > 1000


def test_campaign_runs_resumes_and_reports(tmp_path):
    out = tmp_path / "campaign"
    args = ["-m", "agents.falsify.campaign", "--out", str(out), "--targets", "rear", "--shields", "cri"]
    args += ["--samplers", "random", "--seeds", "0", "--budget", "3", "--long", "0"]
    r = run_python(*args, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = (out / "runs/rear/cri/random-s0/evaluations.csv").read_text().strip().splitlines()
    assert len(rows) == 4  # header + 3 evaluations
    report = (out / "report.md").read_text()
    assert "| rear | cri | random | 1 |" in report and (out / "falsify.png").exists()
    again = run_python(*args, timeout=300)  # everything done: resumes, runs nothing new
    evaluations = out / "runs/rear/cri/random-s0/evaluations.csv"
    assert again.returncode == 0 and evaluations.read_text().count("\n") == 4
    one_error_line(run_python(*args[:6], "--shields", "magic", timeout=60), "--shields", "magic")


def test_replay_table_totals_the_searches():
    from agents.falsify.replay import Tally, table

    got = table([Tally("a", 100, 4, 1, 3, 0), Tally("b", 50, 0, 2, 0, 2)]).splitlines()
    assert got[2:] == [
        "| a | 100 | 4 | 1 | 3 | 0 |",
        "| b | 50 | 0 | 2 | 0 | 2 |",
        "| all | 150 | 4 | 3 | 3 | 2 |",
    ]


def test_replay_reruns_a_recorded_search(tmp_path):
    # two searches of one evaluation each: a fixed CRI crossing counterexample recorded as a
    # failure (the replay calls it fixed) and the rule shield's known crossing failure recorded
    # as none (new); python -m agents.falsify.replay prints both and their total
    import csv
    import json
    from dataclasses import asdict

    from agents.falsify.replay import read_points
    from agents.falsify.search import Sampler, settings_for

    names = [q.name for q in SPACES[Target.CROSSING]]
    folders = []
    for shield, cx, recorded in (
        ("cri", "fixed/crossing-cri-v3", True),
        ("rule", "known/crossing-rule", False),
    ):
        c = load(CORPUS / f"{cx}.yaml")
        folder = tmp_path / "runs" / "crossing" / shield / "tpe-s0"
        folder.mkdir(parents=True)
        made = settings_for(Target.CROSSING, ShieldKind(shield), Sampler.TPE, 0)
        (folder / "falsify.json").write_text(json.dumps(asdict(made)))
        with open(folder / "evaluations.csv", "w", newline="") as f:
            w = csv.DictWriter(f, ["number", "crashed", "feasible", "seed", *names])
            w.writeheader()
            w.writerow({"number": 0, "crashed": recorded, "feasible": recorded, "seed": c.seed, **c.params})
        assert [p.failed for p in read_points(folder)] == [recorded]
        folders.append(folder)
    r = run_python("-m", "agents.falsify.replay", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert f"| {folders[0]} | 1 | 1 | 0 | 1 | 0 |" in r.stdout
    assert f"| {folders[1]} | 1 | 0 | 1 | 0 | 1 |" in r.stdout
    assert "| all | 2 | 1 | 1 | 1 | 1 |" in r.stdout


def test_read_settings_and_search_folders(tmp_path):
    import json
    from dataclasses import asdict

    from agents.falsify.search import Sampler, read_settings, search_folders, settings_for

    made = settings_for(Target.REAR, ShieldKind.CRI, Sampler.RANDOM, 3)
    folder = tmp_path / "runs" / "rear" / "cri" / "random-s3"
    folder.mkdir(parents=True)
    (folder / "falsify.json").write_text(json.dumps(asdict(made)))
    (tmp_path / "runs" / "rear" / "cri" / "notes").mkdir()  # no falsify.json: not a search
    assert read_settings(folder) == made and search_folders(tmp_path) == [folder]
    (folder / "falsify.json").write_text(json.dumps({"target": "rear", "shield": "cri"}))
    with pytest.raises(ValueError, match=r"falsify\.json: not a search's settings \(missing 'action_set'\)"):
        read_settings(folder)


def test_replay_refuses_a_folder_without_searches(tmp_path):
    one_error_line(run_python("-m", "agents.falsify.replay", str(tmp_path)), str(tmp_path), "runs/")


def test_read_rows_types_and_orders_the_evaluations(tmp_path):
    from agents.falsify.search import read_rows

    (tmp_path / "evaluations.csv").write_text(
        "number,robustness,crashed,feasible,oracle_plan,crash_time,min_gap,seed,v_kmh,gap\n"
        "1,-0.5,True,True,u=-1@0.0s,3.2,0.0,11,40.0,12.5\n"
        "0,2.25,False,,,,2.25,10,30.0,20.0\n"
    )
    first, second = read_rows(tmp_path)
    assert (first.number, first.seed, first.crashed, first.feasible) == (0, 10, False, False)
    assert not first.failure
    assert first.robustness == 2.25 and first.params == {"v_kmh": 30.0, "gap": 20.0}
    assert (second.number, second.failure, second.robustness) == (1, True, -0.5)


def _write_search(folder: Path, rows: list[dict]) -> None:
    import csv
    import json
    from dataclasses import asdict

    from agents.falsify.search import Sampler, settings_for

    folder.mkdir(parents=True)
    made = settings_for(Target.REAR, ShieldKind.CRI, Sampler.RANDOM, 0)
    (folder / "falsify.json").write_text(json.dumps(asdict(made)))
    with open(folder / "evaluations.csv", "w", newline="") as f:
        w = csv.DictWriter(f, ["number", "crashed", "feasible", "oracle_plan", "seed", "v_kmh", "gap"])
        w.writeheader()
        w.writerows(rows)


def test_breakdown_counts_feasible_failures_per_value_and_bin(tmp_path):
    # five recorded evaluations in two searches: feasible failures at 35 and 61 km/h (avoided by
    # braking at 0.6 s and 1.2 s), an infeasible collision at 62 km/h, two successes
    row = lambda n, crashed, feasible, plan, v, gap: {  # noqa: E731
        "number": n,
        "crashed": crashed,
        "feasible": feasible,
        "oracle_plan": plan,
        "seed": n,
        "v_kmh": v,
        "gap": gap,
    }
    _write_search(
        tmp_path / "runs" / "rear" / "cri" / "random-s0",
        [
            row(0, True, True, "u=-1@0.6s", 35.0, 10.0),
            row(1, False, False, "", 45.0, 12.0),
        ],
    )
    _write_search(
        tmp_path / "runs" / "rear" / "cri" / "random-s1",
        [
            row(0, True, True, "u=-1@1.2s", 61.0, 10.0),
            row(1, True, False, "", 62.0, 20.0),
            row(2, False, False, "", 20.0, 10.0),
        ],
    )
    r = run_python("-m", "agents.falsify.breakdown", str(tmp_path), "--by", "v_kmh:20", "--by", "gap")
    assert r.returncode == 0, r.stderr
    assert "5 evaluations, 2 feasible failures" in r.stdout
    for line in ("| 20-40 | 1 | 2 |", "| 40-60 | 0 | 1 |", "| 60-80 | 1 | 2 |"):  # v_kmh bins
        assert line in r.stdout
    for line in ("| 10 | 2 | 3 |", "| 12 | 0 | 1 |", "| 20 | 0 | 1 |"):  # gap values
        assert line in r.stdout
    assert "| u=-1 | 2 |" in r.stdout  # both avoided by full braking
    bad = run_python("-m", "agents.falsify.breakdown", str(tmp_path), "--by", "speed")
    assert bad.returncode == 2 and "--by speed: the searches have no such parameter" in one_error_line(bad)
    bad = run_python("-m", "agents.falsify.breakdown", str(tmp_path), "--by", "gap:0")
    assert bad.returncode == 2 and "width must be a positive number" in one_error_line(bad)
