#!/usr/bin/env bash
# Evaluation-time sweeps of trained EVA-Gen runs (results/eva_gen_gridworld.md): success against
# the DDIM steps K', the bandwidth B (bits per message dimension = B / (agents × msg_dim) when
# eva.msg_bits = 0) and the channel stressors, greedy and sampled, each on EPISODES fixed-seed
# episodes of every run's newest checkpoint. Nothing is retrained: `evagen eval --set` changes
# only keys that no trained network depends on.
# Usage: scripts/eva_gen_eval_sweep.sh RUN_DIR... > sweep.tsv   (EPISODES defaults to 128,
#        BIN to target/release/evagen)
set -euo pipefail
bin=${BIN:-target/release/evagen}
episodes=${EPISODES:-128}
settings=(
  "eva.ddim_steps=1" "eva.ddim_steps=2" "eva.ddim_steps=5" "eva.ddim_steps=10"
  "eva.bandwidth_bits=16" "eva.bandwidth_bits=32" "eva.bandwidth_bits=64" "eva.bandwidth_bits=128"
  "eva.drop_prob=0.3" "eva.noise_std=0.5" "eva.drop_prob=0.3,eva.noise_std=0.5"
)
printf 'run\tsetting\tpolicy\tsuccess_rate\treturn\tlength\n'
for dir in "$@"; do
  for setting in "${settings[@]}"; do
    sets=()
    IFS=',' read -ra keys <<<"$setting"
    for k in "${keys[@]}"; do sets+=(--set "$k"); done
    for policy in greedy sample; do
      flag=(); [ "$policy" = sample ] && flag=(--sample)
      "$bin" eval --run "$dir" --episodes "$episodes" "${sets[@]}" "${flag[@]}" --json |
        python3 -c 'import json,sys; e=json.load(sys.stdin)["eval"]; print("\t".join(sys.argv[1:]+["%.4f"%e["success_rate"],"%.2f"%e["mean_return"],"%.1f"%e["mean_length"]]))' \
          "$dir" "$setting" "$policy"
    done
  done
done
