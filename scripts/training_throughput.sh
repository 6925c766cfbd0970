#!/usr/bin/env bash
# Training throughput of two `evagen` binaries, interleaved: for every workload below, each
# repeat runs `bench train --json` with the BEFORE binary, then with the AFTER one, so that
# drifts of a noisy machine hit both alike. Prints one TSV row per run:
#   workload algo env n_envs threads which env_steps_per_s gflops ceiling_fraction
#   env_s act_s belief_s advantage_s eva_learn_s update_s seconds
# (`-` where the binary does not report a field; a binary from before the time split reports
# only env-steps/s). Summarise with scripts/throughput_table.sh.
# Usage: scripts/training_throughput.sh BEFORE_BIN AFTER_BIN [REPEATS [WORKLOAD_REGEX]] > runs.tsv
# (WORKLOAD_REGEX keeps the workloads whose name matches: mlp, ippo-mlp, gru, gud, ippo-rnn, mace.)
# Run it from the repository root (the mace workload reads configs/mace.toml).
set -euo pipefail
before=$1
after=$2
repeats=${3:-3}
only=${4:-.*}

mlp="--env pass/CRB --algo mappo"
# MACE's GRU settings (issue: IPPO, tanh, GRU 64, 10 epochs, 1 minibatch, chunk 10, T = 300).
gru="--env pass/mace --algo ippo --set network.gru=true --set network.activation=tanh --set ppo.epochs=10"
gru+=" --set rollout_len=300 --set ppo.lr=7e-4 --set ppo.gae_lambda=0.97 --set ppo.entropy_coef=0.05"

# JaxMARL's IPPO-RNN settings on 3m (configs/jaxmarl_ippo_rnn.toml) as keys every binary
# reads, with two networks: no network.shared_trunk.
ippo_rnn="--env 3m/dense --algo ippo --set n_envs=128 --set rollout_len=128 --set ppo.lr=0.004"
ippo_rnn+=" --set ppo.clip=0.05 --set ppo.epochs=4 --set ppo.minibatches=4 --set ppo.value_coef=0.5"
ippo_rnn+=" --set ppo.value_loss=mse --set ppo.max_grad_norm=0.25 --set ppo.value_norm=false --set network.hidden=128"
ippo_rnn+=" --set network.layers=1 --set network.layer_norm=false --set network.input_norm=false"
ippo_rnn+=" --set network.gru=true --set network.chunk_len=128"

workloads=()
for threads in 1 2; do
  for envs in 8 32 64 128; do
    workloads+=("mlp|3|$mlp --set n_envs=$envs --set threads=$threads")
  done
  workloads+=("ippo-mlp|3|--env pass/CRB --algo ippo --set n_envs=32 --set threads=$threads")
  for envs in 8 32 64 128; do
    # Fewer timed iterations for the large batches (38,400 env steps each at 128 envs).
    iters=$([ "$envs" -ge 64 ] && echo 1 || echo 2)
    workloads+=("gru|$iters|$gru --set n_envs=$envs --set threads=$threads")
  done
  for algo in mappo eva-gen eva-gen-wo-bf eva-gen-wo-cib eva-gen-wo-rsr; do
    workloads+=("gud|3|--env pass/GUD --algo $algo --set n_envs=32 --set threads=$threads")
  done
  workloads+=("ippo-rnn|2|$ippo_rnn --set threads=$threads")
  # The MACE recipe at its own batch (E = 128, T = 300: 38,400 env steps an iteration).
  workloads+=("mace|1|--config configs/mace.toml --set threads=$threads")
done

field() { # field NAME JSON: a top-level or timing number of a pretty-printed report, or `-`.
  local v
  v=$(printf '%s\n' "$2" | sed -n "s/^ *\"$1\": \([-0-9.e+]*\),\{0,1\}$/\1/p" | head -n 1)
  echo "${v:--}"
}

for w in "${workloads[@]}"; do
  IFS='|' read -r name iters args <<< "$w"
  [[ $name =~ ^($only)$ ]] || continue
  for ((r = 0; r < repeats; r++)); do
    for which in before after; do
      bin=$before
      [ "$which" = after ] && bin=$after
      # shellcheck disable=SC2086
      json=$("$bin" bench train $args --iterations "$iters" --json)
      row="$name"
      for f in algo env; do row+=$'\t'$(printf '%s\n' "$json" | sed -n "s/^ *\"$f\": \"\(.*\)\",$/\1/p"); done
      row+=$'\t'$(field n_envs "$json")$'\t'$(echo "$args" | sed -n 's/.*threads=\([0-9]*\).*/\1/p')$'\t'$which
      for f in env_steps_per_s gflops ceiling_fraction env_s act_s belief_s advantage_s eva_learn_s update_s seconds; do
        row+=$'\t'$(field "$f" "$json")
      done
      echo "$row"
    done
  done
done
