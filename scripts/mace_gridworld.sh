#!/usr/bin/env bash
# MACE vs IPPO vs MAPPO on the hold-door GridWorld tasks (results/mace_gridworld.md). Every run
# uses configs/mace.toml (MACE's official GridWorld settings); `ippo` is the same learner without
# the bonus, `mappo` the same with a centralised critic. Runs go to $OUT/<task>/<preset>/<algo>/
# seed<k>/, one at a time per worker (one heavy job per core), skipping finished ones.
# Usage: scripts/mace_gridworld.sh [STEPS [SEEDS [ENVS [ALGOS [WORKERS]]]]]
#   defaults: 24000000 "0 1 2" "pass/mace secretroom/mace multiroom/mace pass/GUD pass/TCB"
#             "mace ippo mappo" 2; OUT defaults to runs/mace_gridworld.
# Summarise with: evagen report --threshold 0.8 $OUT
set -euo pipefail
steps=${1:-24000000}
seeds=${2:-"0 1 2"}
envs=${3:-"pass/mace secretroom/mace multiroom/mace pass/GUD pass/TCB"}
algos=${4:-"mace ippo mappo"}
workers=${5:-2}
out=${OUT:-runs/mace_gridworld}
bin=${BIN:-target/release/evagen}

jobs=()
for env in $envs; do
  for seed in $seeds; do
    for algo in $algos; do
      jobs+=("$env $algo $seed")
    done
  done
done

run() {
  read -r env algo seed <<<"$1"
  dir="$out/$env/$algo/seed$seed"
  if [ -f "$dir/summary.json" ] && grep -q '"status": "completed"' "$dir/summary.json"; then
    return
  fi
  if [ -d "$dir/checkpoints" ]; then
    "$bin" train --resume "$dir" --steps "$steps"
  else
    "$bin" train --config configs/mace.toml --env "$env" --algo "$algo" --seed "$seed" \
      --set steps="$steps" --out "$out"
  fi
}
export -f run
export out steps bin
printf '%s\n' "${jobs[@]}" | xargs -P "$workers" -I{} bash -c 'run "$@" > /dev/null 2>&1' _ {}
