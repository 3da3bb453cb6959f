//! One row per grid cell from a pruned sweep's computed rows: what every strategy's merge
//! shares. Computed cells keep their rows as they are; the others get the identity and
//! parameter columns, a class from the strategy, and NaN (floats) or null elsewhere; every
//! cell gets `class_source`, and a strategy may add columns of its own.

use std::collections::HashMap;
use std::sync::Arc;

use super::{PruneError, StageRows};
use crate::arrow::array::{Array, ArrayRef, DictionaryArray, Float64Array, Int8Array, UInt32Array, UInt64Array};
use crate::arrow::datatypes::{DataType, Field, Int8Type, Schema};
use crate::arrow::record_batch::RecordBatch;
use crate::ensemble::pdf::PdfClass;
use crate::io::table::{self, Table};
use crate::sweep_spec::Plan;

/// `class_source` of a cell whose class Monte Carlo computed.
pub const FROM_MONTE_CARLO: &str = "monte-carlo";
/// `class_source` of a cell that took the class of its nearest computed cell.
pub const FILLED: &str = "filled";
/// `class_source` of a cell that took the averaged detector's confident class.
pub const FROM_AVERAGED: &str = "averaged";

/// A lower layer's error as a [`PruneError`].
pub(crate) fn rows_error(e: impl Into<super::Cause>) -> PruneError {
    PruneError::Rows(e.into())
}

/// The computed rows of the stages `done` that ran the sweep's own evaluation, joined in stage
/// order (`None` where no stage computed any), with the units of the first.
pub fn joined(done: &[&StageRows]) -> Result<Option<(RecordBatch, String)>, PruneError> {
    let with_rows: Vec<&StageRows> = done.iter().copied().filter(|d| d.rows.is_some()).collect();
    let Some(first) = with_rows.first() else { return Ok(None) };
    let batches: Vec<RecordBatch> = with_rows.iter().filter_map(|d| d.rows.clone()).collect();
    let schema = batches[0].schema();
    let all = if batches.len() == 1 {
        batches.into_iter().next().expect("one batch")
    } else {
        crate::arrow::compute::concat_batches(&schema, &batches).map_err(rows_error)?
    };
    Ok(Some((all, first.units.clone())))
}

/// The computed row of each grid cell (plan order), `None` for a cell Monte Carlo skipped.
pub fn computed_rows(plan: &Plan, computed: &RecordBatch) -> Result<Vec<Option<u32>>, PruneError> {
    let keys = table::column::<UInt64Array>(computed, "key_u64").map_err(rows_error)?;
    let row_of: HashMap<u64, u32> = (0..computed.num_rows()).map(|r| (keys.value(r), r as u32)).collect();
    Ok(plan.points.iter().map(|p| row_of.get(&p.key).copied()).collect())
}

/// The computed class of each grid cell, `None` where it was not computed.
pub fn computed_classes(computed: &RecordBatch, rows: &[Option<u32>]) -> Result<Vec<Option<String>>, PruneError> {
    let classes = table::strings(computed, "pdf_class").map_err(rows_error)?;
    Ok(rows.iter().map(|r| r.map(|r| classes[r as usize].clone())).collect())
}

/// Every grid cell's row: `filled[k]` is the class of an uncomputed cell k (ignored for
/// computed ones), `filled_source` its `class_source`; `extra` holds per-cell columns (one
/// value per grid cell, plan order) appended after `class_source`.
pub fn every_cell(
    plan: &Plan,
    computed: &RecordBatch,
    rows: &[Option<u32>],
    filled: &[&str],
    filled_source: &str,
    extra: Option<Table>,
) -> Result<RecordBatch, PruneError> {
    every_cell_sourced(plan, computed, rows, filled, &vec![filled_source; rows.len()], extra)
}

/// [`every_cell`] with each uncomputed cell's own `class_source` (`sources[k]`, ignored for
/// computed cells).
pub fn every_cell_sourced(
    plan: &Plan,
    computed: &RecordBatch,
    rows: &[Option<u32>],
    filled: &[&str],
    sources: &[&str],
    extra: Option<Table>,
) -> Result<RecordBatch, PruneError> {
    let computed_class = computed_classes(computed, rows)?;
    let class: Vec<&str> = (0..rows.len()).map(|k| computed_class[k].as_deref().unwrap_or(filled[k])).collect();
    let points: Vec<&crate::sweep_spec::PlannedPoint> = plan.points.iter().collect();
    let identity = crate::results::rows::identity_table(plan, &points).finish().map_err(rows_error)?;
    let take = UInt32Array::from(rows.to_vec());
    let mut fields = Vec::new();
    let mut arrays: Vec<ArrayRef> = Vec::new();
    for field in computed.schema().fields() {
        let name = field.name();
        let array: ArrayRef = if let Some(column) = identity.column_by_name(name) {
            column.clone()
        } else if name == "pdf_class" {
            Arc::new(class.iter().copied().collect::<DictionaryArray<Int8Type>>())
        } else if name == "class_code" {
            Arc::new(Int8Array::from_iter_values(class.iter().map(|c| PdfClass::code_of(c))))
        } else {
            let column = computed.column_by_name(name).ok_or_else(|| rows_error(format!("column {name} vanished")))?;
            let taken = crate::arrow::compute::take(column.as_ref(), &take, None).map_err(rows_error)?;
            match taken.data_type() {
                // Uncomputed cells have no Monte Carlo numbers: NaN, so that float readers and
                // the maps see "no value" without null handling.
                DataType::Float64 => {
                    let f = taken
                        .as_any()
                        .downcast_ref::<Float64Array>()
                        .ok_or_else(|| rows_error(format!("column {name} is not f64")))?;
                    Arc::new(Float64Array::from_iter_values(
                        (0..f.len()).map(|i| if f.is_null(i) { f64::NAN } else { f.value(i) }),
                    ))
                }
                _ => taken,
            }
        };
        let nullable = field.is_nullable() || array.null_count() > 0;
        fields.push(Field::new(name, array.data_type().clone(), nullable).with_metadata(field.metadata().clone()));
        arrays.push(array);
    }
    let mut source = Table::default();
    source.text("class_source", rows.iter().zip(sources).map(|(r, &s)| if r.is_some() { FROM_MONTE_CARLO } else { s }));
    for t in std::iter::once(source).chain(extra) {
        let t = t.finish().map_err(rows_error)?;
        for (field, column) in t.schema().fields().iter().zip(t.columns()) {
            fields.push(field.as_ref().clone());
            arrays.push(column.clone());
        }
    }
    RecordBatch::try_new(Arc::new(Schema::new(fields)), arrays).map_err(rows_error)
}
