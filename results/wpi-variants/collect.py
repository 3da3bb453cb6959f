"""One row per (study, variant, point) from the directories `run.sh` wrote, into OUT (Parquet),
and a summary: points converged and kept, agreement with the Monte Carlo class where both are
determined (every converged sign, and kept signs only), detector seconds per point.

    python3 results/wpi-variants/collect.py SCRATCH results/wpi-variants/variants.parquet
"""
import glob, os, sys

import pandas as pd
import pyarrow.parquet as pq

scratch = sys.argv[1] if len(sys.argv) > 1 else "/tmp/ipva-wpi-variants"
out = sys.argv[2] if len(sys.argv) > 2 else "results/wpi-variants/variants.parquet"
tables = []
names = {1: "bimodal", -1: "monomodal", 0: "rotation-flat"}
determined = {"bimodal", "monomodal", "rotation-flat"}
columns = ["study", "variant", "eta", "xi_e", "d", "mc_class", "converged", "wpi_sign", "kept", "beta",
           "curvature_over_p", "action", "ds", "d2s", "horizon", "seconds", "bc", "pseudo_states",
           "sensitivity", "terminal", "horizon_rule", "horizon_s"]
for path in sorted(glob.glob(f"{scratch}/*/wpi_map.parquet")):
    run = os.path.basename(os.path.dirname(path))
    study = "ch3-class-f-map" if run.startswith("ch3-class-f-map") else "ch3-eta"
    variant = run[len(study) + 1:]
    t = pq.read_table(path).to_pandas()
    if "pseudo_states" not in t:
        t["pseudo_states"] = "pontryagin"  # written before the key existed: ipva's costates held
    t.insert(0, "variant", variant)
    t.insert(0, "study", study)
    tables.append(t[columns])
    both = t[t.converged & t.mc_class.isin(determined)]
    agree = (both.wpi_sign.map(names) == both.mc_class).sum()
    kept = both[both.kept]
    agree_kept = (kept.wpi_sign.map(names) == kept.mc_class).sum()
    signs = "".join("x" if not c else {1: "+", -1: "-", 0: "0"}[s] for s, c in zip(t.wpi_sign, t.converged))
    print(f"{study:16} {variant:20} converged {t.converged.sum():3}/{len(t):3} kept {t.kept.sum():3} "
          f"agree {agree}/{len(both)} kept {agree_kept}/{len(kept)} "
          f"{t.seconds[t.converged].sum() / len(t):.2f} s/pt {signs if study == 'ch3-eta' else ''}")
pd.concat(tables).to_parquet(out, index=False, compression="zstd")
print(f"wrote {out}")
