#!/usr/bin/env bash
# Training cost of recipes on one env relative to the first one: `evagen bench train --json`
# (one warm-up iteration, then ITERATIONS timed) for each algorithm in turn, REPEATS rounds
# interleaved so that a drifting machine hits all alike. Prints a Markdown table: median
# env-steps/s over the rounds with the range, µs per env step and the ratio to the first
# algorithm's cost.
# Usage: scripts/recipe_bench.sh ENV "ALGOS" [REPEATS [ITERATIONS]] [-- extra train args]
#   e.g. scripts/recipe_bench.sh urban/base "mappo cmimc explaboff eva-gen" 3 5 \
#          -- --config configs/uavmec.toml --set explaboff.start=100
set -euo pipefail
env=$1
algos=$2
repeats=${3:-3}
iterations=${4:-5}
shift $(( $# < 4 ? $# : 4 ))
[ "${1:-}" = "--" ] && shift
bin=${BIN:-target/release/evagen}
tsv=$(mktemp)
for rep in $(seq "$repeats"); do
  for algo in $algos; do
    rate=$("$bin" bench train --env "$env" --algo "$algo" --iterations "$iterations" --json "$@" \
      | python3 -c 'import json,sys; print(json.load(sys.stdin)["env_steps_per_s"])')
    printf '%s\t%s\t%s\n' "$algo" "$rep" "$rate" >> "$tsv"
  done
done
python3 - "$tsv" "$algos" "$env" << 'PY'
import statistics, sys
rows = [l.split("\t") for l in open(sys.argv[1]).read().split("\n") if l]
algos, env = sys.argv[2].split(), sys.argv[3]
rates = {a: sorted(float(r[2]) for r in rows if r[0] == a) for a in algos}
base = 1e6 / statistics.median(rates[algos[0]])
print(f"| {env} | env-steps/s, median (range) | µs per env step | cost vs {algos[0]} |")
print("|---|---|---|---|")
for a in algos:
    m = statistics.median(rates[a])
    print(f"| {a} | {m:.0f} ({rates[a][0]:.0f}–{rates[a][-1]:.0f}) | {1e6 / m:.0f} | {1e6 / m / base:.2f}× |")
PY
rm -f "$tsv"
