//! Branches and limit-point curves as Parquet (ZSTD), one row per point, written by
//! `io::table::write` (temporary name, fsync, rename: no partial file ever carries the final
//! name, DESIGN invariant 3; and the values' checksum).
//!
//! Curves (`ipva moments curve`): `curve` (u32 id), `point` (u32 order along the polyline),
//! `x_name`, `x`, `y_name`, `y`, `phi0` (0 on a limit point of the trivial branch), then the
//! moments `m_1000` … `m_0002` at the limit point. Branches (`ipva moments branch`):
//! `branch` ("trivial" / "bifurcated"), `point`, `param`, `value`, `phi0`, `det_jz`, moments.
//! The file's key-value metadata holds the model, the fixed parameters and the method.

use std::path::Path;
use std::sync::Arc;

use crate::arrow::array::{ArrayRef, Float64Array, StringArray, UInt32Array};
use nalgebra::DVector;

use super::cumulant::BranchMeanSquares;
use super::equations::{MOMENTS, moment_names};
use super::{BranchReport, Curve, MomentError, moments_of};
use crate::model::ParamSet;

/// A column under construction.
enum Column {
    U32(Vec<u32>),
    F64(Vec<f64>),
    Str(Vec<String>),
}

struct CurveTable {
    columns: Vec<(String, Column)>,
}

/// The type of a column, to declare a table's layout.
#[derive(Clone, Copy)]
enum Kind {
    U32,
    F64,
    Str,
}
use Kind::{F64, Str, U32};

impl CurveTable {
    fn new(names: &[(&str, Kind)]) -> CurveTable {
        let column = |k: Kind| match k {
            U32 => Column::U32(Vec::new()),
            F64 => Column::F64(Vec::new()),
            Str => Column::Str(Vec::new()),
        };
        CurveTable { columns: names.iter().map(|(n, k)| (n.to_string(), column(*k))).collect() }
    }
}

/// One row value.
enum Cell {
    U(u32),
    F(f64),
    S(String),
}

impl CurveTable {
    fn push(&mut self, row: Vec<Cell>) {
        for ((_, col), cell) in self.columns.iter_mut().zip(row) {
            match (col, cell) {
                (Column::U32(v), Cell::U(x)) => v.push(x),
                (Column::F64(v), Cell::F(x)) => v.push(x),
                (Column::Str(v), Cell::S(x)) => v.push(x),
                _ => unreachable!("row cells follow the column types"),
            }
        }
    }
}

fn io(path: &Path, e: impl std::fmt::Display) -> MomentError {
    MomentError::Output { path: path.display().to_string(), message: e.to_string() }
}

/// Through the one Parquet writer (`io::table::write`: ZSTD, checksum, temporary name,
/// fsync, rename), so a moments file is written like every other file of ipva.
fn write(path: &Path, table: CurveTable, metadata: Vec<(String, String)>) -> Result<(), MomentError> {
    let mut t = crate::io::table::Table::default();
    for (name, col) in table.columns {
        let array: ArrayRef = match col {
            Column::U32(v) => Arc::new(UInt32Array::from(v)),
            Column::F64(v) => Arc::new(Float64Array::from(v)),
            Column::Str(v) => Arc::new(StringArray::from(v)),
        };
        t.push(&name, "", array, false);
    }
    let batch = t.finish().map_err(|e| io(path, e))?;
    let meta: crate::io::table::Meta = metadata.into_iter().collect();
    crate::io::table::write(path, &batch, &meta).map_err(|e| io(path, format!("{e:#}")))
}

fn base_metadata(params: &ParamSet, method: &str) -> Vec<(String, String)> {
    let fixed: serde_json::Map<String, serde_json::Value> =
        params.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect();
    vec![
        ("ipva.model".into(), params.kind().name().into()),
        ("ipva.parameters".into(), serde_json::Value::Object(fixed).to_string()),
        ("ipva.method".into(), method.into()),
        (
            "ipva.units".into(),
            "dimensionless (eq. 2.5); moments m_pqrs = E[theta^p phi^q theta'^r phi'^s], \
             phi = psi - phi0, phi0 in rad"
                .into(),
        ),
    ]
}

/// The 13 moments of z (m_0100 = 0 is left out) as cells.
fn moment_cells(z: &DVector<f64>) -> Vec<Cell> {
    let v = moments_of(z).to_vector();
    (0..MOMENTS).filter(|&k| k != 1).map(|k| Cell::F(v[k])).collect()
}

fn moment_columns() -> Vec<String> {
    let names = moment_names();
    (0..MOMENTS).filter(|&k| k != 1).map(|k| names[k].clone()).collect()
}

fn with_moments(head: &[(&str, Kind)]) -> CurveTable {
    let mut t = CurveTable::new(head);
    for name in moment_columns() {
        t.columns.push((name, Column::F64(Vec::new())));
    }
    t
}

/// Write limit-point curves (eq. 2.17) as polylines.
pub fn write_curves(path: &Path, params: &ParamSet, curves: &[Curve]) -> Result<(), MomentError> {
    let mut t = with_moments(&[
        ("curve", U32),
        ("point", U32),
        ("x_name", Str),
        ("x", F64),
        ("y_name", Str),
        ("y", F64),
        ("phi0", F64),
    ]);
    for (id, c) in curves.iter().enumerate() {
        for (k, p) in c.points.iter().enumerate() {
            let mut row = vec![
                Cell::U(id as u32),
                Cell::U(k as u32),
                Cell::S(c.x_name.into()),
                Cell::F(p.x),
                Cell::S(c.y_name.into()),
                Cell::F(p.y),
                Cell::F(p.z[0]),
            ];
            row.extend(moment_cells(&p.z));
            t.push(row);
        }
    }
    let meta = base_metadata(
        params,
        "moments: limit-point curve det J_z = 0 on the trivial branch, Gaussian closure (eq. 2.17)",
    );
    write(path, t, meta)
}

/// Write both branches of a continuation (eq. 2.14), with the cumulant-neglect mean squares
/// (eq. 2.18; NaN where Newton failed) if given.
pub fn write_branch(
    path: &Path,
    params: &ParamSet,
    r: &BranchReport,
    cn: Option<&BranchMeanSquares>,
) -> Result<(), MomentError> {
    let mut t = with_moments(&[
        ("branch", Str),
        ("point", U32),
        ("param", Str),
        ("value", F64),
        ("phi0", F64),
        ("det_jz", F64),
    ]);
    if cn.is_some() {
        for name in ["cn_theta_dot_sq", "cn_phi_dot_sq"] {
            t.columns.push((name.into(), Column::F64(Vec::new())));
        }
    }
    let branches = std::iter::once(("trivial", &r.trivial, cn.map(|c| &c.trivial)))
        .chain(r.bifurcated.iter().map(|b| ("bifurcated", b, cn.map(|c| &c.bifurcated))));
    for (name, b, ms) in branches {
        for (k, p) in b.points.iter().enumerate() {
            let mut row = vec![
                Cell::S(name.into()),
                Cell::U(k as u32),
                Cell::S(r.param.into()),
                Cell::F(p.lambda),
                Cell::F(p.z[0]),
                Cell::F(p.det),
            ];
            row.extend(moment_cells(&p.z));
            if let Some(ms) = ms {
                let (a, b) = ms.get(k).copied().flatten().unwrap_or((f64::NAN, f64::NAN));
                row.extend([Cell::F(a), Cell::F(b)]);
            }
            t.push(row);
        }
    }
    let mut meta = base_metadata(
        params,
        "moments: pseudo-arc-length branch phi0(lambda), Gaussian closure (eq. 2.14); \
         cn_*: fourth-order cumulant neglect about phi0 (eq. 2.18)",
    );
    let critical: Vec<String> = r.critical.iter().map(|c| c.value.to_string()).collect();
    meta.push((format!("ipva.critical.{}", r.param), critical.join(",")));
    write(path, t, meta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::moments::{CurveSettings, limit_curves};
    use crate::model::ModelKind;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    use parquet::basic::Compression;

    /// A curve file reads back with its columns, ZSTD, metadata, and no temporary left over.
    #[test]
    fn curve_parquet_round_trips() {
        let mut p = ParamSet::defaults(ModelKind::Sdof);
        p.set("eta", 0.6).unwrap();
        p.set("D", 0.05).unwrap();
        let s = CurveSettings { x_range: (0.002, 0.1), y_range: (0.01, 0.09), step: 0.04, ..CurveSettings::default() };
        let curves = limit_curves(&p, "xi_p", "D", &s).unwrap();
        let dir = std::env::temp_dir().join(format!("ipva-moments-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("curve.parquet");
        write_curves(&path, &p, &curves).unwrap();
        let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert_eq!(leftovers.len(), 1);
        let file = std::fs::File::open(&path).unwrap();
        let builder = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
        let meta = builder.metadata().clone();
        let kv = meta.file_metadata().key_value_metadata().unwrap();
        assert!(kv.iter().any(|k| k.key == "ipva.model" && k.value.as_deref() == Some("sdof")));
        let col = meta.row_group(0).column(0);
        assert!(matches!(col.compression(), Compression::ZSTD(_)));
        let batch = builder.build().unwrap().next().unwrap().unwrap();
        let names: Vec<_> = batch.schema().fields().iter().map(|f| f.name().clone()).collect();
        assert_eq!(&names[..7], ["curve", "point", "x_name", "x", "y_name", "y", "phi0"]);
        assert!(names.contains(&"m_0002".to_string()) && !names.contains(&"m_0100".to_string()));
        assert_eq!(batch.num_rows(), curves[0].points.len());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
