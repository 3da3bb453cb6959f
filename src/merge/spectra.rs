//! `spectra.parquet`: the per-point PSDs of a sweep (the `psd_*` list columns of
//! `points.parquet`) in long format, one row per (point, quantity, frequency bin) —
//! `point_index`, `key`, `quantity` (the signal: generator_velocity, sprung_acceleration,
//! ...), `omega_over_omega0`, `psd` ± `psd_se` (Monte Carlo, one-sided, area = mean square)
//! and `psd_linear` (the optimal linear benchmark's exact PSD, eq. 3.30's transfer function).
//! Long format so that one filter in pandas, polars or DuckDB selects a curve.

use std::path::{Path, PathBuf};

use super::source::Points;
use crate::arrow::array::{Array, Float64Array, ListArray, StringArray, UInt64Array};
use crate::arrow::record_batch::RecordBatch;
use crate::io::FileError;
use crate::io::error::Result;
use crate::io::stream::StreamWriter;
use crate::io::table::{self, Table};
use crate::sweep_spec::Plan;

/// The column holding the bins' ω/ω0.
const OMEGA: &str = "psd_omega_over_omega0";

/// The signals with spectra in a points table, in column order.
fn signals(schema: &crate::arrow::datatypes::Schema) -> Vec<String> {
    schema
        .fields()
        .iter()
        .filter_map(|f| f.name().strip_prefix("psd_")?.strip_suffix("_linear").map(String::from))
        .collect()
}

fn lists<'a>(batch: &'a RecordBatch, name: &str) -> Result<&'a ListArray> {
    table::column::<ListArray>(batch, name)
}

fn row_values(list: &ListArray, name: &str, row: usize) -> Result<Vec<f64>> {
    let values = list.value(row);
    let floats = values
        .as_any()
        .downcast_ref::<Float64Array>()
        .ok_or_else(|| FileError::column(name, "is not of float lists"))?;
    Ok(floats.values().to_vec())
}

/// The long-format rows of one batch of points for one signal.
fn signal_rows(batch: &RecordBatch, signal: &str) -> Result<Table> {
    let index = table::column::<UInt64Array>(batch, "point_index")?;
    let keys = table::column::<StringArray>(batch, "key")?;
    let omega = lists(batch, OMEGA)?;
    let (mut point, mut key) = (Vec::new(), Vec::new());
    let (mut w, mut psd, mut se, mut linear) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let names = [format!("psd_{signal}"), format!("psd_{signal}_se"), format!("psd_{signal}_linear")];
    let columns = [lists(batch, &names[0])?, lists(batch, &names[1])?, lists(batch, &names[2])?];
    for r in 0..batch.num_rows() {
        let bins = row_values(omega, OMEGA, r)?;
        let [p, s, l] = [0, 1, 2].map(|c| row_values(columns[c], &names[c], r));
        let [p, s, l] = [p?, s?, l?];
        if [p.len(), s.len(), l.len()].iter().any(|&n| n != bins.len()) {
            let problem = format!("holds at point {} a list of another length than {OMEGA}", index.value(r));
            return Err(FileError::column(&names[0], problem));
        }
        for b in 0..bins.len() {
            point.push(index.value(r));
            key.push(keys.value(r).to_string());
            w.push(bins[b]);
            psd.push(p[b]);
            se.push(s[b]);
            linear.push(l[b]);
        }
    }
    let unit = "mean square per unit omega/omega0";
    let mut t = Table::default();
    let n = point.len();
    t.u64("point_index", "", point);
    t.text("key", key);
    t.text("quantity", std::iter::repeat_n(signal, n));
    t.f64("omega_over_omega0", "1", w);
    t.f64("psd", unit, psd);
    t.f64("psd_se", unit, se);
    t.f64("psd_linear", unit, linear);
    Ok(t)
}

/// Write `spectra.parquet` from the merged points, when the sweep computed spectra: signal
/// after signal, a row group of points at a time.
pub fn write(plan: &Plan, points: &Points, dir: &Path) -> Result<Option<PathBuf>> {
    let schema = points.schema()?;
    if schema.column_with_name(OMEGA).is_none() {
        return Ok(None);
    }
    let path = crate::results::ResultsDir::new(dir).spectra();
    let mut writer: Option<StreamWriter> = None;
    for signal in signals(&schema) {
        let names = [
            "point_index".to_string(),
            "key".to_string(),
            OMEGA.to_string(),
            format!("psd_{signal}"),
            format!("psd_{signal}_se"),
            format!("psd_{signal}_linear"),
        ];
        let wanted: Vec<&str> = names.iter().map(String::as_str).collect();
        for batch in points.batches(&wanted)? {
            let t = signal_rows(&batch?, &signal)?;
            let units = t.units_json();
            let batch = t.finish()?;
            if writer.is_none() {
                let meta = crate::results::rows::meta(plan, "spectra", None, units);
                writer = Some(StreamWriter::create(&path, &batch.schema(), &meta)?);
            }
            writer.as_mut().map_or(Ok(()), |w| w.write(&batch))?;
        }
    }
    match writer {
        Some(w) => {
            w.finish()?;
            Ok(Some(path))
        }
        None => Ok(None),
    }
}
