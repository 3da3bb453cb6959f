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

stop slurmd "$DIR/run/slurmd.pid"
stop slurmctld "$DIR/run/slurmctld.pid"
stop munged "$DIR/run/munged.pid"
