#!/usr/bin/env bash
# Train every shipped policy (two at a time on two cores) and copy weights + manifests to models/.
# Re-running resumes unfinished runs from their checkpoints and skips finished ones.
set -euo pipefail
cd "$(dirname "$0")/.."
CLI=${CLI:-cri-shield}
lane() {
  for cfg in "$@"; do
    name=$(sed -n 's/^name: *//p' "$cfg")
    $CLI train "$cfg" --no-progress --out "runs/train/$name" > "runs/train_$name.log" 2>&1
    mkdir -p "models/$name"
    cp "runs/train/$name/policy.pth" "runs/train/$name/manifest.json" "models/$name/"
    echo "done $name"
  done
}
mkdir -p runs/train
lane configs/train_plain_highway.yaml configs/train_plain_merge.yaml configs/train_plain_intersection.yaml configs/train_observation_highway.yaml &
lane configs/train_shield_highway.yaml configs/train_plain_roundabout.yaml configs/train_plain_exit.yaml configs/train_reward_highway.yaml &
wait
