#!/usr/bin/env bash
# Stop the single-node SLURM started by slurm/ci-start.sh: slurmd, slurmctld, munged, by PID.
# Safe to call when nothing runs. The state and logs stay in $IPVA_SLURM_DIR for inspection.
set -uo pipefail
DIR=${IPVA_SLURM_DIR:-/tmp/ipva-slurm}

stop() {
    local name=$1 pidfile=$2
    [[ -f "$pidfile" ]] || return 0
    local pid
    pid=$(cat "$pidfile")
    if kill -0 "$pid" 2>/dev/null; then
        echo "[slurm/ci-stop] stopping $name (pid $pid)" >&2
        kill -TERM "$pid" 2>/dev/null || true
        for _ in $(seq 1 40); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.25
        done
        if kill -0 "$pid" 2>/dev/null; then
            echo "[slurm/ci-stop] $name did not stop in 10 s; SIGKILL" >&2
            kill -KILL "$pid" 2>/dev/null || true
        fi
    fi
    rm -f "$pidfile"
}

# Cancel what still runs on this test cluster (only ours: SLURM_CONF points at its config), so
# that no job step outlives the daemons.
if [[ -f "$DIR/run/slurmctld.pid" ]] && kill -0 "$(cat "$DIR/run/slurmctld.pid")" 2>/dev/null; then
    SLURM_CONF="$DIR/slurm.conf" timeout 10 scancel --user="$(id -un)" 2>/dev/null || true
    for _ in $(seq 1 20); do
        [[ -z "$(SLURM_CONF="$DIR/slurm.conf" timeout 5 squeue -h -o %i 2>/dev/null)" ]] && break
        sleep 0.5
    done
fi

stop slurmd "$DIR/run/slurmd.pid"
stop slurmctld "$DIR/run/slurmctld.pid"
stop munged "$DIR/run/munged.pid"
# The client config link that ci-start.sh made, if it points here.
if [[ -L /etc/slurm/slurm.conf && "$(readlink /etc/slurm/slurm.conf)" == "$DIR/slurm.conf" ]]; then
    rm -f /etc/slurm/slurm.conf
fi
