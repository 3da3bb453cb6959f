//! Parquet a row group at a time: [`StreamWriter`] writes batches as they come (atomically,
//! with the [`Streaming`] checksum of their values), [`batches`] reads chosen columns back
//! without loading the file, and [`footer`] reads only a file's row count and metadata.
//!
//! [`Streaming`]: super::checksum::Streaming

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::arrow::datatypes::{DataType, Schema, SchemaRef};
use crate::arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::file::metadata::KeyValue;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::schema::types::ColumnPath;

use super::checksum::{self, Streaming};
use super::error::{FileError, Result, at};
use super::table::Meta;

/// Rows per row group of a streamed file. The writer holds every row group's column metadata
/// (about 100 KB a row group of ~150 columns) until the footer, and the row group being written
/// (about 1.5 KB a row of the widest rows, a 180-bin histogram and the spectra): 8,192 rows
/// keeps both to about 12 MB at 10^6 rows (2,048-row groups held 49 MB of metadata there;
/// slurm/README.md, "How it scales").
pub const ROW_GROUP_ROWS: usize = 8192;

/// Rows per batch read back from a Parquet file, a few MB of the widest rows.
pub const BATCH_ROWS: usize = 2048;

/// A Parquet file written batch by batch under a temporary name, renamed into place by
/// [`StreamWriter::finish`]; dropped unfinished, it leaves nothing behind.
pub struct StreamWriter {
    path: PathBuf,
    tmp: PathBuf,
    schema: SchemaRef,
    writer: Option<ArrowWriter<File>>,
    checksum: Streaming,
    /// The metadata the file was created with (without its checksum).
    meta: Meta,
    /// Small batches held back and written as one: a merge of one-row shards would otherwise
    /// pay the writer's per-call cost (about 150 column writers) for every row.
    pending: Vec<RecordBatch>,
}

/// Rows [`StreamWriter`] collects before it hands them to the Parquet writer.
const PENDING_ROWS: usize = 256;

impl StreamWriter {
    /// Start `path` with the columns of `schema` and ipva's metadata `meta` (the checksum is
    /// added when it finishes).
    pub fn create(path: &Path, schema: &Schema, meta: &Meta) -> Result<StreamWriter> {
        // Metadata copied from another file may carry that file's checksum: this file's own is
        // added by `finish`, and a second entry under the key would shadow it.
        let mut meta = meta.clone();
        meta.remove(checksum::KEY);
        let meta = &meta;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(at("creating", dir))?;
        }
        let tmp = super::atomic::temp_path(path);
        // Plain ZSTD pages, no dictionary pages, but for the columns of few distinct values that
        // are dictionaries in Arrow too (a class): a column's dictionary encoder holds a hash
        // table from the start and the row group's distinct values (nearly all of them for the
        // floats), 10 MB of a 10^5-row merge's 35 MB peak heap at 2,048-row groups and more with
        // larger ones; plain pages came out smaller (66 MB of points against 77 MB there).
        let mut props = super::table::properties(meta, super::table::Audience::User)?
            .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
            .set_dictionary_enabled(false);
        for field in schema.fields().iter().filter(|f| matches!(f.data_type(), DataType::Dictionary(..))) {
            props = props.set_column_dictionary_enabled(ColumnPath::from(field.name().as_str()), true);
        }
        let props = props.build();
        let schema = super::table::schema_with(schema.fields(), meta);
        let file = File::create(&tmp).map_err(at("creating", &tmp))?;
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(props)).map_err(at("writing", path))?;
        Ok(StreamWriter {
            path: path.to_path_buf(),
            tmp,
            schema,
            writer: Some(writer),
            checksum: Streaming::default(),
            meta: meta.clone(),
            pending: Vec::new(),
        })
    }

    /// Append rows (their columns must be those the file was created with).
    pub fn write(&mut self, batch: &RecordBatch) -> Result<()> {
        self.pending.push(batch.clone().with_schema(self.schema.clone())?);
        let held: usize = self.pending.iter().map(RecordBatch::num_rows).sum();
        if held >= PENDING_ROWS { self.flush() } else { Ok(()) }
    }

    /// Write the batches held back, as one.
    fn flush(&mut self) -> Result<()> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let batch = crate::arrow::compute::concat_batches(&self.schema, &self.pending)?;
        self.pending.clear();
        self.checksum.add(&batch);
        let writer =
            self.writer.as_mut().ok_or_else(|| FileError::at("writing", &self.path, "the file is finished"))?;
        writer.write(&batch).map_err(at("writing", &self.path))
    }

    /// Add the checksum, close, flush to disk and rename into place; or, where the file there
    /// already holds these values and metadata but for the build
    /// ([`super::table::unchanged`]), leave it and drop the new one.
    pub fn finish(mut self) -> Result<()> {
        self.flush()?;
        let mut writer =
            self.writer.take().ok_or_else(|| FileError::at("finishing", &self.path, "the file is finished"))?;
        let sum = self.checksum.finish();
        let mut meta = self.meta.clone();
        meta.insert(checksum::KEY.to_string(), sum.clone());
        if super::table::unchanged(&self.path, &self.schema, &meta) {
            drop(writer);
            return Ok(());
        }
        writer.append_key_value_metadata(KeyValue::new(checksum::KEY.to_string(), sum));
        let inner = || -> std::result::Result<(), super::Cause> {
            let mut file = writer.into_inner()?;
            file.flush()?;
            file.sync_all()?;
            std::fs::rename(&self.tmp, &self.path)?;
            Ok(())
        };
        inner().map_err(at("writing", &self.path))
    }
}

impl Drop for StreamWriter {
    fn drop(&mut self) {
        if self.tmp.exists() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The row count and ipva metadata of a Parquet file, from its footer alone.
pub fn footer(path: &Path) -> Result<(u64, Meta)> {
    let inner = || -> std::result::Result<(u64, Meta), super::Cause> {
        let reader = SerializedFileReader::new(File::open(path)?)?;
        let file = reader.metadata().file_metadata();
        let meta = super::table::ipva_meta(file.key_value_metadata());
        Ok((file.num_rows().max(0) as u64, meta))
    };
    inner().map_err(at("reading the footer of", path))
}

/// The columns `names` of a Parquet file (those it has, in file order), [`BATCH_ROWS`] rows
/// at a time, without its metadata in the schema.
pub fn batches(path: &Path, names: &[&str]) -> Result<impl Iterator<Item = Result<RecordBatch>> + use<>> {
    batches_where(path, names, None)
}

/// A range of values of an unsigned column, by which [`batches_where`] skips row groups.
pub struct Within<'a> {
    pub column: &'a str,
    pub values: std::ops::Range<u64>,
}

/// [`batches`] of the row groups that may hold a row whose `within.column` is in
/// `within.values`, by the row groups' statistics (the points' rows are in plan order, so a
/// slab of the grid's first axis is a few row groups). A row group without statistics is read:
/// the caller still picks the rows it wants, and the skipping only saves reading.
pub fn batches_where(
    path: &Path,
    names: &[&str],
    within: Option<Within<'_>>,
) -> Result<impl Iterator<Item = Result<RecordBatch>> + use<>> {
    let file = File::open(path).map_err(at("reading", path))?;
    let mut builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(at("reading", path))?;
    if let Some(within) = within {
        let groups = overlapping_row_groups(builder.metadata(), &within);
        builder = builder.with_row_groups(groups);
    }
    let roots = super::table::positions(builder.schema(), names);
    let mask = ProjectionMask::roots(builder.parquet_schema(), roots);
    let reader = builder.with_projection(mask).with_batch_size(BATCH_ROWS).build()?;
    let path = path.to_path_buf();
    Ok(reader.map(move |b| {
        let b = b.map_err(at("reading", &path))?;
        let plain = Arc::new(Schema::new(b.schema().fields().clone()));
        Ok(b.with_schema(plain)?)
    }))
}

/// The row groups whose statistics of `within.column` overlap `within.values` (or say nothing).
fn overlapping_row_groups(meta: &parquet::file::metadata::ParquetMetaData, within: &Within<'_>) -> Vec<usize> {
    use parquet::file::statistics::Statistics;
    let column = meta.file_metadata().schema_descr().columns().iter().position(|c| c.path().string() == within.column);
    (0..meta.num_row_groups())
        .filter(|&g| {
            let stats = column.and_then(|c| meta.row_group(g).column(c).statistics());
            // An unsigned column is stored as INT64; the statistics order it as unsigned.
            let Some(Statistics::Int64(s)) = stats else { return true };
            let (Some(&min), Some(&max)) = (s.min_opt(), s.max_opt()) else { return true };
            (min as u64) < within.values.end && (max as u64) >= within.values.start
        })
        .collect()
}

/// The Arrow schema of a Parquet file, without its metadata.
pub fn schema(path: &Path) -> Result<SchemaRef> {
    let file = File::open(path).map_err(at("reading", path))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(at("reading", path))?;
    Ok(Arc::new(Schema::new(builder.schema().fields().clone())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::Table;

    #[test]
    fn streamed_files_read_back_whole_and_by_columns() {
        let dir = std::env::temp_dir().join(format!("ipva-stream-{}", std::process::id()));
        let path = dir.join("t.parquet");
        let part = |from: u64, n: u64| {
            let mut t = Table::default();
            t.u64("i", "", from..from + n);
            t.f64("x", "m", (from..from + n).map(|i| i as f64 / 3.0));
            t.finish().unwrap()
        };
        let mut meta = Meta::new();
        meta.insert("ipva.content".into(), "test".into());
        let mut w = StreamWriter::create(&path, &part(0, 1).schema(), &meta).unwrap();
        for k in 0..3 {
            w.write(&part(k * 3000, 3000)).unwrap();
        }
        w.finish().unwrap();
        let (batch, meta) = crate::io::table::read_verified(&path).unwrap();
        assert_eq!(batch.num_rows(), 9000);
        assert_eq!(
            crate::io::table::column::<crate::arrow::array::UInt64Array>(&batch, "i").unwrap().value(8999),
            8999
        );
        let (rows, footer_meta) = footer(&path).unwrap();
        assert_eq!((rows, footer_meta), (9000, meta));
        let xs: Vec<RecordBatch> = batches(&path, &["x"]).unwrap().collect::<Result<_>>().unwrap();
        assert!(xs.iter().all(|b| b.num_columns() == 1 && b.num_rows() <= BATCH_ROWS));
        assert_eq!(xs.iter().map(RecordBatch::num_rows).sum::<usize>(), 9000);
        // Dropped unfinished: no file, no temporary.
        let other = dir.join("u.parquet");
        drop(StreamWriter::create(&other, &part(0, 1).schema(), &Meta::new()).unwrap());
        assert!(!other.exists());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
