#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for crates/goat-cli/tests/it/slurm.rs and for trying docs/cluster.md's job
# arrays by hand: munge and Slurm daemons with all their state in DIR, listening on loopback only.
#
#   bash tools/slurm/cluster.sh install          # Debian's slurmctld, slurmd, slurm-client, munge (as root)
#   bash tools/slurm/cluster.sh start DIR        # writes DIR/slurm.conf, starts munged, slurmctld, slurmd
#   SLURM_CONF=DIR/slurm.conf sbatch --array=0-3 --wait job.sh
#   bash tools/slurm/cluster.sh stop DIR         # stops the three daemons (by their pid files)
#
# Nothing outside DIR is written by start/stop. The node is this machine under the name
# `localhost` with its CPU count; jobs run as the calling user (SlurmUser = that user).
set -euo pipefail

cmd="${1:-}"
case "$cmd" in
install)
    if command -v sbatch >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null; then
        exit 0
    fi
    pkgs=(slurmctld slurmd slurm-client munge)
    if ! DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${pkgs[@]}" >/dev/null 2>&1; then
        # A fresh machine may have no package lists yet.
        apt-get update >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${pkgs[@]}" >/dev/null
    fi
    ;;
start)
    dir="$(realpath -m "${2:?usage: cluster.sh start DIR}")"
    mkdir -p "$dir"/{state,spool,log,munge}
    chmod 700 "$dir/munge"
    user="$(id -un)"
    cpus="$(nproc)"
    # Free ports on loopback, chosen by the kernel.
    read -r ctl_port node_port < <(python3 -c '
import socket
s=[socket.socket() for _ in range(2)]
[x.bind(("127.0.0.1",0)) for x in s]
print(*[x.getsockname()[1] for x in s])')
    head -c 1024 /dev/urandom >"$dir/munge/munge.key"
    chmod 400 "$dir/munge/munge.key"
    munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
        --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
        --seed-file="$dir/munge/munge.seed"
    cat >"$dir/slurm.conf" <<CONF
ClusterName=goat
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$ctl_port
SlurmdPort=$node_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool/slurmd-%n
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=300
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
CONF
    export SLURM_CONF="$dir/slurm.conf"
    slurmctld -i
    slurmd -N localhost
    # Ready when the node answers as idle.
    for _ in $(seq 1 60); do
        if sinfo -h -N -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
            exit 0
        fi
        sleep 0.5
    done
    echo "cluster.sh: the node did not come up; logs in $dir/log" >&2
    sinfo -N >&2 || true
    exit 1
    ;;
stop)
    dir="$(realpath -m "${2:?usage: cluster.sh stop DIR}")"
    for pid in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
        if [ -f "$pid" ]; then
            kill "$(cat "$pid")" 2>/dev/null || true
        fi
    done
    # Wait for the daemons to be gone (their pid files are removed on exit).
    for _ in $(seq 1 40); do
        alive=0
        for pid in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
            if [ -f "$pid" ] && kill -0 "$(cat "$pid")" 2>/dev/null; then alive=1; fi
        done
        [ "$alive" = 0 ] && exit 0
        sleep 0.25
    done
    ;;
*)
    echo "usage: cluster.sh install | start DIR | stop DIR" >&2
    exit 2
    ;;
esac
