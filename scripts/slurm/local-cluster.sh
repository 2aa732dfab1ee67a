#!/usr/bin/env bash
# A single-node Slurm on localhost, for testing scripts/slurm/eval-array.sbatch.
#
#   scripts/slurm/local-cluster.sh start   # install (apt, as root) if needed, start munged, slurmctld, slurmd
#   scripts/slurm/local-cluster.sh env     # print `export SLURM_CONF=...` for the client commands
#   scripts/slurm/local-cluster.sh stop    # stop the three daemons (by their pid files) and remove the state
#
# Everything lives in $BPC_SLURM_DIR (default /tmp/bpc-slurm-$UID): its own
# munge key and socket, slurm.conf on non-default ports (16817/16818), pid and
# log files, so it neither needs nor touches a system Slurm or munge.
# `start` exits 77 (the ctest skip code) with the reason when the daemons
# cannot be installed or started (no apt, not root, no network, a container
# that refuses them), and leaves nothing running in that case.
set -uo pipefail

D="${BPC_SLURM_DIR:-/tmp/bpc-slurm-$(id -u)}"
CONF="$D/slurm.conf"
SKIP=77

say() { echo "local-cluster: $*" >&2; }

stop_pidfile() {
  local f="$1"
  [ -f "$f" ] || return 0
  local pid
  pid="$(cat "$f" 2>/dev/null)"
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null
  fi
  rm -f "$f"
}

stop() {
  stop_pidfile "$D/slurmd.pid"
  stop_pidfile "$D/slurmctld.pid"
  stop_pidfile "$D/munged.pid"
  rm -rf "$D"
}

install_if_needed() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null &&
     command -v sbatch >/dev/null; then
    return 0
  fi
  if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
    say "SKIP: slurmctld/slurmd/munge are not installed and cannot be installed here (needs root and apt-get)"
    return 1
  fi
  say "installing slurmctld slurmd slurm-client munge with apt-get"
  export DEBIAN_FRONTEND=noninteractive
  if ! timeout 600 apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge >"$D.apt.log" 2>&1; then
    timeout 300 apt-get update >>"$D.apt.log" 2>&1
    if ! timeout 600 apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge >>"$D.apt.log" 2>&1; then
      say "SKIP: apt-get install failed (see $D.apt.log)"
      return 1
    fi
  fi
}

fail_start() {
  say "SKIP: $1"
  for f in "$D"/*.log; do [ -f "$f" ] && { say "--- $f"; tail -n 15 "$f" >&2; }; done
  stop
  exit $SKIP
}

start() {
  install_if_needed || exit $SKIP
  stop  # a previous, interrupted test
  mkdir -p "$D/state" "$D/spool" "$D/munge"
  chmod 700 "$D/munge"
  local host ncpu user
  host="$(hostname -s 2>/dev/null || hostname)"
  ncpu="$(nproc)"
  user="$(id -un)"

  # munge with a private key and socket.
  if command -v mungekey >/dev/null; then
    mungekey --create --keyfile="$D/munge/munge.key" --force >/dev/null 2>&1 || fail_start "mungekey failed"
  else
    dd if=/dev/urandom of="$D/munge/munge.key" bs=1 count=1024 status=none
  fi
  chmod 600 "$D/munge/munge.key"
  munged --force --key-file="$D/munge/munge.key" --socket="$D/munge/munge.socket" \
         --pid-file="$D/munged.pid" --log-file="$D/munged.log" --seed-file="$D/munge/munge.seed" \
         >/dev/null 2>&1 || fail_start "munged did not start"

  cat >"$CONF" <<EOF
ClusterName=bpclocal
SlurmctldHost=$host(127.0.0.1)
SlurmUser=$user
SlurmdUser=root
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$D/munge/munge.socket
StateSaveLocation=$D/state
SlurmdSpoolDir=$D/spool
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmctldLogFile=$D/slurmctld.log
SlurmdLogFile=$D/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=300
NodeName=$host NodeAddr=127.0.0.1 CPUs=$ncpu RealMemory=1000 State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
  export SLURM_CONF="$CONF"
  slurmctld -c -f "$CONF" >"$D/slurmctld.stdout" 2>&1 || fail_start "slurmctld did not start"
  slurmd -f "$CONF" -N "$host" >"$D/slurmd.stdout" 2>&1 || fail_start "slurmd did not start"
  # Wait for the node to come up.
  for _ in $(seq 60); do
    local st
    st="$(sinfo -h -N -o %t 2>/dev/null | head -n1)"
    case "$st" in idle*|mix*|alloc*) say "up: node $host ($ncpu CPUs), SLURM_CONF=$CONF"; return 0 ;; esac
    sleep 1
  done
  fail_start "the node did not become idle within 60 s (sinfo: $(sinfo -h -N 2>&1 | head -n1))"
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  env) echo "export SLURM_CONF=$CONF" ;;
  *) echo "usage: $0 start|stop|env" >&2; exit 2 ;;
esac
