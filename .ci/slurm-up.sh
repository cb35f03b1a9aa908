#!/usr/bin/env bash
# Start a private single-node Slurm cluster on this machine, without systemd, as root: Debian 12's
# slurmctld, slurmd, slurm-client and munge (22.05; `apt-get install -y slurmctld slurmd
# slurm-client munge`). Everything (munge key and socket, slurm.conf, state, spool, pid files,
# logs) lives in one folder, by default /tmp/foamflow-slurm (first argument or
# FOAMFLOW_SLURM_DIR); nothing under /etc is used or changed. Point the Slurm commands at it with
#   export SLURM_CONF=/tmp/foamflow-slurm/slurm.conf
# and stop it with .ci/slurm-down.sh (same folder). docs/sweeps.md says how to try a sweep on it.
#
# The settings follow what was measured on the project's machine (issue 15): munged runs as root
# with its own key and socket (`AuthInfo=socket=...`); proctrack/linuxproc and task/none need no
# cgroups; no accounting storage (so no `sacct`); sched_min_interval=0 and batch_sched_delay=0
# start an array's tasks at once instead of every few seconds.
set -euo pipefail

dir=${1:-${FOAMFLOW_SLURM_DIR:-/tmp/foamflow-slurm}}
wait_seconds=${FOAMFLOW_SLURM_WAIT:-60}

fail() {
  echo "slurm-up: error: $*" >&2
  for log in "$dir"/log/*.log; do
    [ -e "$log" ] && { echo "== tail of $log" >&2; tail -n 20 "$log" >&2; }
  done
  exit 1
}

[ "$(id -u)" = 0 ] || fail "must run as root (slurmd and munged run as root here)"
for tool in munged slurmctld slurmd sinfo; do
  command -v "$tool" >/dev/null || fail "\`$tool\` not found: apt-get install -y slurmctld slurmd slurm-client munge"
done
for pidfile in "$dir"/run/*.pid; do
  if [ -e "$pidfile" ] && kill -0 "$(cat "$pidfile")" 2>/dev/null; then
    echo "slurm-up: error: a cluster already runs from $dir ($(basename "$pidfile" .pid) pid $(cat "$pidfile")): .ci/slurm-down.sh $dir stops it" >&2
    exit 1
  fi
done

start=$(date +%s%N)
rm -rf "$dir"
mkdir -p "$dir"/munge "$dir"/state "$dir"/spool "$dir"/log "$dir"/run
# munged refuses a key or socket folder that others can write.
chmod 700 "$dir" "$dir"/munge
dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$dir/munge/munge.key"

munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
  --pid-file="$dir/run/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge/munged.seed" \
  || fail "munged did not start"

cat >"$dir/slurm.conf" <<CONF
# A private single-node cluster made by .ci/slurm-up.sh; stopped by .ci/slurm-down.sh.
ClusterName=foamflow
SlurmctldHost=localhost
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerParameters=sched_min_interval=0,batch_sched_delay=0
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
NodeName=localhost CPUs=$(nproc) State=UNKNOWN
PartitionName=main Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"

slurmctld -f "$SLURM_CONF" || fail "slurmctld did not start"
slurmd -f "$SLURM_CONF" || fail "slurmd did not start"

deadline=$(($(date +%s) + wait_seconds))
until [ "$(sinfo -h -n localhost -o %T 2>/dev/null)" = idle ]; do
  [ "$(date +%s)" -lt "$deadline" ] ||
    fail "the node is not idle after ${wait_seconds} s (sinfo says: $(sinfo -h -n localhost -o %T 2>&1 || true))"
  sleep 0.2
done

ms=$((($(date +%s%N) - start) / 1000000))
echo "slurm-up: a single-node cluster ($(nproc) CPUs, partition main) is up in $((ms / 1000)).$(printf %03d $((ms % 1000))) s; use it with:"
echo "  export SLURM_CONF=$SLURM_CONF"
echo "stop it with: .ci/slurm-down.sh $dir"
