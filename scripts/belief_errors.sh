#!/usr/bin/env bash
# Belief quality of EVA-Gen runs: for each `<runs>/<env>` given and each EVA-Gen recipe, the mean
# over a run's last 10% of iterations of eva/diffusion_loss, eva/belief_error and
# eva/belief_error_top10 (from its train.csv), then mean ± std over the seeds found.
# Usage: scripts/belief_errors.sh runs-gud/pass/GUD runs-gud/secretroom/GUD
set -euo pipefail
echo "| env | algo | seeds | diffusion loss | belief error ‖ẑ − z‖ | belief error, top-10% g |"
echo "|---|---|---|---|---|---|"
for env in "$@"; do
  for algo in eva-gen eva-gen-wo-bf eva-gen-wo-cib eva-gen-wo-rsr; do
    [ -d "$env/$algo" ] || continue
    for csv in "$env/$algo"/seed*/train.csv; do
      awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
               { d[NR] = $col["eva/diffusion_loss"]; b[NR] = $col["eva/belief_error"]; t[NR] = $col["eva/belief_error_top10"] }
               END { n = NR - 1; k = int(n / 10); if (k < 1) k = 1
                     for (r = NR - k + 1; r <= NR; r++) { sd += d[r]; sb += b[r]; st += t[r] }
                     print sd / k, sb / k, st / k }' "$csv"
    done | awk -v env="${env#*/}" -v algo="$algo" '
      { for (i = 1; i <= 3; i++) { s[i] += $i; q[i] += $i * $i } }
      END { printf "| %s | %s | %d |", env, algo, NR
            for (i = 1; i <= 3; i++) { m = s[i] / NR; v = NR > 1 ? (q[i] - NR * m * m) / (NR - 1) : 0
                                       printf " %.3f ± %.3f |", m, sqrt(v > 0 ? v : 0) }
            print "" }'
  done
done
