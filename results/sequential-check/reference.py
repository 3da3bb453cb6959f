"""Wrong-class rate of the sequential stopping rule (issue 13): the 30 cells of a sequential map
whose curvature is closest to zero, each rerun as a fixed 40,000-realization ensemble with an
independent seed; the sequential class must never contradict the reference class.

    python3 results/sequential-check/reference.py results/ch3-class-f-map 30 40000 > results/sequential-check/ch3-class-f-map.md

Needs `ipva` built (cargo build --release) and pyarrow."""
import json, subprocess, sys, os, tomllib, tempfile
import pyarrow.parquet as pq

directory, count, reference_n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
seed = 9001
ipva = os.environ.get("IPVA", "target/release/ipva")
spec = tomllib.load(open(os.path.join(directory, "spec.toml"), "rb"))
rows = pq.read_table(os.path.join(directory, "points.parquet")).to_pylist()
axes = [a["key"] for a in spec["axis"]]
rows.sort(key=lambda r: abs(r["curvature_z"]) if r["curvature_z"] == r["curvature_z"] else 0.0)
chosen = rows[:count]
work = tempfile.mkdtemp(prefix="ipva-reference-")
out = []
for r in chosen:
    fixed = dict(spec.get("fixed", {}))
    for a in axes:
        fixed[a] = r[a]
    ensemble = {k: v for k, v in spec["ensemble"].items() if k != "adaptive"}
    ensemble["realizations"] = reference_n
    lines = [f'name = "ref-{r["key"]}"', f'model = "{spec["model"]}"', f"seed = {seed}", "[fixed]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in fixed.items()]
    lines += ["[ensemble]"] + [f"{k} = {json.dumps(v)}" for k, v in ensemble.items()]
    path = os.path.join(work, f'{r["key"]}.toml')
    open(path, "w").write("\n".join(lines) + "\n")
    res = os.path.join(work, r["key"])
    subprocess.run([ipva, "run", path, "--out", res], check=True, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    ref = pq.read_table(os.path.join(res, "points.parquet")).to_pylist()[0]
    out.append((r, ref))
    print(f"{r['key']}: sequential {r['pdf_class']} at n = {r['realizations_used']} ({r['stop_reason']}); reference {ref['pdf_class']}", file=sys.stderr)

decided = lambda c: c in ("monomodal", "bimodal", "rotation-flat")
both = [(s, f) for s, f in out if decided(s["pdf_class"]) and decided(f["pdf_class"])]
wrong = [(s, f) for s, f in both if s["pdf_class"] != f["pdf_class"]]
print(f"# Sequential classes against {reference_n:,}-realization references: `{directory}`\n")
print(f"The {count} cells with the smallest |curvature / SE| of the sequential map, each rerun as a fixed")
print(f"ensemble of {reference_n:,} realizations with seed {seed} (the map's seed is {spec.get('seed', 1)}, so the")
print("reference shares no random stream with it), same t_end, burn-in, dt and scheme.\n")
print("| cell | sequential class | n used | stop | z | reference class | reference curvature ± SE |")
print("|---|---|---|---|---|---|---|")
for s, f in out:
    cell = ", ".join(f"{a} = {s[a]:.4g}" for a in axes)
    print(f"| {cell} | {s['pdf_class']} | {s['realizations_used']} | {s['stop_reason']} | {s['curvature_z']:+.2f} | {f['pdf_class']} | {f['curvature']:+.4f} ± {f['curvature_se']:.4f} |")
print(f"\nBoth determined: {len(both)} of {count}; contradictions: {len(wrong)}.")
