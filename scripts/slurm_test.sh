#!/usr/bin/env bash
# A real SLURM check of `evagen sweep slurm` on this one machine (needs root and Debian's
# packages): installs slurm-wlm and munge if missing, writes a single-node slurm.conf for
# localhost, starts munged, slurmctld and slurmd, submits a 3-task array of a tiny sweep through
# the generated sbatch script, waits, and checks that the three runs' summaries say completed.
# Usage: scripts/slurm_test.sh [BIN]   (BIN: the evagen binary, default target/release/evagen)
# Time limit: 10 minutes for the array. Leaves the daemons running; `pkill slurmd slurmctld munged`.
set -euo pipefail
bin=$(realpath "${1:-target/release/evagen}")
root=$(pwd)
work=$(mktemp -d /tmp/evagen-slurm.XXXXXX)
host=$(hostname -s)

if ! command -v slurmctld > /dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends slurm-wlm munge
fi
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
[ -f /etc/munge/munge.key ] || mungekey --create 2> /dev/null || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1
chown -R munge:munge /etc/munge /run/munge 2> /dev/null || true
chmod 400 /etc/munge/munge.key
pgrep -x munged > /dev/null || munged --force || pgrep -x munged > /dev/null
cat > /etc/slurm/slurm.conf << EOF
ClusterName=evagen
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ReturnToService=2
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
rm -f /etc/slurm/cgroup.conf   # the default (autodetected cgroup v1 here); 22.05 has no "disabled"
pgrep -x slurmctld > /dev/null || slurmctld
pgrep -x slurmd > /dev/null || slurmd
for _ in $(seq 30); do sinfo -h -o %T 2> /dev/null | grep -qE "idle|mixed" && break; sleep 1; done
sinfo

cat > "$work/tiny.toml" << EOF
name = "slurm-tiny"
steps = 200
seeds = [0, 1, 2]
envs = ["pass/CRB"]
out = "$work/runs"
set = ["n_envs=2", "rollout_len=50", "eval_interval=100", "eval_episodes=1", "ppo.epochs=1"]
[[algos]]
algo = "mappo"
EOF
cd "$work"
"$bin" sweep slurm tiny.toml --partition debug --time 00:10:00 --out tiny.sbatch
cat tiny.sbatch
sbatch --wait tiny.sbatch
cd "$root"
for seed in 0 1 2; do
  summary="$work/runs/pass/CRB/mappo/seed$seed/summary.json"
  grep -q '"status": "completed"' "$summary" || { echo "run $seed did not complete"; exit 1; }
done
echo "SLURM array of 3 tasks: all summaries completed ($work)"
