#!/usr/bin/env bash
# A real single-node Slurm on this machine, for the sweep's Slurm test and for trying
# `rlscape sweep --slurm --submit` without a cluster.
#
#   scripts/slurm-local.sh up     install slurm-wlm and munge if missing (Debian, as root),
#                                 start munged, slurmctld and slurmd on localhost, wait for the
#                                 node to be idle, print the SLURM_CONF to export
#   scripts/slurm-local.sh down   stop the daemons it started (by their pid files)
#
# State, logs and the config live in $RLSCAPE_SLURM_DIR (default /tmp/rlscape-slurm).
set -euo pipefail
dir="${RLSCAPE_SLURM_DIR:-/tmp/rlscape-slurm}"
conf="$dir/slurm.conf"

up() {
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
      echo "slurm-local: slurm-wlm and munge are missing; install them (Debian: apt-get install slurm-wlm munge) as root" >&2
      exit 2
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
  fi
  mkdir -p "$dir/state" "$dir/spool" /run/munge
  chown munge:munge /run/munge 2>/dev/null || true
  if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    # as root munged needs --force; it warns about its log directory's owner and runs
    munged --force 2>/dev/null || munged -f
    for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
  fi
  host="$(hostname -s)"
  # the node may claim no more CPUs and memory than slurmd detects
  read -r cpus mem < <(slurmd -C | awk '{for (i = 1; i <= NF; i++) { split($i, kv, "="); if (kv[1] == "CPUs") c = kv[2]; if (kv[1] == "RealMemory") m = kv[2] }} END { print c, m }')
  cat >"$conf" <<EOF
ClusterName=local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF="$conf"
  running() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }
  running "$dir/slurmctld.pid" || slurmctld -f "$conf"
  running "$dir/slurmd.pid" || slurmd -f "$conf"
  for _ in $(seq 100); do
    if sinfo -h -o %T 2>/dev/null | grep -qx idle; then
      echo "export SLURM_CONF=$conf"
      return 0
    fi
    sleep 0.2
  done
  echo "slurm-local: the node did not come up idle; see $dir/slurmctld.log and $dir/slurmd.log" >&2
  exit 1
}

down() {
  for d in slurmd slurmctld; do
    if [ -f "$dir/$d.pid" ]; then
      kill "$(cat "$dir/$d.pid")" 2>/dev/null || true
      rm -f "$dir/$d.pid"
    fi
  done
}

case "${1:-}" in
  up) up ;;
  down) down ;;
  *) echo "usage: scripts/slurm-local.sh up|down" >&2; exit 2 ;;
esac
