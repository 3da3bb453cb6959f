#!/usr/bin/env python3
"""What an analyst does with two ipva sweeps: exact filters, pivots, categories, concatenation.

Usage: check_queries.py DIR_A DIR_B README

DIR_A and DIR_B are merged sweeps of the same (d, xi_e) grid with xi_e = 0.005, 0.03, 0.055,
0.08 (a `linear` range whose binary formula gives 0.05499999999999999) and different ensemble
settings. Checks, in DuckDB, polars and pandas:
- an exact filter `xi_e = 0.055` finds the cells the spec meant, and so does `xi_e_index = 2`;
- a polars pivot of the map names its columns as the spec wrote the values;
- `pdf_class` reads as a category (pandas) and its codes agree with `class_code`;
- the two sweeps concatenate, share their point keys, and are told apart by `spec_hash` and
  `run_key` (one run key per row);
- every one-liner of README (the `python3 -c` and `duckdb -c` lines) runs on DIR_A.
Exits non-zero on failure.
"""

import re
import subprocess
import sys

import duckdb
import pandas as pd
import polars as pl


def main() -> int:
    a, b, readme = sys.argv[1], sys.argv[2], sys.argv[3]
    pa, pb = f"{a}/points.parquet", f"{b}/points.parquet"
    con = duckdb.connect()
    per_value = con.execute(f"select count(distinct d) from '{pa}'").fetchone()[0]

    (n,) = con.execute(f"select count(*) from '{pa}' where xi_e = 0.055").fetchone()
    assert n == per_value, f"duckdb: xi_e = 0.055 matched {n} rows, expected {per_value}"
    (n,) = con.execute(f"select count(*) from '{pa}' where xi_e_index = 2").fetchone()
    assert n == per_value, f"duckdb: xi_e_index = 2 matched {n} rows"
    (n,) = con.execute(f"select count(*) from '{pa}' where xi_e = 0.055 and xi_e_index = 2").fetchone()
    assert n == per_value, "xi_e_index and xi_e name different cells"

    frame = pl.read_parquet(pa)
    assert frame.filter(pl.col("xi_e") == 0.055).height == per_value, "polars: exact filter failed"
    pivot = pl.read_parquet(f"{a}/bifurcation_map.parquet").pivot(on="xi_e", index="d", values="pdf_class")
    assert "0.055" in pivot.columns, f"polars pivot columns {pivot.columns}"

    df = pd.read_parquet(pa)
    assert len(df[df.xi_e == 0.055]) == per_value, "pandas: exact filter failed"
    assert isinstance(df.pdf_class.dtype, pd.CategoricalDtype), f"pdf_class is {df.pdf_class.dtype}"
    codes = {"monomodal": 0, "bimodal": 1, "rotation-flat": 2, "undetermined": -1}
    assert all(codes[c] == k for c, k in zip(df.pdf_class, df.class_code)), "class_code disagrees"
    assert not (df.warnings == "").any(), "no warnings must read as null, not as empty text"
    assert not any(isinstance(v, str) for v in df.derived_from_table), "derived_from_table is not a list"

    both = con.execute(
        f"select sweep, spec_hash, count(*) as rows, count(distinct key) as keys, "
        f"count(distinct run_key) as runs from read_parquet(['{pa}', '{pb}']) group by sweep, spec_hash"
    ).fetchall()
    assert len(both) == 2, f"two sweeps, {len(both)} groups by (sweep, spec_hash): {both}"
    assert all(rows == runs for _, _, rows, _, runs in both), f"one run key per row: {both}"
    (keys, runs, rows) = con.execute(
        f"select count(distinct key), count(distinct run_key), count(*) from read_parquet(['{pa}', '{pb}'])"
    ).fetchone()
    assert keys * 2 == rows == runs, f"same grid: keys {keys}, run keys {runs}, rows {rows}"
    stacked = pl.concat([pl.read_parquet(pa), pl.read_parquet(pb)], how="vertical_relaxed")
    assert stacked.group_by("spec_hash").len().height == 2, "polars: spec_hash does not split the sweeps"

    lines = re.findall(r"^(?:python3|duckdb) -c .*$", open(readme).read(), flags=re.M)
    assert len(lines) >= 4, f"found only {len(lines)} one-liners in {readme}"
    for line in lines:
        command = line.replace("results/smoke", a)
        out = subprocess.run(["bash", "-c", command], capture_output=True, text=True)
        assert out.returncode == 0, f"README one-liner failed:\n{command}\n{out.stderr}"
    print(f"ok: exact filters, pivot, categories, concatenation of 2 sweeps, {len(lines)} README one-liners")
    return 0


if __name__ == "__main__":
    sys.exit(main())
