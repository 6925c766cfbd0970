#!/usr/bin/env bash
# EVA-Gen, its three ablations and MAPPO on GridWorld presets that PPO can solve
# (results/eva_gen_gridworld.md). MAPPO runs configs/ppo_gridworld.toml; every EVA-Gen recipe the
# same file over configs/eva_gen.toml (identical PPO settings), and full EVA-Gen also trains the
# uniformly sampled twin denoiser (eva.compare_uniform, a measurement that changes nothing else).
# Runs go to $OUT/<task>/<preset>/<algo>/seed<k>/, one at a time per worker (one heavy job per
# core), skipping finished ones.
# Usage: scripts/eva_gen_gridworld.sh [STEPS [SEEDS [ENVS [ALGOS [WORKERS]]]]]
#   defaults: 1000000 "0 1 2 3 4" "pass/PFS" "eva-gen eva-gen-wo-bf eva-gen-wo-cib eva-gen-wo-rsr mappo" 2;
#   OUT defaults to runs/eva_gen_gridworld, BIN to target/release/evagen; EXTRA holds further
#   train arguments for every run (e.g. EXTRA="--set eva.ppo_sampling=uniform" with its own OUT).
# Summarise with: evagen report --sampled $OUT/<task>/<preset>
set -euo pipefail
steps=${1:-1000000}
seeds=${2:-"0 1 2 3 4"}
envs=${3:-"pass/PFS"}
algos=${4:-"eva-gen eva-gen-wo-bf eva-gen-wo-cib eva-gen-wo-rsr mappo"}
workers=${5:-2}
out=${OUT:-runs/eva_gen_gridworld}
bin=${BIN:-target/release/evagen}

source "$(dirname "$0")/grid_pool.sh"
launch() {
  local env=$1 algo=$2 seed=$3 configs
  case $algo in
    mappo) configs=(--config configs/ppo_gridworld.toml) ;;
    eva-gen) configs=(--config configs/eva_gen.toml --config configs/ppo_gridworld.toml --set eva.compare_uniform=true) ;;
    *) configs=(--config configs/eva_gen.toml --config configs/ppo_gridworld.toml) ;;
  esac
  # shellcheck disable=SC2086
  "$bin" train "${configs[@]}" $extra --env "$env" --algo "$algo" --seed "$seed" --steps "$steps" --out "$out"
}
export -f launch
extra=${EXTRA:-}
export out steps bin extra
grid_pool "$envs" "$algos" "$seeds" "$workers"
