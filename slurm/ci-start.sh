#!/usr/bin/env bash
# Start a single-node SLURM (munged, slurmctld, slurmd) on 127.0.0.1 for the ipva SLURM tests.
#
#   slurm/ci-start.sh            install (Debian packages, if missing), configure, start, wait for the node
#   eval "$(slurm/ci-start.sh --env)"   the same, then export SLURM_CONF into this shell
#   slurm/ci-stop.sh             stop the daemons by PID
#
# Everything lives under $IPVA_SLURM_DIR (default /tmp/ipva-slurm): slurm.conf, state, spool,
# logs, PID files. No systemd and no cgroups: proctrack/linuxproc, task/none, SlurmUser=root.
# Idempotent: daemons already running from an earlier call are kept. Every wait has a timeout;
# on failure the daemon logs are printed and the script exits non-zero.
set -euo pipefail

DIR=${IPVA_SLURM_DIR:-/tmp/ipva-slurm}
TIMEOUT=${IPVA_SLURM_TIMEOUT:-60}
CPUS=${IPVA_SLURM_CPUS:-2}
# Array indices 0..MAX_ARRAY-1: low, so that the tests submit sweeps with more shards than one
# array may hold (ipva slurm submit then splits them into several array jobs).
MAX_ARRAY=${IPVA_SLURM_MAX_ARRAY_SIZE:-4}
# The node's memory as slurmd will find it (MB), declared so that `sbatch --mem` is accepted
# (undeclared, RealMemory is 1 MB and any --mem is refused); half of it, as the machine is shared.
MEM_MB=${IPVA_SLURM_MEM_MB:-$(awk '/^MemTotal:/ { print int($2 / 1024 / 2) }' /proc/meminfo)}
PRINT_ENV=0
[[ "${1:-}" == "--env" ]] && PRINT_ENV=1

say() { echo "[slurm/ci-start] $*" >&2; }

dump_logs() {
    local f lines
    for f in "$DIR"/log/*.log "$DIR"/log/*.out; do
        [[ -f "$f" ]] || continue
        lines=40
        [[ "$f" == *.out ]] && lines=10
        echo "----- $f (last $lines lines) -----" >&2
        tail -n "$lines" "$f" >&2 || true
    done
}

fail() {
    say "FAILED: $*"
    dump_logs
    say "FAILED: $* (logs above; daemons started so far stop with: IPVA_SLURM_DIR=$DIR slurm/ci-stop.sh)"
    exit 1
}

# wait_for SECONDS DESCRIPTION PIDFILE COMMAND...: poll COMMAND every 0.5 s until it succeeds;
# fail at once if the daemon of PIDFILE (if not "-") died, or after SECONDS.
wait_for() {
    local seconds=$1 what=$2 pidfile=$3
    shift 3
    local deadline=$((SECONDS + seconds))
    until "$@" >/dev/null 2>&1; do
        if [[ "$pidfile" != "-" ]] && ! alive "$pidfile"; then
            fail "$(basename "$pidfile" .pid) exited while waiting for $what"
        fi
        if ((SECONDS >= deadline)); then
            fail "timed out after ${seconds}s waiting for $what"
        fi
        sleep 0.5
    done
}

alive() { [[ -f "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

# --- packages -----------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v sbatch >/dev/null \
    || ! command -v munged >/dev/null; then
    say "installing slurm-wlm, slurmctld, slurmd, slurm-client, munge from Debian's packages"
    export DEBIAN_FRONTEND=noninteractive
    timeout 600 apt-get update -qq || fail "apt-get update"
    timeout 900 apt-get install -y -qq --no-install-recommends slurm-wlm slurmctld slurmd slurm-client munge \
        >/dev/null || fail "apt-get install slurm-wlm slurmctld slurmd slurm-client munge"
fi

mkdir -p "$DIR"/{state,spool,log,run}
chmod 755 "$DIR"

# --- munge ----------------------------------------------------------------------------------
MUNGE_SOCKET="$DIR/run/munge.socket"
MUNGE_PID="$DIR/run/munged.pid"
if alive "$MUNGE_PID" && munge -S "$MUNGE_SOCKET" -n 2>/dev/null | unmunge -S "$MUNGE_SOCKET" >/dev/null 2>&1; then
    say "munged already running (pid $(cat "$MUNGE_PID"))"
else
    if [[ ! -s "$DIR/munge.key" ]]; then
        dd if=/dev/urandom of="$DIR/munge.key" bs=1 count=1024 status=none
    fi
    chown munge:munge "$DIR/munge.key" "$DIR/run" "$DIR/log" 2>/dev/null || true
    chmod 400 "$DIR/munge.key"
    mkdir -p "$DIR/munge-state"
    chown munge:munge "$DIR/munge-state"
    chmod 700 "$DIR/munge-state"
    rm -f "$MUNGE_SOCKET" "$MUNGE_SOCKET.lock" "$MUNGE_PID"
    say "starting munged (socket $MUNGE_SOCKET)"
    runuser -u munge -- /usr/sbin/munged --socket="$MUNGE_SOCKET" --key-file="$DIR/munge.key" \
        --pid-file="$MUNGE_PID" --log-file="$DIR/log/munged.log" --seed-file="$DIR/munge-state/munged.seed" \
        || fail "munged did not start"
    wait_for "$TIMEOUT" "munged to answer" "$MUNGE_PID" bash -c "munge -S '$MUNGE_SOCKET' -n | unmunge -S '$MUNGE_SOCKET'"
fi
chown root:root "$DIR/log"

# --- slurm.conf -----------------------------------------------------------------------------
CONF="$DIR/slurm.conf"
cat >"$CONF.new" <<CONF
# Single-node SLURM for the ipva tests, written by slurm/ci-start.sh.
ClusterName=ipva-ci
SlurmctldHost=localhost(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort=${IPVA_SLURMCTLD_PORT:-6817}
SlurmdPort=${IPVA_SLURMD_PORT:-6818}
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCKET
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=600
MaxArraySize=$MAX_ARRAY
NodeName=localhost NodeAddr=127.0.0.1 NodeHostname=localhost CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
mv "$CONF.new" "$CONF"
export SLURM_CONF="$CONF"

# --- daemons --------------------------------------------------------------------------------
if alive "$DIR/run/slurmctld.pid"; then
    say "slurmctld already running (pid $(cat "$DIR/run/slurmctld.pid")); reconfiguring"
    scontrol reconfigure >/dev/null 2>&1 || true
else
    say "starting slurmctld -D"
    nohup slurmctld -D -i -f "$CONF" >>"$DIR/log/slurmctld.out" 2>&1 &
    echo $! >"$DIR/run/slurmctld.pid"
fi
wait_for "$TIMEOUT" "slurmctld to answer (scontrol ping)" "$DIR/run/slurmctld.pid" bash -c "scontrol ping | grep -q UP"

if alive "$DIR/run/slurmd.pid"; then
    say "slurmd already running (pid $(cat "$DIR/run/slurmd.pid"))"
else
    say "starting slurmd -D -N localhost"
    nohup slurmd -D -N localhost -f "$CONF" >>"$DIR/log/slurmd.out" 2>&1 &
    echo $! >"$DIR/run/slurmd.pid"
fi

node_idle() {
    local state
    state=$(sinfo -h -n localhost -o %T 2>/dev/null) || return 1
    case "$state" in
        idle* | mixed* | allocated*) return 0 ;;
        down* | drain* | fail*)
            # A node left down by an earlier run: bring it back.
            scontrol update nodename=localhost state=resume >/dev/null 2>&1 || true
            return 1 ;;
        *) return 1 ;;
    esac
}
wait_for "$TIMEOUT" "the node localhost to be idle in sinfo" "$DIR/run/slurmd.pid" node_idle
# Client commands without SLURM_CONF read /etc/slurm/slurm.conf: point it here (once this cluster
# is up) unless a real one exists.
if [[ ! -e /etc/slurm/slurm.conf || -L /etc/slurm/slurm.conf ]]; then
    mkdir -p /etc/slurm
    ln -sfn "$CONF" /etc/slurm/slurm.conf
fi
say "SLURM is up: $(sinfo -h -o '%P %D %T %C' | head -n 1) (SLURM_CONF=$CONF)"
if ((PRINT_ENV)); then
    echo "export SLURM_CONF=$CONF"
fi
