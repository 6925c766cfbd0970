#!/usr/bin/env bash
# Markdown table of the uniform-twin comparison (eva.compare_uniform runs): per task, the
# held-out flow-belief errors of the value-weighted denoiser and of its uniformly trained twin
# over the last 10% of iterations (scripts/last_tenth.sh), overall and on the top-10%-g samples,
# with the twin's excess error in % per seed (positive: value weighting is more accurate).
# Usage: scripts/heldout_table.sh RUN_DIR...   (run directories ending in <task>/<preset>/<algo>/seed<k>)
set -euo pipefail
"$(dirname "$0")/last_tenth.sh" \
  "eva/heldout_error eva/heldout_error_top10 eva/heldout_error_uniform eva/heldout_error_uniform_top10" "$@" |
python3 -c '
import re, sys
from collections import OrderedDict
tasks = OrderedDict()
for line in sys.stdin:
    run, *fields = line.split()
    v = dict(re.findall(r"(\S+)=(\S+)", " ".join(fields)))
    task = "/".join(run.rstrip("/").split("/")[-4:-2])
    tasks.setdefault(task, []).append([float(v["eva/heldout_error" + k]) for k in ("", "_top10", "_uniform", "_uniform_top10")])
mean = lambda xs: sum(xs) / len(xs)
print("| task | seeds | error, weighted | error, uniform twin | twin excess % per seed | top-10% g, weighted | top-10% g, uniform twin | twin excess % per seed |")
print("|---|---|---|---|---|---|---|---|")
for task, rows in tasks.items():
    col = lambda k: [r[k] for r in rows]
    excess = lambda w, u: ", ".join(f"{100 * (b - a) / b:+.1f}" for a, b in zip(col(w), col(u)))
    print(f"| {task} | {len(rows)} | {mean(col(0)):.3f} | {mean(col(2)):.3f} | {excess(0, 2)} | {mean(col(1)):.3f} | {mean(col(3)):.3f} | {excess(1, 3)} |")
'
