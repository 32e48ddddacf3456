"""What ``cri-shield falsify`` and ``rollout --scenario FILE`` do (the parser: :mod:`agents.cli`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from agents.falsify.episode import Evaluation
from agents.falsify.search import run_search


def cmd_falsify(args: argparse.Namespace) -> int:
    """Run or resume one search; print each collision and a closing summary line."""
    from agents.falsify.search import _settings

    t0 = time.time()
    # the search's settings once (one-line errors before anything), for every collision's file
    settings = _settings(args.target, args.shield, args.sampler, args.seed)

    def on_eval(number: int, params: dict[str, float], seed: int, ev: Evaluation) -> None:
        from agents.falsify.counterexample import save_collision

        if not ev.crashed:
            return
        path = save_collision(Path(args.run_dir), settings, number, params, seed, ev)
        kind = "failure (feasible)" if ev.feasible else "collision (infeasible)"
        print(f"# evaluation {number}: {kind}, robustness {ev.robustness:.3f} m -> {path}", flush=True)

    try:
        study = run_search(
            args.run_dir,
            args.target,
            args.shield,
            args.sampler,
            args.budget,
            seed=args.seed,
            new=args.new,
            on_eval=on_eval,
            argv=sys.argv[1:],
        )
    except RuntimeError as exc:  # evaluations keep failing: not bad input, exit status 1
        print(f"error: {exc}", file=sys.stderr)
        return 1
    feasible = sum(bool(t.user_attrs.get("crashed") and t.user_attrs.get("feasible")) for t in study.trials)
    print(
        f"# {len(study.trials)} trials, {feasible} feasible failures, best robustness "
        f"{study.best_value:.3f} m, {time.time() - t0:.0f} s; rows: {args.run_dir}/evaluations.csv"
    )
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Replay a counterexample file; exit 0 when it reproduces its robustness, else 1."""
    from agents.falsify.counterexample import animation, drawn, figure, load, replay, reproduces

    cx = load(args.scenario)
    ev = replay(cx)
    ok = reproduces(cx, ev)
    verdict = "reproduced" if ok else f"NOT reproduced (recorded {cx.robustness:.6f} m)"
    what = "collision" if ev.crashed else "no collision"
    print(
        f"# {args.scenario}: {cx.target} / {cx.shield}, seed {cx.seed}: {what}, "
        f"robustness {ev.robustness:.6f} m, {verdict}"
    )
    if args.record:
        d = drawn(cx)
        png = figure(cx, Path(args.scenario).with_suffix(".png"), d)
        gif = animation(cx, Path(args.scenario).with_suffix(".gif"), d)
        print(f"# figure: {png}; animation: {gif}")
    return 0 if ok else 1
