#!/usr/bin/env bash
# Per run directory under DIRS: the named eval.csv columns at the first and the last evaluation
# (results/uavmec_baselines.md). Usage: scripts/eval_columns.sh "COL1 COL2 ..." DIR...
#   e.g. scripts/eval_columns.sh "eval/sr_ls eval/vr_ls eval/return" runs/uavmec
set -euo pipefail
cols=$1
shift
find "$@" -name eval.csv | sort | while read -r f; do
  awk -F, -v cols="$cols" -v run="$(dirname "$f")" '
    /^#/ { next }
    !seen++ { n = split(cols, want, " "); for (i = 1; i <= NF; i++) idx[$i] = i; next }
    seen == 2 { first = $0 }
    { last = $0; steps = $1 }
    END {
      split(first, a, ","); split(last, b, ",");
      line = run " @" steps;
      for (i = 1; i <= n; i++) line = line sprintf(" %s %.4f→%.4f", want[i], a[idx[want[i]]], b[idx[want[i]]]);
      print line
    }' "$f"
done
