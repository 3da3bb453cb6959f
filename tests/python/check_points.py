#!/usr/bin/env python3
"""Read an ipva points.parquet with pyarrow, polars and DuckDB and check that they agree.

Usage: check_points.py PATH [ROWS]

Checks: each reader sees ROWS rows (default: the `ipva.points` metadata), the point keys
are unique, `pdf_class` holds only known classes, and the `power_harvested_norm` and
`realizations` columns are identical across the three readers. Exits non-zero on failure.
"""

import sys

import duckdb
import polars as pl
import pyarrow.parquet as pq

CLASSES = {"monomodal", "bimodal", "rotation-flat", "undetermined"}


def main() -> int:
    path = sys.argv[1]
    table = pq.read_table(path)
    meta = pq.read_metadata(path).metadata
    rows = int(sys.argv[2]) if len(sys.argv) > 2 else int(meta[b"ipva.points"])
    assert meta[b"ipva.content"] == b"points", meta[b"ipva.content"]

    frame = pl.read_parquet(path)
    con = duckdb.connect()
    (count,) = con.execute(f"select count(*) from '{path}'").fetchone()
    duck = con.execute(
        f"select power_harvested_norm, realizations from '{path}' order by point_index"
    ).fetchall()

    assert table.num_rows == rows, f"pyarrow: {table.num_rows} rows, expected {rows}"
    assert frame.height == rows, f"polars: {frame.height} rows, expected {rows}"
    assert count == rows, f"duckdb: {count} rows, expected {rows}"
    assert frame["key"].n_unique() == rows, "point keys are not unique"
    classes = set(frame["pdf_class"].to_list())
    assert classes <= CLASSES, f"unknown pdf classes {classes - CLASSES}"

    ordered = frame.sort("point_index")
    power_pa = table.sort_by("point_index").column("power_harvested_norm").to_pylist()
    power_pl = ordered["power_harvested_norm"].to_list()
    power_dd = [r[0] for r in duck]
    assert power_pa == power_pl == power_dd, "power_harvested_norm differs between readers"
    assert all(p > 0 for p in power_pa), "power_harvested_norm must be positive"
    reals = set(ordered["realizations"].to_list()) | {r[1] for r in duck}
    assert len(reals) == 1, f"realizations differ: {reals}"
    print(f"ok: {rows} rows read alike by pyarrow, polars and duckdb; classes {sorted(classes)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
