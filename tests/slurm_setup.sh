#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, for the SLURM launcher's test
# (tests/it/sweep_slurm.rs) and for trying `--launcher slurm` by hand.
#
# Installs Debian 12's slurm-wlm + munge when missing and runs a private
# cluster out of one directory ($HAMMERLAB_SLURM_DIR, default
# /var/tmp/hammerlab-slurm): its own slurm.conf (this host is controller and
# only compute node, partition `debug`, no accounting, no cgroups), state,
# spool, logs and pid files, and its own ports (6917/6918, not SLURM's
# 6817/6818). It never reads or writes /etc/slurm, so a machine that already
# has a SLURM configuration (or a real cluster) is left alone. Clients find the
# private cluster through SLURM_CONF; the last line on stdout is
#   SLURM_CONF=<dir>/slurm.conf
# munged is shared: a running one is used, otherwise it is started. Daemons
# are started directly (no systemd). Idempotent: when the private node already
# answers as idle/mixed/allocated it only prints that line. Needs root or sudo.
#
# Before that line it prints STARTED=<daemons it started> (of munged,
# slurmctld, slurmd; empty when all were running), so that a caller can stop
# what it started and leave alone what it found running.
#
#   bash tests/slurm_setup.sh                     # set up / check
#   bash tests/slurm_setup.sh stop                # stop this cluster's slurmctld and slurmd
#   bash tests/slurm_setup.sh stop slurmd munged  # stop the daemons named
set -euo pipefail

SUDO=""
[ "$(id -u)" = 0 ] || SUDO=sudo
DIR=${HAMMERLAB_SLURM_DIR:-/var/tmp/hammerlab-slurm}
CONF=$DIR/slurm.conf
CTLD_PORT=${HAMMERLAB_SLURMCTLD_PORT:-6917}
SLURMD_PORT=${HAMMERLAB_SLURMD_PORT:-6918}
HOST=$(hostname -s)
export SLURM_CONF=$CONF

say() { echo "slurm_setup: $*" >&2; }
die() { say "$*"; exit 1; }
# The PID in pid file $2 if that process is alive and named $1.
pid_of() {
  local pid
  pid=$(cat "$2" 2>/dev/null) || return 1
  [ -n "$pid" ] && [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$1" ] && echo "$pid"
}
# Any process named $1 (from /proc: minimal images have no procps).
any_running() {
  local f
  for f in /proc/[0-9]*/comm; do
    [ "$(cat "$f" 2>/dev/null)" = "$1" ] && return 0
  done
  return 1
}
stop_one() {
  local pid
  if pid=$(pid_of "$1" "$2"); then
    $SUDO kill "$pid"
    for _ in $(seq 50); do [ -d "/proc/$pid" ] || break; sleep 0.1; done
  fi
  return 0
}
stop_all() { stop_one slurmd "$DIR/slurmd.pid"; stop_one slurmctld "$DIR/slurmctld.pid"; }

if [ "${1:-}" = stop ]; then
  shift
  [ $# = 0 ] && { stop_all; exit 0; }
  for d in "$@"; do
    case "$d" in
      slurmd | slurmctld) stop_one "$d" "$DIR/$d.pid" ;;
      munged) stop_one munged /run/munge/munged.pid ;;
      *) die "stop: unknown daemon '$d' (slurmd, slurmctld, munged)" ;;
    esac
  done
  exit 0
fi

# What runs before this script touches anything (reported as STARTED= at the end).
before=""
any_running munged && before="$before munged"
pid_of slurmctld "$DIR/slurmctld.pid" >/dev/null && before="$before slurmctld"
pid_of slurmd "$DIR/slurmd.pid" >/dev/null && before="$before slurmd"
started() {
  local out="" d
  for d in munged slurmctld slurmd; do
    case " $before " in *" $d "*) ;; *) out="$out $d" ;; esac
  done
  echo "STARTED=${out# }"
}

node_ready() {
  command -v sinfo >/dev/null || return 1
  local state
  state=$(timeout 10 sinfo -h -n "$HOST" -o '%T' 2>/dev/null | head -1) || return 1
  case "$state" in idle* | mixed* | allocated* | completing*) return 0 ;; *) return 1 ;; esac
}

if pid_of slurmctld "$DIR/slurmctld.pid" >/dev/null && pid_of slurmd "$DIR/slurmd.pid" >/dev/null && node_ready; then
  echo "STARTED="
  echo "SLURM_CONF=$CONF"
  exit 0
fi

# 1. Packages.
missing=""
for p in slurm-wlm munge; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  say "installing$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null \
    || die "apt-get install$missing failed"
fi

# 2. munge: a key and the daemon (as user munge, as Debian's unit does); a running munged is kept.
if ! any_running munged; then
  if [ ! -s /etc/munge/munge.key ]; then
    $SUDO mkdir -p /etc/munge
    $SUDO dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
  fi
  $SUDO mkdir -p /run/munge /var/log/munge /var/lib/munge
  $SUDO chown munge:munge /etc/munge /etc/munge/munge.key /run/munge /var/log/munge /var/lib/munge
  $SUDO chmod 0700 /etc/munge /var/log/munge
  $SUDO chmod 0400 /etc/munge/munge.key
  $SUDO chmod 0755 /run/munge
  $SUDO runuser -u munge -- /usr/sbin/munged || die "munged did not start (see /var/log/munge/munged.log)"
fi
for _ in $(seq 50); do munge -n </dev/null >/dev/null 2>&1 && break; sleep 0.1; done
munge -n </dev/null | unmunge >/dev/null 2>&1 || die "munge does not round-trip a credential"

# 3. slurm.conf: one node, everything as root, no accounting, no cgroups.
CPUS=$(nproc)
MEM_MB=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
want=$(cat <<CONF
# Written by hammerlab tests/slurm_setup.sh: a private single-node cluster on $HOST.
ClusterName=hammerlab
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
ReturnToService=2
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MinJobAge=600
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
)
$SUDO mkdir -p "$DIR/state" "$DIR/spool"
if [ "$(cat "$CONF" 2>/dev/null)" != "$want" ]; then
  printf '%s\n' "$want" | $SUDO tee "$CONF" >/dev/null
  stop_all # a changed config needs fresh daemons
fi

# 4. Daemons (they fork into the background themselves).
pid_of slurmctld "$DIR/slurmctld.pid" >/dev/null || $SUDO /usr/sbin/slurmctld -f "$CONF" \
  || die "slurmctld did not start (see $DIR/slurmctld.log)"
for _ in $(seq 100); do timeout 5 scontrol ping 2>/dev/null | grep -q UP && break; sleep 0.2; done
timeout 5 scontrol ping 2>/dev/null | grep -q UP || die "slurmctld does not answer (see $DIR/slurmctld.log)"
pid_of slurmd "$DIR/slurmd.pid" >/dev/null || $SUDO /usr/sbin/slurmd -f "$CONF" -N "$HOST" \
  || die "slurmd did not start (see $DIR/slurmd.log)"

# 5. Wait for the node to register; a node left down/drained by an earlier run is resumed.
for i in $(seq 150); do
  node_ready && break
  if [ $((i % 25)) = 0 ]; then
    $SUDO env SLURM_CONF="$CONF" scontrol update NodeName="$HOST" State=RESUME 2>/dev/null || true
  fi
  sleep 0.2
done
node_ready || die "node $HOST is not up: $(sinfo -h -N -o '%N %T %E' 2>&1) (see $DIR/slurmd.log)"
sinfo >&2
started
echo "SLURM_CONF=$CONF"
