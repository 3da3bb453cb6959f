#!/bin/bash
# Every WPI variant of docs/wpi.md section 6 on the ch. 3 base case (ch3-eta) and the class-F
# map (ch3-class-f-map), each beside the committed Monte Carlo classes, then one table:
#   results/wpi-variants/run.sh [SCRATCH]      # about 30 min on 2 cores
#   python3 results/wpi-variants/collect.py SCRATCH results/wpi-variants/variants.parquet
set -euo pipefail
cd "$(dirname "$0")/../.."
scratch=${1:-/tmp/ipva-wpi-variants}
cargo build --release --quiet
full="--sensitivity seed --pseudo-states seed --horizon-rule seed"
run() {
    local study=$1 name=$2; shift 2
    local dir=$scratch/$study-$name
    rm -rf "$dir"; mkdir -p "$dir"
    cp "results/$study/points.parquet" "results/$study/spec.toml" "$dir/"
    target/release/ipva wpi "sweeps/$study.toml" --out "$dir" "$@" > "$dir/log" 2>&1
    tail -3 "$dir/log" | head -2
}
s="--sensitivity seed"
for study in ch3-eta ch3-class-f-map; do
    run $study bvp
    run $study bvp-s --horizon-s 50
    run $study bvprule --horizon-rule seed
    run $study seed $s
    run $study seed-s $s --horizon-s 50
    run $study seedrule $s --horizon-rule seed
    run $study bvpps --pseudo-states seed
    run $study seedps $s --pseudo-states seed
    run $study full $full
    run $study full-s $full --horizon-s 50
    run $study marginal-rest --terminal marginal --bc rest
    run $study marginal-stationary --terminal marginal --bc stationary
done
run ch3-class-f-map seed-p2 $s --perturbed 2
run ch3-class-f-map seed-p5 $s --perturbed 5
run ch3-eta bvprule-s --horizon-rule seed --horizon-s 50
run ch3-eta seedrule-s $s --horizon-rule seed --horizon-s 50
run ch3-eta seedps-s $s --pseudo-states seed --horizon-s 50
run ch3-eta full-sigma6 $full --sigma 1e6
run ch3-eta full-s-sigma6 $full --sigma 1e6 --horizon-s 50
for k in 1 2 3 4 5 6; do run ch3-eta seed-p$k $s --perturbed $k; done
run ch3-eta seed-p5-e2 $s --perturbed 5 --perturbation 1e-2
run ch3-eta seed-p5-e4 $s --perturbed 5 --perturbation 1e-4
run ch3-eta bvp-p5 --perturbed 5
run ch3-eta seedps-p5 $s --pseudo-states seed --perturbed 5
run ch3-eta marginal-seed --terminal marginal
