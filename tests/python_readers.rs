//! The merged points.parquet opens in pyarrow, polars and DuckDB (tests/python/check_points.py).
//! Without those packages the test prints a loud SKIPPED line and passes, unless
//! IPVA_REQUIRE_PYTHON=1, when it fails.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

#[test]
fn points_parquet_reads_in_pyarrow_polars_and_duckdb() {
    let available = Command::new("python3")
        .args(["-c", "import pyarrow, polars, duckdb"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !available {
        let required = std::env::var("IPVA_REQUIRE_PYTHON").is_ok_and(|v| v == "1");
        assert!(!required, "IPVA_REQUIRE_PYTHON=1 but python3 cannot import pyarrow, polars and duckdb");
        eprintln!(
            "SKIPPED: points_parquet_reads_in_pyarrow_polars_and_duckdb: python3 cannot import pyarrow, polars and duckdb (pip install pyarrow polars duckdb; set IPVA_REQUIRE_PYTHON=1 to make this a failure)"
        );
        return;
    }
    let dir = temp_dir("python");
    write(&dir, "s.toml", &small_spec("py", ""));
    run_ok(&dir, &["run", "s.toml"]);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_points.py");
    let out =
        Command::new("python3").arg(&script).arg(dir.join("results/py/points.parquet")).arg("9").output().unwrap();
    assert!(
        out.status.success(),
        "check_points.py failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
