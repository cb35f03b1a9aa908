#!/usr/bin/env bash
# Stop the private cluster .ci/slurm-up.sh started from the same folder (first argument or
# FOAMFLOW_SLURM_DIR, default /tmp/foamflow-slurm): cancel its jobs, then stop slurmd, slurmctld
# and munged by the pids in their pid files (SIGTERM, SIGKILL after a bounded wait), and remove
# the folder. Stopping a cluster that is not running is not an error (CI calls it whatever happens).
set -uo pipefail

dir=${1:-${FOAMFLOW_SLURM_DIR:-/tmp/foamflow-slurm}}
[ -d "$dir" ] || { echo "slurm-down: no cluster in $dir"; exit 0; }

alive() { [ -e "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

if alive "$dir/run/slurmctld.pid"; then
  # The jobs' processes (slurmstepd and the tasks) outlive slurmd: end them first.
  SLURM_CONF="$dir/slurm.conf" timeout 10 scancel --quiet --user="$(id -un)" 2>/dev/null || true
  for _ in $(seq 50); do
    [ -z "$(SLURM_CONF="$dir/slurm.conf" timeout 5 squeue -h -o %i 2>/dev/null)" ] && break
    sleep 0.2
  done
fi

status=0
for name in slurmd slurmctld munged; do
  pidfile="$dir/run/$name.pid"
  alive "$pidfile" || continue
  pid=$(cat "$pidfile")
  kill -TERM "$pid" 2>/dev/null
  for _ in $(seq 100); do
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  if kill -0 "$pid" 2>/dev/null; then
    echo "slurm-down: $name (pid $pid) did not stop within 10 s: killing it" >&2
    kill -KILL "$pid" 2>/dev/null || status=1
  fi
done
rm -rf "$dir"
echo "slurm-down: stopped the cluster of $dir"
exit $status
