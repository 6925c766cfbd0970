#!/usr/bin/env python3
"""Final evaluation of run directories, grouped by sweep and env (results/combat_rules.md).

For every run directory (one holding `summary.json`) under each ROOT, reads the last row of its
`eval.csv` and prints one Markdown row per (ROOT, env): mean ± std over the seeds of the chosen
`eval.csv` columns, with the seed count.

    python3 scripts/final_eval.py ROOT... [--columns success_rate return length allies_alive]
    python3 scripts/final_eval.py ROOT... --curve return   # one column at every evaluation
"""

import argparse
import csv
import json
import statistics
from pathlib import Path


def evals(run):
    """Every row of a run's eval.csv as {column: float} (its `#` provenance line skipped)."""
    with open(run / "eval.csv") as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        return [{k.removeprefix("eval/"): float(v) for k, v in row.items()} for row in rows]


def cell(values):
    mean = statistics.fmean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{mean:.2f} ± {std:.2f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+", type=Path)
    parser.add_argument("--columns", nargs="+",
                        default=["success_rate", "return", "length", "allies_alive", "enemies_killed"])
    parser.add_argument("--curve", metavar="COLUMN", help="print COLUMN at every evaluation instead")
    args = parser.parse_args()
    groups = {}
    for root in args.roots:
        for summary in sorted(root.rglob("summary.json")):
            env = json.loads(summary.read_text())["env"]
            groups.setdefault((root, env), []).append(evals(summary.parent))
    if args.curve:
        steps = [int(r["env_steps"]) for r in next(iter(groups.values()))[0]]
        print(f"`{args.curve}` at each evaluation (env steps), mean ± std over the seeds:\n")
        print("| runs | env | seeds | " + " | ".join(f"{s // 1000}k" for s in steps) + " |")
        print("|---|---|---|" + "---|" * len(steps))
        for (root, env), runs in groups.items():
            cells = [cell([r[k][args.curve] for r in runs]) for k in range(len(steps))]
            print(f"| {root} | {env} | {len(runs)} | " + " | ".join(cells) + " |")
        return
    print("| runs | env | seeds | env steps | " + " | ".join(args.columns) + " |")
    print("|---|---|---|---|" + "---|" * len(args.columns))
    for (root, env), runs in groups.items():
        last = [r[-1] for r in runs]
        cells = [cell([e[c] for e in last]) for c in args.columns]
        print(f"| {root} | {env} | {len(runs)} | {int(last[0]['env_steps'])} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
