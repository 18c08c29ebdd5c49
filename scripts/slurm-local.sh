#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for trying and testing `orchard plan`'s job array:
# munged + slurmctld + slurmd on localhost, all CPUs in one partition `local`.
#
#   scripts/slurm-local.sh start   # installs slurm-wlm and munge (Debian/Ubuntu, apt) when missing
#   eval "$(scripts/slurm-local.sh env)"   # SLURM_CONF for sbatch/squeue/sinfo
#   sbatch --wait DIR/process.sbatch
#   scripts/slurm-local.sh stop
#
# Configuration, keys, state and logs live in $ORCHARD_SLURM_DIR (default: a folder under
# ${XDG_CACHE_HOME:-~/.cache}); nothing is written to /etc. The daemons run as the calling user
# (root in a container is fine). `status` prints sinfo; a daemon that does not come up within
# 30 s is an error showing the end of its log.
set -euo pipefail

DIR="${ORCHARD_SLURM_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/orchard-slurm}"
CONF="$DIR/slurm.conf"
HOST="$(hostname -s)"
USER_NAME="$(id -un)"

die() { echo "slurm-local: $*" >&2; exit 1; }

install_if_missing() {
  local need=()
  command -v slurmctld >/dev/null 2>&1 || need+=(slurmctld)
  command -v slurmd >/dev/null 2>&1 || need+=(slurmd)
  command -v sbatch >/dev/null 2>&1 || need+=(slurm-client)
  command -v munged >/dev/null 2>&1 || need+=(munge)
  [ ${#need[@]} -eq 0 ] && return 0
  command -v apt-get >/dev/null 2>&1 ||
    die "Slurm is not installed (${need[*]} missing) and there is no apt-get to install it; install slurm-wlm and munge"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "slurm-local: installing ${need[*]}" >&2
  $sudo apt-get update -qq || die "apt-get update failed"
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" ||
    die "apt-get install ${need[*]} failed"
}

write_config() {
  mkdir -p "$DIR"/{state,spool,log,munge,run}
  chmod 700 "$DIR/munge"
  local cpus
  cpus="$(nproc)"
  local mem_mb
  mem_mb="$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)"
  cat >"$CONF" <<EOF
# Written by scripts/slurm-local.sh: one node, this machine.
ClusterName=orchard-local
SlurmctldHost=$HOST(127.0.0.1)
SlurmUser=$USER_NAME
SlurmdUser=$USER_NAME
AuthType=auth/munge
AuthInfo=socket=$DIR/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SlurmdTimeout=30
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
}

wait_for() { # wait_for SECONDS WHAT COMMAND...
  local t="$1" what="$2"
  shift 2
  for _ in $(seq 1 "$t"); do
    if "$@" >/dev/null 2>&1; then return 0; fi
    sleep 1
  done
  echo "slurm-local: $what did not come up in $t s" >&2
  return 1
}

alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
  install_if_missing
  write_config
  export SLURM_CONF="$CONF"
  if ! alive "$DIR/run/munged.pid"; then
    if [ ! -f "$DIR/munge/munge.key" ]; then
      if command -v mungekey >/dev/null 2>&1; then
        mungekey --create --keyfile="$DIR/munge/munge.key" --force
      else
        dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1 count=1024 status=none
      fi
      chmod 400 "$DIR/munge/munge.key"
    fi
    munged --force --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket" \
      --pid-file="$DIR/run/munged.pid" --log-file="$DIR/log/munged.log" \
      --seed-file="$DIR/munge/munged.seed" ||
      die "munged failed to start: $(tail -5 "$DIR/log/munged.log" 2>/dev/null)"
  fi
  if ! alive "$DIR/run/slurmctld.pid"; then
    slurmctld -f "$CONF" || die "slurmctld failed: $(tail -5 "$DIR/log/slurmctld.log" 2>/dev/null)"
  fi
  if ! alive "$DIR/run/slurmd.pid"; then
    slurmd -f "$CONF" || die "slurmd failed: $(tail -5 "$DIR/log/slurmd.log" 2>/dev/null)"
  fi
  wait_for 30 "slurmctld" scontrol ping ||
    die "slurmctld log: $(tail -5 "$DIR/log/slurmctld.log" 2>/dev/null)"
  # The node goes idle once slurmd registered.
  if ! wait_for 30 "node $HOST" sh -c "sinfo -h -n '$HOST' -o %t | grep -Eq '^(idle|mix|alloc)'"; then
    scontrol update nodename="$HOST" state=resume >/dev/null 2>&1 || true
    wait_for 10 "node $HOST" sh -c "sinfo -h -n '$HOST' -o %t | grep -Eq '^(idle|mix|alloc)'" ||
      die "slurmd log: $(tail -5 "$DIR/log/slurmd.log" 2>/dev/null)"
  fi
  echo "slurm-local: up (SLURM_CONF=$CONF)" >&2
}

stop() {
  local d
  for d in slurmd slurmctld munged; do
    local pidfile="$DIR/run/$d.pid"
    if alive "$pidfile"; then
      kill "$(cat "$pidfile")" 2>/dev/null || true
      for _ in $(seq 1 20); do alive "$pidfile" || break; sleep 0.5; done
    fi
    rm -f "$pidfile"
  done
  echo "slurm-local: stopped" >&2
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  env) echo "export SLURM_CONF=$CONF" ;;
  status)
    [ -f "$CONF" ] || die "not configured (run start)"
    SLURM_CONF="$CONF" sinfo
    ;;
  *)
    echo "usage: $0 start|stop|env|status" >&2
    exit 2
    ;;
esac
