#!/usr/bin/env bash
# Markdown table of a scripts/training_throughput.sh TSV: per workload, the median env-steps/s
# of each binary with its range over the repeats, their ratio, and the AFTER binary's median
# GFLOP/s, fraction of the matmul ceiling and time split (of the run with the median rate).
# Usage: scripts/throughput_table.sh runs.tsv
set -euo pipefail
echo "| workload | algo | env | E | threads | before: env-steps/s (range) | after: env-steps/s (range) | after / before | GFLOP/s | of ceiling | env / act / beliefs / adv. / EVA learner / update |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
awk -F'\t' '
  function median(list, n,    i, j, t, a) {
    split(list, a, " ")
    for (i = 1; i <= n; i++) for (j = i + 1; j <= n; j++) if (a[j] + 0 < a[i] + 0) { t = a[i]; a[i] = a[j]; a[j] = t }
    lo = a[1]; hi = a[n]
    return a[int((n + 1) / 2)]
  }
  function k(x) { return sprintf("%.1f k", x / 1000) }
  {
    key = $1 SUBSEP $2 SUBSEP $3 SUBSEP $4 SUBSEP $5
    if (!(key in seen)) { seen[key] = 1; order[++n] = key }
    rates[key, $6] = rates[key, $6] " " $7; count[key, $6]++
    if ($6 == "after") {
      row[key, $7] = $8 "\t" $9 "\t" $10 "\t" $11 "\t" $12 "\t" $13 "\t" $14 "\t" $15 "\t" $16
    }
  }
  END {
    for (i = 1; i <= n; i++) {
      key = order[i]; split(key, f, SUBSEP)
      b = median(rates[key, "before"], count[key, "before"]); blo = lo; bhi = hi
      a = median(rates[key, "after"], count[key, "after"]); alo = lo; ahi = hi
      split(row[key, a], r, "\t")
      tot = r[9]
      split_s = sprintf("%.0f / %.0f / %.0f / %.0f / %.0f / %.0f %%", 100 * r[3] / tot, 100 * r[4] / tot, 100 * r[5] / tot,
                        100 * r[6] / tot, 100 * r[7] / tot, 100 * r[8] / tot)
      printf "| %s | %s | %s | %s | %s | %s (%s–%s) | %s (%s–%s) | %.2f× | %.1f | %.0f %% | %s |\n",
        f[1], f[2], f[3], f[4], f[5], k(b), k(blo), k(bhi), k(a), k(alo), k(ahi), a / b, r[1], 100 * r[2], split_s
    }
  }' "$1"
