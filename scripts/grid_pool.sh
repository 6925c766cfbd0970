# Shared by the grid scripts: runs `launch ENV ALGO SEED` (defined by the sourcing script, with
# every variable it reads exported) for each env × algo × seed, `workers` at a time (one heavy
# job per core), skipping runs whose summary says completed and resuming those with checkpoints
# (`launch` sees `dir` and `resuming`).
# Usage: source scripts/grid_pool.sh; grid_pool "ENVS" "ALGOS" "SEEDS" WORKERS
grid_pool() {
  local envs=$1 algos=$2 seeds=$3 workers=$4 jobs=()
  for seed in $seeds; do
    for env in $envs; do
      for algo in $algos; do
        jobs+=("$env $algo $seed")
      done
    done
  done
  printf '%s\n' "${jobs[@]}" | xargs -P "$workers" -I{} bash -c 'grid_job "$@" > /dev/null 2>&1' _ {}
}

grid_job() {
  read -r env algo seed <<<"$1"
  dir="$out/$env/$algo/seed$seed"
  if [ -f "$dir/summary.json" ] && grep -q '"status": "completed"' "$dir/summary.json"; then
    return
  fi
  if [ -d "$dir/checkpoints" ]; then
    "$bin" train --resume "$dir" --steps "$steps"
  else
    launch "$env" "$algo" "$seed"
  fi
}
export -f grid_job
