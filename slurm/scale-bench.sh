#!/usr/bin/env bash
# Scale benchmark (not a test): how plan, run, merge and status grow with the points and the
# shards of a sweep. Each case is a 2-D (d, xi_e) quarter-car sweep with a trivial ensemble
# (2 realizations, t_end = 2), so what is measured is the engine around the Monte Carlo:
# planning, checkpoints, shard files, the merge and the status scan.
#
#   slurm/scale-bench.sh                       the default cases (10^3 .. 10^5 points)
#   slurm/scale-bench.sh 1000x10 4000x400      POINTSxSHARDS cases of your own
#   IPVA=target/release/ipva IPVA_BENCH_DIR=/scratch/me slurm/scale-bench.sh
#   IPVA_BENCH_DIR=/dev/shm/me JOBS=2 nice -n 5 slurm/scale-bench.sh --cube 1000000x10000
#                                              the shards on tmpfs (no fsync), e.g. for a 10^6-row
#                                              merge: about 1.9 GB; delete them when done
#
# Prints one table row per case: `ipva plan` wall and CPU time and peak RSS, run CPU overhead
# per point (user + sys of `ipva run --shard` over all shards, divided by the points), `ipva
# merge` wall and CPU time and peak RSS, `ipva status` wall and CPU time, and the CPU seconds of
# merge and status per 1,000 shards. Times come from /usr/bin/time (the whole process; CPU =
# user + sys, which a machine shared with other work inflates less than the wall clock). The
# shards are run by JOBS processes at once (default: the number of CPUs), each a contiguous
# range of shards (`--shard A-B/N`). Merging more than 20,000 points draws no pictures.
#
#   slurm/scale-bench.sh --task 1000000x10000  one task of a big 3-D sweep, without running it all
#   slurm/scale-bench.sh --cube 100000x1000    the default row for a 3-D (eta, d, xi_e) cube grid
#   IPVA=/tmp/ipva-main slurm/scale-bench.sh --merge DIR...   merge and status of finished results
#
# With --task, each POINTSxSHARDS case is a 3-D (eta, d, xi_e) quarter-car grid (points a
# cube, e.g. 100 x 100 x 100) of the same trivial ensembles, and the row measures what one
# SLURM task and the commands around a submission cost at that size: `ipva run --shard` of
# the middle shard (its plan and its points), the same run again (the shard done: the plan and
# the check alone), `ipva slurm submit --dry-run --shards-per-task 10` (every point checked)
# and `ipva status` (one shard done, the rest missing): wall and CPU seconds, peak MB.
#
# With --merge, each argument is a results directory whose shards are all done (e.g. one of an
# earlier run of this script, under `(results under ...)`); the row measures `ipva merge` of it
# (wall, CPU, peak MB, and wall seconds per 10^4 rows) and `ipva status`, so that two builds can
# be compared on the same shards (`IPVA=` each in turn; the second merge rewrites nothing).
set -euo pipefail
cd "$(dirname "$0")/.."

IPVA=${IPVA:-target/release/ipva}
BASE=${IPVA_BENCH_DIR:-$(mktemp -d /tmp/ipva-scale.XXXXXX)}
JOBS=${JOBS:-$(nproc)}
TASK=0
CUBE=0
MERGE=0
case ${1:-} in
--task) TASK=1 && shift ;;
--cube) CUBE=1 && shift ;;
--merge) MERGE=1 && shift ;;
esac
CASES=("$@")
if ((${#CASES[@]} == 0 && TASK)); then
    CASES=(1000000x10000)
elif ((${#CASES[@]} == 0 && MERGE)); then
    echo "--merge needs results directories" >&2
    exit 1
elif ((${#CASES[@]} == 0)); then
    CASES=(1000x10 1000x100 1000x1000 10000x100 10000x1000 10000x10000 100000x1000 100000x10000)
fi
[[ -x "$IPVA" ]] || { echo "no ipva executable at $IPVA (cargo build --release first, or set IPVA)" >&2; exit 1; }

# measure OUT CMD...: run CMD under /usr/bin/time; OUT gets "wall_s user_s sys_s maxrss_kb".
measure() {
    local out=$1
    shift
    /usr/bin/time -f '%e %U %S %M' -o "$out" "$@" >/dev/null 2>"$out.log" || {
        echo "failed: $* (see $out.log)" >&2
        tail -n 5 "$out.log" >&2
        return 1
    }
}

# task_cases: the --task rows (see the header).
# write_spec FILE NAME SHARDS FIXED AXIS...: the benchmark's quarter-car spec with trivial
# ensembles (2 realizations of 2 time units), so that the engine around the Monte Carlo is what
# is timed. FIXED is extra [fixed] lines; each AXIS is "key linear|log start stop num".
write_spec() {
    local file=$1 name=$2 shards=$3 fixed=$4
    shift 4
    {
        printf 'name = "%s"\nmodel = "quarter-car"\nseed = 7\nshards = %s\n\n[fixed]\n' "$name" "$shards"
        [[ -n $fixed ]] && printf '%s\n' "$fixed"
        printf 'table = "table-3.3"\n'
        local axis key kind start stop num
        for axis in "$@"; do
            read -r key kind start stop num <<<"$axis"
            printf '\n[[axis]]\nkey = "%s"\n%s = { start = %s, stop = %s, num = %s }\n' \
                "$key" "$kind" "$start" "$stop" "$num"
        done
        printf '\n[ensemble]\nrealizations = 2\nt_end = 2.0\nburn_in = 1.0\ndt = 0.02\nhistogram_bins = 36\n'
    } >"$file"
}

# cube POINTS: sets a, b, c to a near-cubic 3-D grid with exactly POINTS cells.
cube() {
    a=$(awk -v n="$1" 'BEGIN { a = int(exp(log(n) / 3) + 0.5); while (n % a) a--; print a }')
    local rest=$(($1 / a))
    b=$(awk -v n="$rest" 'BEGIN { a = int(sqrt(n)); while (n % a) a--; print a }')
    c=$((rest / b))
}

task_cases() {
    printf '%8s %6s | %-20s | %-20s | %-20s | %-20s\n' points shards "task run s/cpu/MB" "task again s/cpu/MB" \
        "submit -n s/cpu/MB" "status s/cpu/MB"
    for case in "${CASES[@]}"; do
        points=${case%x*}
        shards=${case#*x}
        cube "$points"
        dir="$BASE/task-p${points}-s${shards}"
        rm -rf "$dir"
        mkdir -p "$dir"
        spec="$dir/scale.toml"
        write_spec "$spec" "scale-task-p${points}-s${shards}" "$shards" "" \
            "eta linear 0.5 0.99 $a" "d log 0.02 0.5 $b" "xi_e linear 0.005 0.08 $c"
        shard="$((shards / 2))/$shards"
        measure "$dir/task.t" "$IPVA" run "$spec" --out "$dir/results" --threads 1 --shard "$shard"
        measure "$dir/again.t" "$IPVA" run "$spec" --out "$dir/results" --threads 1 --shard "$shard"
        measure "$dir/submit.t" "$IPVA" slurm submit "$spec" --out "$dir/results" --dry-run --shards-per-task 10
        # Incomplete: status exits 1, which is not a failure here.
        /usr/bin/time -f '%e %U %S %M' -o "$dir/status.t" "$IPVA" status "$dir/results" >/dev/null 2>&1 || true
        row() { tail -n 1 "$1" | awk '{ printf "%6.2f %6.2f %6.0f", $1, $2 + $3, $4 / 1024 }'; }
        printf '%8d %6d | %-20s | %-20s | %-20s | %-20s\n' "$points" "$shards" "$(row "$dir/task.t")" \
            "$(row "$dir/again.t")" "$(row "$dir/submit.t")" "$(row "$dir/status.t")"
    done
    echo "(results under $BASE; the grid is ${a:-?} x ${b:-?} x ${c:-?} for the last case)"
}

# merge_cases: the --merge rows (see the header).
merge_cases() {
    printf '%-40s %8s %6s | %7s %7s %6s %9s | %7s %7s\n' dir rows shards "merge s" "cpu s" "MB" "s/1e4 row" \
        "stat s" "cpu s"
    for dir in "${CASES[@]}"; do
        shards=$(find "$dir/shards" -maxdepth 1 -name 'shard-*.parquet' | wc -l)
        # The rows, from the shards' .done markers ("hash rows size ...").
        rows=$(find "$dir/shards" -maxdepth 1 -name 'shard-*.done' -exec cat {} + | awk '{ s += $2 } END { print s + 0 }')
        measure "$dir/merge.$$.t" "$IPVA" merge "$dir"
        /usr/bin/time -f '%e %U %S %M' -o "$dir/status.$$.t" "$IPVA" status "$dir" >/dev/null 2>&1 || true
        read -r merge_s merge_u merge_y merge_kb < <(tail -n 1 "$dir/merge.$$.t")
        read -r status_s status_u status_y _ < <(tail -n 1 "$dir/status.$$.t")
        awk -v d="$dir" -v p="${rows:-0}" -v s="$shards" -v m="$merge_s" -v mu="$merge_u" -v my="$merge_y" \
            -v kb="$merge_kb" -v st="$status_s" -v su="$status_u" -v sy="$status_y" 'BEGIN {
            printf "%-40s %8d %6d | %7.2f %7.2f %6.0f %9.2f | %7.2f %7.2f\n",
                d, p, s, m, mu + my, kb / 1024, (p > 0 ? 1e4 * m / p : 0), st, su + sy }'
        rm -f "$dir/merge.$$.t" "$dir/merge.$$.t.log" "$dir/status.$$.t"
    done
}

if ((TASK)); then
    task_cases
    exit 0
fi
if ((MERGE)); then
    merge_cases
    exit 0
fi

printf '%7s %6s | %6s %6s %6s | %9s | %7s %7s %6s %9s | %7s %7s %9s\n' \
    points shards "plan s" "cpu s" "MB" "run ms/pt" "merge s" "cpu s" "MB" "cpu/1k sh" "stat s" "cpu s" "cpu/1k sh"
for case in "${CASES[@]}"; do
    points=${case%x*}
    shards=${case#*x}
    dir="$BASE/p${points}-s${shards}"
    rm -rf "$dir"
    mkdir -p "$dir"
    spec="$dir/scale.toml"
    if ((CUBE)); then
        cube "$points"
        write_spec "$spec" "scale-cube-p${points}-s${shards}" "$shards" "" \
            "eta linear 0.5 0.99 $a" "d log 0.02 0.5 $b" "xi_e linear 0.005 0.08 $c"
    else
        # A near-square grid with exactly `points` cells: the largest divisor <= sqrt(points).
        a=$(awk -v n="$points" 'BEGIN { a = int(sqrt(n)); while (n % a) a--; print a }')
        b=$((points / a))
        write_spec "$spec" "scale-p${points}-s${shards}" "$shards" "eta = 0.97" \
            "d log 0.02 0.5 $a" "xi_e linear 0.005 0.08 $b"
    fi
    measure "$dir/plan.t" "$IPVA" plan "$spec" --threads 1
    # The shards: JOBS processes at once, each a contiguous range.
    per=$(((shards + JOBS - 1) / JOBS))
    pids=()
    for ((j = 0; j < JOBS; j++)); do
        first=$((j * per))
        ((first < shards)) || break
        last=$((first + per - 1))
        ((last < shards)) || last=$((shards - 1))
        measure "$dir/run$j.t" "$IPVA" run "$spec" --out "$dir/results" --threads 1 --shard "$first-$last/$shards" &
        pids+=($!)
    done
    for pid in "${pids[@]}"; do wait "$pid"; done
    run_cpu=$(cat "$dir"/run*.t | awk '{ s += $2 + $3 } END { print s }')
    measure "$dir/merge.t" "$IPVA" merge "$dir/results"
    measure "$dir/status.t" "$IPVA" status "$dir/results"
    read -r plan_s plan_u plan_y plan_kb <"$dir/plan.t"
    read -r merge_s merge_u merge_y merge_kb <"$dir/merge.t"
    read -r status_s status_u status_y _ <"$dir/status.t"
    awk -v p="$points" -v s="$shards" -v plan="$plan_s" -v pc="$plan_u" -v py="$plan_y" -v pkb="$plan_kb" \
        -v cpu="$run_cpu" -v m="$merge_s" -v mu="$merge_u" -v my="$merge_y" -v kb="$merge_kb" \
        -v st="$status_s" -v su="$status_u" -v sy="$status_y" 'BEGIN {
        printf "%7d %6d | %6.2f %6.2f %6.0f | %9.2f | %7.2f %7.2f %6.0f %9.2f | %7.2f %7.2f %9.2f\n",
            p, s, plan, pc + py, pkb / 1024, 1000 * cpu / p, m, mu + my, kb / 1024, 1000 * (mu + my) / s,
            st, su + sy, 1000 * (su + sy) / s }'
done
echo "(results under $BASE; run ms/pt is CPU time of all shard processes per point, trivial ensembles)"
