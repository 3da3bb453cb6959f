//! Helpers for the integration tests: run the real binary, write specs to a temp directory,
//! read Parquet back with the parquet crate and compare tables column by column.

#![allow(dead_code)]

pub mod slurm;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use ipva::arrow::array::{Array, Float64Array};
use ipva::arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

/// A fresh, empty directory for one test under cargo's per-target temp directory.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

pub fn ipva() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ipva"))
}

/// Start ipva with `args` in `cwd` in the background, its output discarded (a run to kill).
pub fn spawn_quiet(cwd: &Path, args: &[&str]) -> std::process::Child {
    ipva()
        .args(args)
        .current_dir(cwd)
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

/// Run ipva with `args` in `cwd`; returns the output (stderr kept for assertions).
pub fn run(cwd: &Path, args: &[&str]) -> Output {
    ipva().args(args).current_dir(cwd).output().unwrap()
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Run and require success, printing the output on failure.
pub fn run_ok(cwd: &Path, args: &[&str]) -> Output {
    let out = run(cwd, args);
    assert!(out.status.success(), "ipva {args:?} failed:\n{}\n{}", String::from_utf8_lossy(&out.stdout), stderr(&out));
    out
}

/// A small 3 x 3 quarter-car sweep over (d, xi_e), quick enough for tests.
pub fn small_spec(name: &str, extra: &str) -> String {
    format!(
        r#"name = "{name}"
model = "quarter-car"
seed = 7
{extra}

[fixed]
eta = 0.97
table = "table-3.3"

[[axis]]
key = "d"
values = [0.02, 0.09, 0.2]

[[axis]]
key = "xi_e"
linear = {{ start = 0.02, stop = 0.08, num = 3 }}

[ensemble]
realizations = 48
t_end = 150.0
burn_in = 50.0
dt = 0.02
"#
    )
}

/// [`small_spec`] with 16 short realizations a point: a run of the 3 x 3 map takes well under
/// a second, for tests of the files and commands rather than the numbers.
pub fn quick_spec(name: &str, extra: &str) -> String {
    small_spec(name, extra)
        .replace("realizations = 48", "realizations = 16")
        .replace("t_end = 150.0", "t_end = 20.0")
        .replace("burn_in = 50.0", "burn_in = 5.0")
}

/// Fig. 2.7a's plane (sdof, eta = 0.6, mu_r = 0.3, xi = 0.02, seed 9) over `xi_p` in
/// [0.015, 0.08] with `xi_p_values` values and the `D` axis given as its TOML value (`linear =
/// {...}` or `values = [...]`), with an `[ensemble]` of `realizations`, `t_end` and `burn_in`,
/// then `extra` (a `[prune]` section, say).
pub fn sdof_plane_spec(
    name: &str,
    shards: usize,
    xi_p_values: usize,
    d_axis: &str,
    ensemble: (u64, f64, f64),
    extra: &str,
) -> String {
    let (realizations, t_end, burn_in) = ensemble;
    format!(
        r#"name = "{name}"
model = "sdof"
seed = 9
shards = {shards}
[fixed]
eta = 0.6
mu_r = 0.3
xi = 0.02
[[axis]]
key = "xi_p"
linear = {{ start = 0.015, stop = 0.08, num = {xi_p_values} }}
[[axis]]
key = "D"
{d_axis}
[ensemble]
realizations = {realizations}
t_end = {t_end:.1}
burn_in = {burn_in:.1}
{extra}
"#
    )
}

/// All rows of a Parquet file, read with the parquet crate.
pub fn read(path: &Path) -> RecordBatch {
    let file = File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
    let schema = builder.schema().clone();
    let batches: Vec<_> = builder.build().unwrap().map(|b| b.unwrap()).collect();
    ipva::arrow::compute::concat_batches(&schema, &batches).unwrap()
}

/// Every column of `a` equals the same column of `b`, floats compared bit for bit.
pub fn assert_same_values(a: &RecordBatch, b: &RecordBatch) {
    let names = |t: &RecordBatch| t.schema().fields().iter().map(|f| f.name().clone()).collect::<Vec<_>>();
    assert_eq!(names(a), names(b), "column lists differ");
    assert_eq!(a.num_rows(), b.num_rows(), "row counts differ");
    for (i, name) in names(a).iter().enumerate() {
        let (x, y) = (a.column(i), b.column(i));
        if let (Some(x), Some(y)) =
            (x.as_any().downcast_ref::<Float64Array>(), y.as_any().downcast_ref::<Float64Array>())
        {
            let bits = |c: &Float64Array| c.values().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(x), bits(y), "column `{name}` differs");
            assert_eq!(x.nulls(), y.nulls(), "nulls of `{name}` differ");
        } else {
            assert!(x.as_ref() == y.as_ref(), "column `{name}` differs");
        }
    }
}

/// The Parquet key-value metadata value of `key`.
pub fn metadata(path: &Path, key: &str) -> Option<String> {
    let file = File::open(path).unwrap();
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
    builder
        .metadata()
        .file_metadata()
        .key_value_metadata()?
        .iter()
        .find(|kv| kv.key == key)
        .and_then(|kv| kv.value.clone())
}

/// A float column by name.
pub fn floats(batch: &RecordBatch, name: &str) -> Vec<f64> {
    let c = batch.column_by_name(name).unwrap_or_else(|| panic!("no column `{name}`"));
    c.as_any().downcast_ref::<Float64Array>().unwrap_or_else(|| panic!("`{name}` is not f64")).values().to_vec()
}

/// A text column by name (plain or dictionary-encoded, as `pdf_class`).
pub fn texts(batch: &RecordBatch, name: &str) -> Vec<String> {
    ipva::io::table::strings(batch, name).unwrap_or_else(|e| panic!("`{name}`: {e:#}"))
}

/// The small quarter-car sweep of [`small_spec`] in two shards with `[prune] method =
/// "test-three-stages"` (the staged driver's test strategy), or without it (`staged` false),
/// at `realizations` a point.
pub fn three_stage_spec(name: &str, staged: bool, realizations: u64) -> String {
    let prune = if staged { "[prune]\nmethod = \"test-three-stages\"\n" } else { "" };
    small_spec(name, &format!("shards = 2\n{prune}"))
        .replace("realizations = 48", &format!("realizations = {realizations}"))
}

/// A staged run of the test strategy (`staged`, its `points.parquet`) equals the unstaged sweep
/// (`plain`) in every cell it computed, bit for bit, except the one cell its third stage
/// revisited with twice the realizations, which equals that cell of the unstaged sweep at twice
/// the realizations (`doubled`); the cells it did not compute are filled, without numbers.
/// Returns the revisited cell and the number of cells computed.
pub fn assert_three_stages_equal_unstaged(
    staged: &RecordBatch,
    plain: &RecordBatch,
    doubled: &RecordBatch,
) -> (usize, usize) {
    use ipva::arrow::array::UInt64Array;
    let realizations = |t: &RecordBatch| -> Vec<u64> {
        let c = t.column_by_name("realizations").expect("realizations");
        c.as_any().downcast_ref::<UInt64Array>().expect("u64").values().to_vec()
    };
    assert_eq!(staged.num_rows(), plain.num_rows(), "one row per cell");
    assert_eq!(texts(staged, "key"), texts(plain, "key"), "the grid's cells in grid order");
    let source = texts(staged, "class_source");
    let computed: Vec<bool> = source.iter().map(|s| s == "monte-carlo").collect();
    assert!(source.iter().all(|s| s == "monte-carlo" || s == "filled"), "{source:?}");
    assert!(computed.iter().filter(|&&c| c).count() > staged.num_rows() / 2, "more than stage one: {source:?}");
    let (got, once) = (realizations(staged), realizations(plain));
    let revisited: Vec<usize> = (0..got.len()).filter(|&k| computed[k] && got[k] != once[k]).collect();
    assert_eq!(revisited.len(), 1, "one cell revisited: {got:?}");
    let k = revisited[0];
    assert_eq!(got[k], 2 * once[k], "revisited with twice the realizations");
    for name in ["theta_dot_ms", "curvature", "power_harvested", "sprung_acceleration_rms", "turn_rate"] {
        let (s, p, d) = (floats(staged, name), floats(plain, name), floats(doubled, name));
        for i in 0..s.len() {
            match (computed[i], i == k) {
                (false, _) => assert!(s[i].is_nan(), "a filled cell carries no Monte Carlo number"),
                (true, true) => assert_eq!(s[i].to_bits(), d[i].to_bits(), "{name} of the revisited cell {i}"),
                (true, false) => assert_eq!(s[i].to_bits(), p[i].to_bits(), "{name} of cell {i}"),
            }
        }
    }
    let (s, p, d) = (texts(staged, "pdf_class"), texts(plain, "pdf_class"), texts(doubled, "pdf_class"));
    for i in (0..s.len()).filter(|&i| computed[i]) {
        assert_eq!(s[i], if i == k { d[i].clone() } else { p[i].clone() }, "pdf_class of cell {i}");
    }
    (k, computed.iter().filter(|&&c| c).count())
}

/// The exact classes of the exact model's n × n plane (`langevin-circle`, κ₁ from 1 to 5, κ₂
/// from −3 to 1) for each cell (plan order, κ₂ fastest): bimodal below the window-fit
/// boundary; and the cell's distance from that boundary along κ₂, in cells.
pub fn circle_plane_exact(n: usize) -> (Vec<&'static str>, Vec<f64>) {
    let kernel = ipva::ensemble::pdf::CurvatureKernel::new(
        ipva::ensemble::EnsembleSettings::default().curvature_window,
        ipva::ensemble::pdf::KernelShape::Indicator,
    );
    let step = 4.0 / (n - 1) as f64;
    let (mut class, mut distance) = (Vec::with_capacity(n * n), Vec::with_capacity(n * n));
    for i in 0..n {
        let star = ipva::linear::circle::window_fit_boundary(1.0 + step * i as f64, &kernel)
            .expect("a boundary on every line");
        for j in 0..n {
            let kappa_2 = -3.0 + step * (j as f64);
            class.push(if kappa_2 < star { "bimodal" } else { "monomodal" });
            distance.push((kappa_2 - star).abs() / step);
        }
    }
    (class, distance)
}
