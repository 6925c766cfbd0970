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

source "$(dirname "$0")/grid_pool.sh"
launch() {
  "$bin" train --config configs/mace.toml --env "$1" --algo "$2" --seed "$3" --set steps="$steps" --out "$out"
}
export -f launch
export out steps bin
grid_pool "$envs" "$algos" "$seeds" "$workers"
