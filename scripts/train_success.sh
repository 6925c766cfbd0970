#!/usr/bin/env bash
# Training-episode success per million env steps of one run directory (from its train.csv):
# prints "million episodes success_rate successes" rows, then the greedy evaluation curve
# ("env_steps:success_rate" from eval.csv).
# Usage: scripts/train_success.sh RUN_DIR
set -euo pipefail
dir=$1
awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
  { b = int($1 / 1000000); n[b] += $col["train/episodes"]; s[b] += $col["train/episodes"] * $col["train/success_rate"] }
  END { for (k in n) printf "%d %d %.4f %d\n", k, n[k], s[k] / n[k], s[k] + 0.5 }' "$dir/train.csv" | sort -n
awk -F, '/^#/ { next }
  !seen++ { for (i = 1; i <= NF; i++) col[$i] = i; next }
  { printf "%s%s:%s", (seen > 2 ? " " : ""), $col["env_steps"], $col["eval/success_rate"] } END { print "" }' "$dir/eval.csv"
