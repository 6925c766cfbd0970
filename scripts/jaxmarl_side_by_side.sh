#!/usr/bin/env bash
# JaxMARL's IPPO-RNN on SMAX 3m beside evagen at the same settings (configs/jaxmarl_ippo_rnn.toml
# on 3m/dense): each repeat runs JaxMARL on 1 core (taskset) and on both, then `evagen bench
# train` with the shared trunk (the config's hidden heads, JaxMARL's), with linear heads on it
# and with two networks, 1 and 2 threads, 8 updates of 128 envs × 128 steps each (131,072 env
# steps, as JaxMARL's run). One TSV row per run:
#   side variant threads env_steps_per_s seconds compile_s
# Setup (outside the repository; JaxMARL's baselines are not in its pip package):
#   python3 -m venv ../jaxmarl-venv
#   ../jaxmarl-venv/bin/pip install jaxmarl==0.2.0 "jax[cpu]==0.5.3" jaxlib==0.5.3 hydra-core omegaconf wandb
#   and a FLAIROx/JaxMARL checkout whose baselines/IPPO/ippo_rnn_smax.py uses jaxmarl 0.2.0's API.
# Usage: scripts/jaxmarl_side_by_side.sh EVAGEN_BIN JAXMARL_PYTHON JAXMARL/baselines/IPPO [REPEATS] > rows.tsv
set -euo pipefail
evagen=$1
python=$2
baselines=$3
repeats=${4:-3}
here=$(cd "$(dirname "$0")/.." && pwd)

num() { sed -n "s/.*\"$1\": \([-0-9.e+]*\).*/\1/p" | head -n 1; }

for ((r = 0; r < repeats; r++)); do
  for cores in 1 2; do
    pin=()
    [ "$cores" = 1 ] && pin=(taskset -c 0)
    json=$(WANDB_MODE=disabled "${pin[@]}" "$python" "$here/scripts/jaxmarl_ippo_rnn.py" "$baselines" --updates 8 2>/dev/null | tail -n 1)
    printf 'jaxmarl\tshared-trunk\t%s\t%s\t%s\t%s\n' "$cores" "$(num env_steps_per_s <<< "$json")" \
      "$(num seconds <<< "$json")" "$(num compile_s <<< "$json")"
  done
  for variant in shared-trunk linear-heads two-nets; do
    case $variant in
      shared-trunk) keys=() ;;
      linear-heads) keys=(--set network.head_hidden=0) ;;
      two-nets) keys=(--set network.shared_trunk=false) ;;
    esac
    for threads in 1 2; do
      json=$("$evagen" bench train --config "$here/configs/jaxmarl_ippo_rnn.toml" "${keys[@]}" \
        --set "threads=$threads" --iterations 8 --json)
      printf 'evagen\t%s\t%s\t%s\t%s\t-\n' "$variant" "$threads" "$(num env_steps_per_s <<< "$json")" \
        "$(num seconds <<< "$json")"
    done
  done
done
