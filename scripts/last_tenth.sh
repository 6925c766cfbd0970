#!/usr/bin/env bash
# Mean of named train.csv columns over the last 10% of each run's iterations (rows with an empty
# cell are skipped for that column), one line per run directory.
# Usage: scripts/last_tenth.sh "train/success_rate train/length loss/entropy" runs/pass/PFS/*/seed*
set -euo pipefail
columns=$1
shift
for run in "$@"; do
  awk -F, -v cols="$columns" -v run="$run" '
    NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
    { line[NR] = $0 }
    END { n = NR - 1; k = int(n / 10); if (k < 1) k = 1
          m = split(cols, want, " "); printf "%s", run
          for (j = 1; j <= m; j++) {
            if (!(want[j] in col)) { printf " %s=missing", want[j]; continue }
            s = 0; c = 0
            for (r = NR - k + 1; r <= NR; r++) { split(line[r], f, ","); v = f[col[want[j]]]; if (v != "") { s += v; c++ } }
            printf " %s=%.3f", want[j], c ? s / c : 0 }
          print "" }' "$run/train.csv"
done
