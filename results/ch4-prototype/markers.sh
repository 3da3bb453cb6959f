#!/bin/bash
# Run with ipva on PATH, e.g. PATH=target/release:$PATH results/ch4-prototype/markers.sh; about 15 s on 2 cores (engine 0.3, AVX-512).
# Prints one markdown row per marker: label, D, xi_e, (xi_f, xi_p, xi), class, curvature at 0 ± SE, full-turn fraction.
# The experimental markers of fig. 4.6 / 4.7 (table 4.1 xi_e, table 4.4 damping per load).
base="--model sdof-harvester --set table=table-4.3 --set eta=0.45 --set mu_r=2.43 --set mu_p=0.38 --set mu_g=0.28 --set alpha=5.93 --realizations 8000 --t-end 1600 --burn-in 100"
run() { # label D xi_e xi_f xi_p xi
  out=$(ipva point $base --set D=$2 --set xi_e=$3 --set xi_f=$4 --set xi_p=$5 --set xi=$6 --json 2>/dev/null)
  python3 -c "
import json,sys; r=json.loads(sys.argv[1]); c=r['pdf']
print('| $1 | $2 | $3 | ($4, $5, $6) | %s | %+.4f ± %.4f | %.3f |' % (c['class'], c['second_derivative'], c['second_derivative_se'], r['rotation']['full_turn_fraction']))" "$out"
}
run "0.8 g, open circuit" 0.2687 0.0 0.005 0.004 0.0821
run "0.8 g, 10 Ω" 0.2687 0.02 0.0 0.0 0.1093
run "0.8 g, 3.9 Ω" 0.2687 0.037 0.0 0.0 0.1093
run "0.8 g, 1 Ω" 0.2687 0.0637 0.0025 0.0 0.1093
run "0.8 g, short circuit (ξe,max)" 0.2687 0.073 0.0025 0.0 0.1093
run "0.6 g, open circuit" 0.1511 0.0 0.005 0.004 0.0821
run "0.6 g, 10 Ω" 0.1511 0.02 0.0 0.0 0.1093
run "0.6 g, 3.9 Ω" 0.1511 0.037 0.0 0.0 0.1093
run "0.6 g, 1 Ω" 0.1511 0.0637 0.0025 0.0 0.1093
