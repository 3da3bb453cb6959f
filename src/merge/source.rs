//! The merged points as the maps, surfaces and spectra read them: chosen columns, a row group
//! at a time, in plan order — from `points.parquet` (a plain merge, which never holds all rows)
//! or from a table in memory (a pruned sweep's joined stages).

use std::path::PathBuf;
use std::sync::Arc;

use crate::arrow::datatypes::{Schema, SchemaRef};
use crate::arrow::record_batch::RecordBatch;
use crate::io::error::Result;
use crate::io::stream::{self, BATCH_ROWS};

/// Where the merged points are.
pub enum Points<'a> {
    File(PathBuf),
    Memory(&'a RecordBatch),
}

/// Batches of some columns of the points, first row first.
pub type Batches<'a> = Box<dyn Iterator<Item = Result<RecordBatch>> + 'a>;

impl Points<'_> {
    /// The columns of the points (with their units in the field metadata).
    pub fn schema(&self) -> Result<SchemaRef> {
        match self {
            Points::File(path) => stream::schema(path),
            Points::Memory(batch) => Ok(Arc::new(Schema::new(batch.schema().fields().clone()))),
        }
    }

    /// The columns `names` that the points have, in table order, [`BATCH_ROWS`] rows at a time.
    pub fn batches(&self, names: &[&str]) -> Result<Batches<'_>> {
        self.batches_where(names, None)
    }

    /// [`Points::batches`], from a file only the row groups that may hold rows `within`
    /// ([`stream::batches_where`]): a superset of those rows, which the caller picks.
    pub fn batches_where(&self, names: &[&str], within: Option<stream::Within<'_>>) -> Result<Batches<'_>> {
        match self {
            Points::File(path) => Ok(Box::new(stream::batches_where(path, names, within)?)),
            Points::Memory(batch) => {
                let keep = crate::io::table::positions(&batch.schema(), names);
                let projected = batch.project(&keep)?;
                let projected =
                    projected.clone().with_schema(Arc::new(Schema::new(projected.schema().fields().clone())))?;
                let n = projected.num_rows();
                Ok(Box::new(
                    (0..n).step_by(BATCH_ROWS).map(move |start| Ok(projected.slice(start, BATCH_ROWS.min(n - start)))),
                ))
            }
        }
    }
}
