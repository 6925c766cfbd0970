#!/usr/bin/env python3
"""Training cost per env step of each recipe relative to a baseline, from the runs' perf.csv.

For every run directory under RUNS (those with a perf.csv), an iteration's wall time is the
difference of consecutive `env_steps / perf/sps` (perf/sps is the run's cumulative rate, so a
resumed run is read from its last start only), divided by its env steps; the median over
iterations (robust to the evaluation iterations and to a busy machine) is the run's cost. Per
(env, algorithm): the median over seeds, microseconds per env step, the rollout and update
shares (perf/rollout_s, perf/update_s) and the ratio to BASELINE on the same env. Runs that
were resumed are skipped (their perf/sps restarts at each resume).

Usage: scripts/recipe_cost.py RUNS [BASELINE]   (BASELINE defaults to mappo)
Prints a Markdown table.
"""
import csv
import json
import statistics
import sys
from pathlib import Path


def run_cost(run: Path):
    """Median (total, rollout, update) seconds per env step of a run started once, or None."""
    meta = json.loads((run / "meta.json").read_text()) if (run / "meta.json").exists() else {}
    if meta.get("resumes"):
        return None  # perf/sps restarts at every resume: only single-process runs are read
    rows = list(csv.DictReader(line for line in (run / "perf.csv").open() if not line.startswith("#")))
    costs, rollout, update = [], [], []
    prev_steps, prev_elapsed = 0, 0.0
    for r in rows:
        steps, sps = int(r["env_steps"]), float(r["perf/sps"])
        elapsed = steps / sps  # seconds since the start (a fresh run starts at 0 env steps)
        n = steps - prev_steps
        if n > 0 and elapsed > prev_elapsed:
            costs.append((elapsed - prev_elapsed) / n)
            rollout.append(float(r["perf/rollout_s"]) / n)
            update.append(float(r["perf/update_s"]) / n)
        prev_steps, prev_elapsed = steps, elapsed
    if not costs:
        return None
    return statistics.median(costs), statistics.median(rollout), statistics.median(update)


def main():
    root = Path(sys.argv[1])
    baseline = sys.argv[2] if len(sys.argv) > 2 else "mappo"
    cells = {}
    for perf in sorted(root.rglob("perf.csv")):
        run = perf.parent  # <root>/<task>/<preset>/<algo>/seed<k>
        parts = run.relative_to(root).parts
        if len(parts) < 4:
            continue
        env, algo = f"{parts[-4]}/{parts[-3]}", parts[-2]
        cost = run_cost(run)
        if cost:
            cells.setdefault((env, algo), []).append(cost)
    print(f"| env | algorithm | seeds | µs per env step (median over seeds) | rollout µs | update µs | vs {baseline} |")
    print("|---|---|---|---|---|---|---|")
    for (env, algo), runs in sorted(cells.items()):
        med = [statistics.median(c[k] for c in runs) * 1e6 for k in range(3)]
        base = cells.get((env, baseline))
        ratio = med[0] / (statistics.median(c[0] for c in base) * 1e6) if base else float("nan")
        print(f"| {env} | {algo} | {len(runs)} | {med[0]:.0f} | {med[1]:.0f} | {med[2]:.0f} | {ratio:.2f}× |")


if __name__ == "__main__":
    main()
