#!/usr/bin/env bash
# Train every shipped policy (every configs/train_*.yaml, two at a time on two cores) and copy
# weights + manifests to models/. Re-running resumes unfinished runs from their checkpoints.
#
# Usage (from anywhere; no activated venv needed):
#   bash scripts/train_all.sh            # uses the project's .venv/bin/cri-shield
#   bash scripts/train_all.sh --dry-run  # prints the commands, runs nothing
#   CLI=/path/to/cri-shield bash scripts/train_all.sh
# Without .venv/bin/cri-shield (and no CLI=...) it stops with one line and exit status 1; a
# training that fails is named on stderr (its log: runs/train_<name>.log) and the exit status is 1.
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

lane() {
  local status=0 cfg name
  for cfg in "$@"; do
    name=$(sed -n 's/^name: *//p' "$cfg")
    if [[ $dry == 1 ]]; then
      echo "$CLI train $cfg --no-progress --out runs/train/$name; cp runs/train/$name/{policy.pth,manifest.json} models/$name/"
      continue
    fi
    if $CLI train "$cfg" --no-progress --out "runs/train/$name" > "runs/train_$name.log" 2>&1; then
      mkdir -p "models/$name"
      cp "runs/train/$name/policy.pth" "runs/train/$name/manifest.json" "models/$name/"
      echo "done $name"
    else
      echo "failed $name (see runs/train_$name.log)" >&2
      status=1
    fi
  done
  return $status
}

# two lanes: every other config each
a=() b=()
for i in "${!configs[@]}"; do
  if (( i % 2 == 0 )); then a+=("${configs[$i]}"); else b+=("${configs[$i]}"); fi
done
[[ $dry == 1 ]] || mkdir -p runs/train
lane "${a[@]}" & pa=$!
status=0
if (( ${#b[@]} )); then
  lane "${b[@]}" & pb=$!
  wait "$pb" || status=1
fi
wait "$pa" || status=1
exit $status
