#!/usr/bin/env bash
# MAPPO and IPPO on the three UAV-MEC base maps (results/uavmec_baselines.md), beside the random
# and heuristic policies. Runs go to $OUT/<map>/<variant>/<algo>/seed<k>/ over configs/uavmec.toml,
# `workers` at a time (one heavy job per core), skipping finished ones.
# Usage: scripts/uavmec_baselines.sh [STEPS [SEEDS [ENVS [ALGOS [WORKERS]]]]]
#   defaults: 1000000 "0 1 2" "urban/base emergency/base dense/base" "mappo ippo" 2;
#   OUT defaults to runs/uavmec, BIN to target/release/evagen; EXTRA adds train arguments
#   (e.g. EXTRA="--set eval_interval=50000").
# Then: scripts/eval_columns.sh "eval/sr_ls eval/vr_ls eval/return" $OUT, evagen plot $OUT/<map>/<variant>
#   --column sr_ls --out F.png, evagen report $OUT/<map>/<variant> and evagen baseline ENVS.
set -euo pipefail
steps=${1:-1000000}
seeds=${2:-"0 1 2"}
envs=${3:-"urban/base emergency/base dense/base"}
algos=${4:-"mappo ippo"}
workers=${5:-2}
out=${OUT:-runs/uavmec}
bin=${BIN:-target/release/evagen}

source "$(dirname "$0")/grid_pool.sh"
launch() {
  "$bin" train --config configs/uavmec.toml --env "$1" --algo "$2" --seed "$3" --steps "$steps" --out "$out" ${EXTRA:-}
}
export -f launch
export out steps bin EXTRA
grid_pool "$envs" "$algos" "$seeds" "$workers"
