#!/usr/bin/env python3
"""One Markdown row per completed run under ROOT (each directory whose summary.json says so;
the others are named on stderr), sorted by path: env, method label, seed, env steps, final
greedy SR %, final sampled SR %, best greedy SR %, the first greedy evaluation at SR >= 80% and
>= 90% (env steps), the iteration time (perf.csv's rollout_s + update_s summed: evaluations and
checkpoints left out) with the env-steps/s it gives, and how many processes ran the run (1 + its
resumes in meta.json).

Usage: scripts/run_rows.py ROOT
"""
import csv
import json
import os
import sys


def table(path):
    """The rows of a CSV file whose comment lines (`#`) are skipped, as dicts."""
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def first(evals, threshold):
    """The env steps of the first evaluation at SR >= threshold, or "never"."""
    hit = next((e for e in evals if float(e["eval/success_rate"]) >= threshold), None)
    return f"{int(hit['env_steps']) / 1e6:.2f} M" if hit else "never"


def row(run, summary):
    meta = json.load(open(os.path.join(run, "meta.json")))
    evals = table(os.path.join(run, "eval.csv"))
    perf = table(os.path.join(run, "perf.csv"))
    seconds = sum(float(p["perf/rollout_s"]) + float(p["perf/update_s"]) for p in perf)
    steps = summary["env_steps"]
    best = max(float(e["eval/success_rate"]) for e in evals)
    label = os.path.basename(os.path.dirname(run))
    cells = [
        summary["env"],
        label,
        str(summary["seed"]),
        f"{steps / 1e6:.1f} M",
        f"{100 * summary['final_eval']['success_rate']:.1f}",
        f"{100 * summary['final_sampled_eval']['success_rate']:.1f}",
        f"{100 * best:.1f}",
        first(evals, 0.8),
        first(evals, 0.9),
        f"{seconds / 60:.0f} min ({steps / seconds / 1e3:.1f} k env-steps/s)",
        str(1 + len(meta.get("resumes", []))),
    ]
    return "| " + " | ".join(cells) + " |"


def main(argv):
    if len(argv) != 1:
        sys.exit(__doc__)
    print("| env | method | seed | env steps | final greedy SR % | final sampled SR % | best greedy SR % "
          "| first greedy SR ≥ 80% | first greedy SR ≥ 90% | iteration time | processes |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for d, _, files in sorted(os.walk(argv[0])):
        if "summary.json" not in files:
            continue
        summary = json.load(open(os.path.join(d, "summary.json")))
        status = summary["status"]
        if status == "completed":
            print(row(d, summary))
        else:
            print(f"{d}: {status}, left out", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
