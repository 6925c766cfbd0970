#!/usr/bin/env bash
# Markdown table of an evaluation sweep (scripts/eva_gen_eval_sweep.sh's TSV): per setting and
# algorithm, greedy and sampled SR % as mean ± std over runs with every run's value listed.
# Usage: scripts/eva_gen_sweep_table.sh sweep.tsv
set -euo pipefail
python3 - "$1" <<'PY'
import csv, statistics, sys
from collections import OrderedDict
rows = list(csv.DictReader(open(sys.argv[1]), delimiter="\t"))
cells = OrderedDict()
for r in rows:
    algo = r["run"].rstrip("/").split("/")[-2]
    cells.setdefault((r["setting"], algo), {}).setdefault(r["policy"], []).append(100 * float(r["success_rate"]))
def fmt(v):
    sd = f" ± {statistics.stdev(v):.1f}" if len(v) > 1 else ""
    return f"{statistics.mean(v):.1f}{sd} ({', '.join(f'{x:.0f}' for x in v)})"
print("| setting | algo | runs | greedy SR % (per run) | sampled SR % (per run) |")
print("|---|---|---|---|---|")
for (setting, algo), by in cells.items():
    print(f"| `{setting}` | {algo} | {len(by['greedy'])} | {fmt(by['greedy'])} | {fmt(by['sample'])} |")
PY
