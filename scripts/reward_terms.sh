#!/usr/bin/env bash
# A run's reward terms over time (from its train.csv), one markdown row per span of env steps:
# the means over the span's iterations of reward/extrinsic, reward/novelty and reward/hindsight
# (per agent and step, as logged), bonus/keys_seen at the span's last iteration, and the mean of
# train/success_rate over the span's iterations. An iteration belongs to the span that holds its
# env_steps - 1 (so 2,000,000 closes the first 2 M span; a last iteration past the budget opens
# a span of its own).
# Usage: scripts/reward_terms.sh RUN_DIR [SPAN_ENV_STEPS (default 2000000)]
set -euo pipefail
dir=$1
span=${2:-2000000}
awk -F, -v span="$span" '
  /^#/ { next }
  !header++ { for (i = 1; i <= NF; i++) col[$i] = i; next }
  {
    b = int(($col["env_steps"] - 1) / span)
    n[b]++; ext[b] += $col["reward/extrinsic"]; nov[b] += $col["reward/novelty"]
    hin[b] += $col["reward/hindsight"]; keys[b] = $col["bonus/keys_seen"]
    sr[b] += $col["train/success_rate"]
    if (b > last) last = b
  }
  END {
    print "| env steps | extrinsic | novelty | hindsight | keys seen | training SR % |"
    print "|---|---|---|---|---|---|"
    for (b = 0; b <= last; b++) if (n[b])
      printf "| %g–%g M | %.4f | %.4f | %.4f | %d | %.1f |\n", b * span / 1e6, (b + 1) * span / 1e6,
        ext[b] / n[b], nov[b] / n[b], hin[b] / n[b], keys[b], 100 * sr[b] / n[b]
  }' "$dir/train.csv"
