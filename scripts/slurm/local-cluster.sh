#!/usr/bin/env bash
# A one-node Slurm "cluster" on this machine, for trying the job arrays and for the tests:
#
#   scripts/slurm/local-cluster.sh start DIR    writes DIR/slurm.conf, starts munged, slurmctld
#                                               and slurmd (no systemd), waits until the node
#                                               is idle; prints "export SLURM_CONF=DIR/slurm.conf"
#   scripts/slurm/local-cluster.sh stop DIR     stops the three daemons by their PID files
#
# Needs root (slurmd runs jobs as their user) and Debian's slurm-wlm and munge packages
# (scripts/packages.txt). Everything the daemons write stays in DIR; ports are chosen free.
set -euo pipefail
cmd="${1:-}"; DIR="${2:-}"
[[ -n "$cmd" && -n "$DIR" ]] || { sed -n '2,11p' "$0"; exit 2; }
mkdir -p "$DIR"
DIR="$(cd "$DIR" && pwd)"

stop_pid() {  # stop_pid FILE: TERM, then KILL after 10 s
  [[ -f "$1" ]] || return 0
  local pid; pid="$(cat "$1")"
  kill "$pid" 2>/dev/null || { rm -f "$1"; return 0; }
  for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -9 "$pid" 2>/dev/null || true
  rm -f "$1"
}

case "$cmd" in
  start)
    for exe in munged slurmctld slurmd sbatch; do
      command -v "$exe" >/dev/null || [[ -x "/usr/sbin/$exe" ]] || {
        echo "local-cluster.sh: error: $exe not found: apt-get install slurm-wlm munge" >&2; exit 1; }
    done
    export PATH="$PATH:/usr/sbin"
    mkdir -p "$DIR/state" "$DIR/spool" "$DIR/munge"
    # munged: our own socket, key and files, so a system munged (if any) is left alone.
    [[ -f "$DIR/munge/munge.key" ]] || mungekey --create --keyfile="$DIR/munge/munge.key" >/dev/null 2>&1 \
      || dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
    chmod 700 "$DIR/munge"; chmod 600 "$DIR/munge/munge.key"
    munged --force --socket="$DIR/munge/munge.socket" --key-file="$DIR/munge/munge.key" \
      --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/munge/munged.log" \
      --seed-file="$DIR/munge/munged.seed"
    free_port() { /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
    ctld_port="$(free_port)"; slurmd_port="$(free_port)"
    cat >"$DIR/slurm.conf" <<CONF
ClusterName=vloc-local
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$DIR/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
# A job whose dependency can no longer be met (a failed step) is cancelled, not left pending.
DependencyParameters=kill_invalid_depend
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$DIR/slurm.conf"
    slurmctld -i -f "$SLURM_CONF"   # -i: ignore state from earlier runs
    slurmd -N localhost -f "$SLURM_CONF"
    for _ in $(seq 1 300); do
      state="$(sinfo -h -N -o %t 2>/dev/null | head -1 || true)"
      [[ "$state" == idle* ]] && { echo "export SLURM_CONF=$SLURM_CONF"; exit 0; }
      sleep 0.2
    done
    echo "local-cluster.sh: error: the node did not come up (state '${state:-?}'); see $DIR/*.log" >&2
    exit 1
    ;;
  stop)
    stop_pid "$DIR/slurmd.pid"
    stop_pid "$DIR/slurmctld.pid"
    stop_pid "$DIR/munge/munged.pid"
    ;;
  *) echo "local-cluster.sh: error: unknown command '$cmd' (start | stop)" >&2; exit 2 ;;
esac
