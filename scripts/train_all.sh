#!/usr/bin/env bash
# Train every shipped policy (every configs/train_*.yaml, two at a time on two cores) and copy
# weights + manifests to models/<name>/: one `cri-shield train` sweep (agents/train/sweep.py).
# Re-running skips finished runs and resumes unfinished ones from their checkpoints.
#
# Usage (from anywhere; no activated venv needed):
#   bash scripts/train_all.sh            # uses the project's .venv/bin/cri-shield
#   bash scripts/train_all.sh --dry-run  # prints the command, runs nothing
#   CLI=/path/to/cri-shield bash scripts/train_all.sh
# Without .venv/bin/cri-shield (and no CLI=...) it stops with one line and exit status 1. The
# sweep prints one line per finished run (a failed one on stderr, with its error) and exits 1
# if any run failed, after all ran; runs/train/<name>/sweep.json records every run's status.
set -euo pipefail
cd "$(dirname "$0")/.."
dry=0
case "${1:-}" in
  --dry-run) dry=1 ;;
  "") ;;
  *) echo "error: unknown argument $1 (usage: bash scripts/train_all.sh [--dry-run])" >&2; exit 2 ;;
esac
if [[ -z "${CLI:-}" ]]; then
  if [[ -x .venv/bin/cri-shield ]]; then
    CLI=.venv/bin/cri-shield
  else
    echo "error: no .venv/bin/cri-shield in $(pwd): install the project first (README, Set up) or set CLI=/path/to/cri-shield" >&2
    exit 1
  fi
fi
configs=(configs/train_*.yaml)
if [[ ! -e "${configs[0]}" ]]; then
  echo "error: no configs/train_*.yaml in $(pwd)" >&2
  exit 1
fi

cmd=("$CLI" train "${configs[@]}" --jobs 2 --models-dir models --no-progress)
if [[ $dry == 1 ]]; then
  echo "${cmd[*]}"
  exit 0
fi
exec "${cmd[@]}"
