#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, for the SLURM launcher's test
# (tests/sweep_slurm.rs) and for trying `--launcher slurm` by hand.
#
# Installs Debian 12's slurm-wlm + munge when missing, writes a minimal
# /etc/slurm/slurm.conf (this host is controller and only compute node, in
# partition `debug`; no accounting, no cgroups), and starts munged, slurmctld
# and slurmd directly (no systemd). Idempotent: when the node already answers
# as idle/mixed/allocated it only prints the cluster state. Needs root (or sudo).
#
#   bash tests/slurm_setup.sh          # set up / check, then `sinfo`
#   bash tests/slurm_setup.sh stop     # stop the three daemons
set -euo pipefail

SUDO=""
[ "$(id -u)" = 0 ] || SUDO=sudo
LOG=/var/log/slurm
CONF=/etc/slurm/slurm.conf
HOST=$(hostname -s)

MARK="# Written by hammerlab tests/slurm_setup.sh"

say() { echo "slurm_setup: $*" >&2; }
die() { say "$*"; exit 1; }
# PIDs of processes named $1 (from /proc: minimal images have no procps).
pids_of() {
  local f
  for f in /proc/[0-9]*/comm; do
    [ "$(cat "$f" 2>/dev/null)" = "$1" ] && { f=${f#/proc/}; echo "${f%/comm}"; }
  done
  return 0
}
running() { [ -n "$(pids_of "$1")" ]; }
stop() { local pid; for pid in $(pids_of "$1"); do $SUDO kill "$pid"; done; }

if [ "${1:-}" = stop ]; then
  stop slurmd; stop slurmctld; stop munged
  exit 0
fi

node_ready() {
  command -v sinfo >/dev/null || return 1
  local state
  state=$(timeout 10 sinfo -h -n "$HOST" -o '%T' 2>/dev/null | head -1) || return 1
  case "$state" in idle* | mixed* | allocated* | completing*) return 0 ;; *) return 1 ;; esac
}

if running munged && running slurmctld && running slurmd && node_ready; then
  exit 0
fi
# Never touch a real cluster's configuration.
if [ -s "$CONF" ] && ! grep -q "^$MARK" "$CONF"; then
  die "$CONF exists and was not written by this script; not touching it (to skip the SLURM test: HAMMERLAB_SKIP_SLURM_TEST=1)"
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

# 2. munge: a key and the daemon (as user munge, as Debian's unit does).
if [ ! -s /etc/munge/munge.key ]; then
  $SUDO mkdir -p /etc/munge
  $SUDO dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
fi
$SUDO mkdir -p /run/munge /var/log/munge /var/lib/munge
$SUDO chown munge:munge /etc/munge /etc/munge/munge.key /run/munge /var/log/munge /var/lib/munge
$SUDO chmod 0700 /etc/munge /var/log/munge
$SUDO chmod 0400 /etc/munge/munge.key
$SUDO chmod 0755 /run/munge
if ! running munged; then
  $SUDO runuser -u munge -- /usr/sbin/munged || die "munged did not start (see /var/log/munge/munged.log)"
fi
for _ in $(seq 50); do munge -n </dev/null >/dev/null 2>&1 && break; sleep 0.1; done
munge -n </dev/null | unmunge >/dev/null 2>&1 || die "munge does not round-trip a credential"

# 3. slurm.conf: one node, everything as root, no accounting, no cgroups.
CPUS=$(nproc)
MEM_MB=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
want=$(cat <<EOF
$MARK: a single-node cluster on $HOST.
ClusterName=hammerlab
SlurmctldHost=$HOST(127.0.0.1)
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
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=$LOG/slurmctld.log
SlurmdLogFile=$LOG/slurmd.log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MinJobAge=600
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
)
if [ "$(cat "$CONF" 2>/dev/null)" != "$want" ]; then
  $SUDO mkdir -p /etc/slurm
  printf '%s\n' "$want" | $SUDO tee "$CONF" >/dev/null
  # A changed config needs fresh daemons.
  stop slurmd; stop slurmctld
  sleep 1
fi
$SUDO mkdir -p /var/spool/slurmctld /var/spool/slurmd "$LOG"

# 4. Daemons (they fork into the background themselves).
running slurmctld || $SUDO /usr/sbin/slurmctld || die "slurmctld did not start (see $LOG/slurmctld.log)"
for _ in $(seq 100); do timeout 5 scontrol ping 2>/dev/null | grep -q UP && break; sleep 0.2; done
timeout 5 scontrol ping | grep -q UP || die "slurmctld does not answer (see $LOG/slurmctld.log)"
running slurmd || $SUDO /usr/sbin/slurmd -N "$HOST" || die "slurmd did not start (see $LOG/slurmd.log)"

# 5. Wait for the node to register; a node left down/drained by an earlier run is resumed.
for i in $(seq 150); do
  node_ready && break
  if [ $((i % 25)) = 0 ]; then
    $SUDO scontrol update NodeName="$HOST" State=RESUME 2>/dev/null || true
  fi
  sleep 0.2
done
node_ready || die "node $HOST is not up: $(sinfo -h -N -o '%N %T %E' 2>&1) (see $LOG/slurmd.log)"
sinfo
