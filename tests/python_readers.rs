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

/// Two sweeps of one grid that differ in their ensemble settings, read as an analyst would
/// (tests/python/check_queries.py): exact filters on an axis value in DuckDB, polars and
/// pandas, `<axis>_index`, the class as a category, the sweeps concatenated and told apart by
/// `spec_hash` and `run_key`, and every one-liner of the README.
#[test]
fn exact_filters_concatenation_and_the_readme_one_liners() {
    let available = Command::new("python3")
        .args(["-c", "import pyarrow, polars, duckdb, pandas"])
        .output()
        .is_ok_and(|o| o.status.success())
        && Command::new("duckdb").args(["-c", "select 1"]).output().is_ok_and(|o| o.status.success());
    if !available {
        let required = std::env::var("IPVA_REQUIRE_PYTHON").is_ok_and(|v| v == "1");
        assert!(
            !required,
            "IPVA_REQUIRE_PYTHON=1 but python3 cannot import pyarrow, polars, duckdb and pandas, or there is no duckdb command"
        );
        eprintln!(
            "SKIPPED: exact_filters_concatenation_and_the_readme_one_liners: needs python3 with pyarrow, polars, duckdb, pandas and the duckdb command (pip install pyarrow polars duckdb pandas duckdb-cli; set IPVA_REQUIRE_PYTHON=1 to make this a failure)"
        );
        return;
    }
    let dir = temp_dir("queries");
    let spec = |t_end: &str| {
        small_spec("analyst", "")
            .replace("values = [0.02, 0.09, 0.2]", "values = [0.02, 0.2]")
            .replace(
                "linear = { start = 0.02, stop = 0.08, num = 3 }",
                "linear = { start = 0.005, stop = 0.08, num = 4 }",
            )
            .replace("realizations = 48", "realizations = 16")
            .replace("t_end = 150.0", &format!("t_end = {t_end}"))
    };
    write(&dir, "a.toml", &spec("150.0"));
    write(&dir, "b.toml", &spec("160.0"));
    run_ok(&dir, &["run", "a.toml", "--out", "a"]);
    run_ok(&dir, &["run", "b.toml", "--out", "b"]);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_queries.py");
    let readme = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let out = Command::new("python3").arg(&script).arg(dir.join("a")).arg(dir.join("b")).arg(readme).output().unwrap();
    assert!(
        out.status.success(),
        "check_queries.py failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
