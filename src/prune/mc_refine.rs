//! `mc-refine`: running and merging a pruned sweep (`[prune] method = "mc-refine"`, see
//! [`crate::spec::prune`]): the coarse stage's shards, then — from the coarse classes — the
//! refine stage's, each in its own shard directory (`shards/coarse/`, `shards/refine/`) with
//! the usual checkpoints, resumption and bit-identity; then one `points.parquet` with a row
//! for every grid cell, `class_source` saying whether its class came from Monte Carlo or was
//! filled from the nearest coarse cell (whose metrics it leaves null).

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, anyhow};
use arrow::array::{Array, ArrayRef, Float64Array, StringArray, UInt32Array, UInt64Array};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;

use crate::io::table::{self, Table};
use crate::merge::{self, MergeError, Merged};
use crate::spec::Plan;
use crate::spec::prune::{FILLED, FROM_MONTE_CARLO, Prune};
use crate::sweep::{self, SweepError};

/// The coarse stage's plan.
fn coarse_stage(plan: &Plan, prune: &Prune) -> Plan {
    let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
    plan.stage("coarse", &prune.coarse(&plan.lengths(), &coords))
}

/// The refine stage's plan, from the coarse stage's rows.
fn refine_stage(plan: &Plan, prune: &Prune, coarse: &RecordBatch) -> Result<Plan, MergeError> {
    let classes = crate::io::rows::classes_by_key(coarse)?;
    let class: Vec<Option<&str>> = plan.points.iter().map(|p| classes.get(&p.key).map(String::as_str)).collect();
    let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
    Ok(plan.stage("refine", &prune.refine(&plan.lengths(), &coords, &class)))
}

/// The stages whose points are known now: the coarse one, and the refine one once the
/// coarse stage can be merged.
pub fn stages(plan: &Plan) -> Vec<Plan> {
    let Some(prune) = &plan.prune else {
        return Vec::new();
    };
    let coarse = coarse_stage(plan, prune);
    let refine =
        merge::collect(&coarse, &plan.out_dir).ok().and_then(|(rows, _, _)| refine_stage(plan, prune, &rows).ok());
    std::iter::once(coarse).chain(refine).collect()
}

/// Run a pruned sweep to the end: coarse stage, refine stage, merge.
pub fn run(plan: &Plan, prune: &Prune) -> anyhow::Result<Merged> {
    let dir = &plan.out_dir;
    let coarse = coarse_stage(plan, prune);
    eprintln!("[ipva] {}: coarse stage, {} of {} points", plan.name, coarse.points.len(), plan.points.len());
    sweep::run_all_shards(&coarse).map_err(SweepError::into_anyhow)?;
    let (coarse_rows, _, _) = merge::collect(&coarse, dir)?;
    let refine = refine_stage(plan, prune, &coarse_rows)?;
    eprintln!(
        "[ipva] {}: refine stage, {} points near class changes ({} left to fill)",
        plan.name,
        refine.points.len(),
        plan.points.len() - coarse.points.len() - refine.points.len()
    );
    sweep::run_all_shards(&refine).map_err(SweepError::into_anyhow)?;
    Ok(merge(plan, dir)?)
}

/// Merge both stages of a pruned sweep into outputs with one row per grid cell.
pub fn merge(plan: &Plan, dir: &Path) -> Result<Merged, MergeError> {
    let prune = plan.prune.as_ref().ok_or_else(|| anyhow!("not a pruned sweep"))?;
    let rerun = |e: MergeError| match e {
        MergeError::MissingShards { .. } => MergeError::Io(anyhow!(
            "{}: a stage of this pruned sweep is unfinished ({e}); pruned sweeps run as one job: ipva run {} --out {}",
            dir.display(),
            dir.join(sweep::SPEC_COPY).display(),
            dir.display()
        )),
        other => other,
    };
    let coarse = coarse_stage(plan, prune);
    let (coarse_rows, units, spec_file) = merge::collect(&coarse, dir).map_err(rerun)?;
    let refine = refine_stage(plan, prune, &coarse_rows)?;
    let computed = if refine.points.is_empty() {
        coarse_rows
    } else {
        let (refine_rows, _, _) = merge::collect(&refine, dir).map_err(rerun)?;
        arrow::compute::concat_batches(&coarse_rows.schema(), &[coarse_rows, refine_rows])
            .map_err(|e| anyhow!("the two stages' rows differ in layout: {e}"))?
    };
    let mut plan = plan.clone();
    if let Some(file) = spec_file {
        plan.source.file = file;
    }
    let all = every_cell(&plan, &computed)?;
    merge::write_outputs(&plan, &all, units, dir)
}

/// One row per grid point in plan order: the computed rows as they are, and for the others
/// the identity and parameter columns, the class of the nearest computed cell, and nulls
/// (NaN for floats) elsewhere; plus `class_source`.
fn every_cell(plan: &Plan, computed: &RecordBatch) -> Result<RecordBatch, MergeError> {
    let keys = table::column::<UInt64Array>(computed, "key_u64")?;
    let row_of: HashMap<u64, u32> = (0..computed.num_rows()).map(|r| (keys.value(r), r as u32)).collect();
    let rows: Vec<Option<u32>> = plan.points.iter().map(|p| row_of.get(&p.key).copied()).collect();
    let classes = table::column::<StringArray>(computed, "pdf_class")?;
    let class: Vec<Option<&str>> = rows.iter().map(|r| r.map(|r| classes.value(r as usize))).collect();
    let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
    let source = Prune::fill(&coords, &class);
    let filled: Vec<&str> = (0..rows.len())
        .map(|k| class[k].or_else(|| source[k].and_then(|j| class[j])).unwrap_or("undetermined"))
        .collect();

    let points: Vec<&crate::spec::PlannedPoint> = plan.points.iter().collect();
    let identity = crate::io::rows::identity_table(plan, &points).finish()?;
    let take = UInt32Array::from(rows.clone());
    let mut fields = Vec::new();
    let mut arrays: Vec<ArrayRef> = Vec::new();
    for field in computed.schema().fields() {
        let name = field.name();
        let array: ArrayRef = if let Some(column) = identity.column_by_name(name) {
            column.clone()
        } else if name == "pdf_class" {
            Arc::new(StringArray::from(filled.clone()))
        } else {
            let column = computed.column_by_name(name).context("column vanished")?;
            let taken = arrow::compute::take(column.as_ref(), &take, None).map_err(anyhow::Error::from)?;
            match taken.data_type() {
                // Filled cells have no Monte Carlo numbers: NaN, so that float readers and
                // the maps see "no value" without null handling.
                DataType::Float64 => {
                    let f = taken.as_any().downcast_ref::<Float64Array>().context("f64")?;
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
    let mut extra = Table::default();
    extra.text("class_source", rows.iter().map(|r| if r.is_some() { FROM_MONTE_CARLO } else { FILLED }));
    let extra = extra.finish()?;
    fields.push(extra.schema().field(0).clone());
    arrays.push(extra.column(0).clone());
    Ok(RecordBatch::try_new(Arc::new(Schema::new(fields)), arrays).map_err(anyhow::Error::from)?)
}
