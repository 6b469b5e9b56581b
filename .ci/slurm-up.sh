#!/usr/bin/env bash
# Start a single-node SLURM cluster on this machine from Debian's packages
# (munge, slurmctld, slurmd, slurm-client), for the cluster integration test.
# Needs root. Idempotent: a second call finds the node idle and returns.
#
# The daemons are started detached (new session, stdin/stdout/stderr on
# /dev/null, no other inherited descriptor): a daemon holding the caller's
# output pipe would keep CI waiting for an end of file that never comes.
set -euo pipefail

log() { echo "slurm-up: $*" >&2; }

node_state() { sinfo -h -N -o '%T' 2>/dev/null | head -n 1; }

if command -v sinfo >/dev/null 2>&1 && [ "$(node_state)" = "idle" ]; then
    log "the node is already up and idle"
    exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
    log "needs root (installs packages and starts daemons); skipped"
    exit 1
fi

packages=(munge slurmctld slurmd slurm-client)
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
    log "installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# Run a daemon detached from this script: its own session, no inherited
# descriptors beyond stdin/stdout/stderr, which go to /dev/null.
detached() {
    (
        for fd in /proc/self/fd/*; do
            fd=${fd##*/}
            if [ "$fd" -gt 2 ] 2>/dev/null; then eval "exec $fd>&-" 2>/dev/null || true; fi
        done
        exec setsid "$@" </dev/null >/dev/null 2>&1
    ) &
    wait $! || true
}

running() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

# munge: the key comes with the package; the daemon runs as its own user.
if [ ! -s /etc/munge/munge.key ]; then
    log "creating the munge key"
    mungekey --create --keyfile /etc/munge/munge.key
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
fi
install -d -o munge -g munge -m 0755 /run/munge
install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
if ! running /run/munge/munged.pid; then
    log "starting munged"
    detached runuser -u munge -- munged
fi
for _ in $(seq 1 50); do
    munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1 && break
    sleep 0.2
done
munge -n </dev/null | unmunge >/dev/null || { log "munged does not answer"; exit 1; }

# slurm.conf: one node, this machine, as slurmd sees it (CPUs, memory).
host=$(hostname -s)
hardware=$(slurmd -C | head -n 1)
cpus=$(sed -n 's/.*CPUs=\([0-9]*\).*/\1/p' <<<"$hardware")
memory=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$hardware")
install -d /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
cat >/etc/slurm/slurm.conf.new <<EOF
# Written by .ci/slurm-up.sh: a single-node cluster for grainsweep's tests.
ClusterName=grainsweep-ci
SlurmctldHost=${host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CryptoType=crypto/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
SlurmctldTimeout=30
SlurmdTimeout=30
KillWait=30
MinJobAge=600
NodeName=${host} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=${memory} State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
if ! cmp -s /etc/slurm/slurm.conf.new /etc/slurm/slurm.conf; then
    mv /etc/slurm/slurm.conf.new /etc/slurm/slurm.conf
    log "wrote /etc/slurm/slurm.conf (node ${host}: ${cpus} CPUs, ${memory} MB)"
    if running /run/slurmctld.pid; then scontrol reconfigure || true; fi
else
    rm -f /etc/slurm/slurm.conf.new
fi

if ! running /run/slurmctld.pid; then
    log "starting slurmctld"
    detached slurmctld
fi
if ! running /run/slurmd.pid; then
    log "starting slurmd"
    detached slurmd
fi

# Wait (bounded) for the node to report idle; a node left down by an
# earlier run is put back into service.
for i in $(seq 1 120); do
    state=$(node_state || true)
    case "$state" in
        idle) log "node ${host} is idle after ${i} look(s)"; sinfo >&2; exit 0 ;;
        down* | drain* | drained*) scontrol update nodename="$host" state=resume 2>/dev/null || true ;;
    esac
    sleep 0.5
done
log "the node did not become idle (state: '${state:-none}'); see /var/log/slurm/"
tail -n 20 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
exit 1
