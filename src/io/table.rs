//! Parquet tables with ipva's key-value metadata, and a small column builder.
//!
//! Every file ipva writes carries, in its key-value metadata: `ipva.content` (what the file
//! is), `ipva.sweep`, `ipva.spec` (the spec text), `ipva.spec_hash`, `ipva.git_commit`,
//! `ipva.engine_version`, `ipva.units` (a JSON object column → unit) and, where it applies,
//! `ipva.shard` (`I/N`), `ipva.axes` (JSON list of axis columns) and `ipva.histogram` (JSON:
//! the φ histogram's bin edges). Units are also in each field's own metadata under `unit`.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

use crate::arrow::array::{
    Array, ArrayRef, AsArray, BooleanArray, DictionaryArray, Float64Array, Int8Array, ListArray, StringArray,
    UInt32Array, UInt64Array,
};
use crate::arrow::buffer::OffsetBuffer;
use crate::arrow::datatypes::{DataType, Field, Int8Type, Schema};
use crate::arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties, WriterPropertiesBuilder};

use super::atomic::Durability;
use super::error::{FileError, Result, at};

/// Key-value metadata of a file, sorted by key.
pub type Meta = BTreeMap<String, String>;

/// Columns under construction: fields, arrays and units, in order.
#[derive(Default)]
pub struct Table {
    fields: Vec<Field>,
    arrays: Vec<ArrayRef>,
    units: Vec<(String, String)>,
}

impl Table {
    /// Add a ready-made array as a column.
    pub fn push(&mut self, name: &str, unit: &str, array: ArrayRef, nullable: bool) {
        let mut field = Field::new(name, array.data_type().clone(), nullable);
        if !unit.is_empty() {
            field = field.with_metadata(HashMap::from([("unit".to_string(), unit.to_string())]));
            self.units.push((name.to_string(), unit.to_string()));
        }
        self.fields.push(field);
        self.arrays.push(array);
    }

    pub fn f64(&mut self, name: &str, unit: &str, values: impl IntoIterator<Item = f64>) {
        let a = Float64Array::from_iter_values(values);
        self.push(name, unit, Arc::new(a), false);
    }

    pub fn opt_f64(&mut self, name: &str, unit: &str, values: impl IntoIterator<Item = Option<f64>>) {
        let a: Float64Array = values.into_iter().collect();
        self.push(name, unit, Arc::new(a), true);
    }

    pub fn u64(&mut self, name: &str, unit: &str, values: impl IntoIterator<Item = u64>) {
        let a = UInt64Array::from_iter_values(values);
        self.push(name, unit, Arc::new(a), false);
    }

    pub fn i8(&mut self, name: &str, values: impl IntoIterator<Item = i8>) {
        let a = Int8Array::from_iter_values(values);
        self.push(name, "", Arc::new(a), false);
    }

    pub fn bool(&mut self, name: &str, values: impl IntoIterator<Item = bool>) {
        let a: BooleanArray = values.into_iter().map(Some).collect();
        self.push(name, "", Arc::new(a), false);
    }

    pub fn text<S: AsRef<str>>(&mut self, name: &str, values: impl IntoIterator<Item = S>) {
        let a = StringArray::from_iter_values(values);
        self.push(name, "", Arc::new(a), false);
    }

    pub fn opt_text<S: AsRef<str>>(&mut self, name: &str, values: impl IntoIterator<Item = Option<S>>) {
        let a: StringArray = values.into_iter().collect();
        self.push(name, "", Arc::new(a), true);
    }

    /// A text column of few distinct values (a class), dictionary-encoded: pandas reads it
    /// as a categorical, polars as `Categorical`, DuckDB as text.
    pub fn dictionary<'a>(&mut self, name: &str, values: impl IntoIterator<Item = &'a str>) {
        let a: DictionaryArray<Int8Type> = values.into_iter().collect();
        self.push(name, "", Arc::new(a), false);
    }

    /// A list column of text, one list per row (possibly empty).
    pub fn text_lists<S: AsRef<str>>(&mut self, name: &str, rows: &[&[S]]) {
        let values = StringArray::from_iter_values(rows.iter().flat_map(|r| r.iter().map(|s| s.as_ref())));
        let offsets = OffsetBuffer::from_lengths(rows.iter().map(|r| r.len()));
        let item = Arc::new(Field::new("item", DataType::Utf8, false));
        let a = ListArray::new(item, offsets, Arc::new(values), None);
        self.push(name, "", Arc::new(a), false);
    }

    /// A list column of unsigned counts, one list per row.
    pub fn u64_lists(&mut self, name: &str, unit: &str, rows: &[&[u64]]) {
        let values = UInt64Array::from_iter_values(rows.iter().flat_map(|r| r.iter().copied()));
        let offsets = OffsetBuffer::from_lengths(rows.iter().map(|r| r.len()));
        let item = Arc::new(Field::new("item", DataType::UInt64, false));
        let a = ListArray::new(item, offsets, Arc::new(values), None);
        self.push(name, unit, Arc::new(a), false);
    }

    /// A list column of floats, one list per row (the spectra of a point).
    pub fn f64_lists(&mut self, name: &str, unit: &str, rows: &[&[f64]]) {
        let values = Float64Array::from_iter_values(rows.iter().flat_map(|r| r.iter().copied()));
        let offsets = OffsetBuffer::from_lengths(rows.iter().map(|r| r.len()));
        let item = Arc::new(Field::new("item", DataType::Float64, false));
        let a = ListArray::new(item, offsets, Arc::new(values), None);
        self.push(name, unit, Arc::new(a), false);
    }

    /// Copy a column of another batch unchanged.
    pub fn copy(&mut self, batch: &RecordBatch, name: &str) -> Result<()> {
        let (i, field) = batch
            .schema()
            .column_with_name(name)
            .map(|(i, f)| (i, f.clone()))
            .ok_or_else(|| FileError::column(name, "missing"))?;
        let unit = field.metadata().get("unit").cloned().unwrap_or_default();
        self.push(name, &unit, batch.column(i).clone(), field.is_nullable());
        Ok(())
    }

    /// The units as a JSON object, for `ipva.units`.
    pub fn units_json(&self) -> String {
        let map: serde_json::Map<String, serde_json::Value> =
            self.units.iter().map(|(k, v)| (k.clone(), serde_json::Value::String(v.clone()))).collect();
        serde_json::Value::Object(map).to_string()
    }

    pub fn finish(self) -> Result<RecordBatch> {
        let schema = Arc::new(Schema::new(self.fields));
        Ok(RecordBatch::try_new(schema, self.arrays)?)
    }
}

/// Write one batch as a ZSTD-compressed Parquet file, atomically, with metadata and the
/// checksum of its values ([`super::checksum`]): the files a user reads.
///
/// A file already there with the same columns, the same values (its checksum) and the same
/// metadata but for [`PROVENANCE_KEY`] is left as it is: a rerun that reproduces a committed
/// result leaves the checkout clean, and the file keeps naming the first build that wrote these
/// exact values.
pub fn write(path: &Path, batch: &RecordBatch, meta: &Meta) -> Result<()> {
    let mut full = meta.clone();
    full.insert(super::checksum::KEY.into(), super::checksum::of(batch));
    if unchanged(path, &batch.schema(), &full) {
        return Ok(());
    }
    write_with(path, batch, meta, Audience::User, Durability::Disk)
}

/// The metadata entry that names the build rather than the result.
pub const PROVENANCE_KEY: &str = "ipva.git_commit";

/// Whether the Parquet file at `path` holds exactly the columns of `schema` and the metadata
/// `meta` (checksum included, so every value), but for [`PROVENANCE_KEY`].
pub fn unchanged(path: &Path, schema: &Schema, meta: &Meta) -> bool {
    if !path.exists() || !meta.contains_key(super::checksum::KEY) {
        return false;
    }
    let Ok((_, mut stored)) = super::stream::footer(path) else { return false };
    let Ok(stored_schema) = super::stream::schema(path) else { return false };
    let mut wanted = meta.clone();
    stored.remove(PROVENANCE_KEY);
    wanted.remove(PROVENANCE_KEY);
    stored == wanted && stored_schema.fields() == schema.fields()
}

/// [`write`] for the files only ipva reads back (shard files, each read once by the merge):
/// uncompressed, without statistics or page indexes ([`Audience::Ipva`]).
pub fn write_uncompressed(path: &Path, batch: &RecordBatch, meta: &Meta) -> Result<()> {
    write_with(path, batch, meta, Audience::Ipva, Durability::Disk)
}

/// [`write_uncompressed`] for a point's checkpoint: renamed into place without waiting for
/// the disk ([`Durability::Cache`]). A killed run keeps it; a crash of the machine may damage
/// it, and the checks on reading it ([`crate::results::verify`]) then recompute its point.
pub fn write_checkpoint(path: &Path, batch: &RecordBatch, meta: &Meta) -> Result<()> {
    write_with(path, batch, meta, Audience::Ipva, Durability::Cache)
}

/// Who reads a file, which decides how its columns are encoded (never its values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Audience {
    /// A user, with any Parquet reader: ZSTD, statistics and page indexes.
    User,
    /// Only ipva, which reads every value of it once. Uncompressed: a ZSTD column chunk costs a
    /// decoder context to read, which for small shards of wide rows was most of the merge's
    /// time per shard (docs/kernel.md). No statistics or page indexes, which speed queries
    /// ipva does not make and were a large part of writing a one-row checkpoint
    /// (slurm/README.md, "How it scales"). Dictionary pages stay: a plain-encoded page whose
    /// encoding field a flipped bit turns into a dictionary one makes the parquet crate panic
    /// on reading it (`Decoder for dict should have been set`) instead of reporting damage.
    Ipva,
}

/// The writer properties of a file for `audience`, with ipva's metadata `meta`.
pub(super) fn properties(meta: &Meta, audience: Audience) -> Result<WriterPropertiesBuilder> {
    let kv = meta.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect();
    let props = WriterProperties::builder().set_key_value_metadata(Some(kv));
    Ok(match audience {
        Audience::User => props.set_compression(Compression::ZSTD(ZstdLevel::try_new(3)?)),
        Audience::Ipva => props
            .set_compression(Compression::UNCOMPRESSED)
            .set_statistics_enabled(EnabledStatistics::None)
            .set_offset_index_disabled(true),
    })
}

/// A schema of `fields` with ipva's metadata `meta` also in the Arrow schema, where pyarrow's
/// `schema.metadata` looks for it.
pub(super) fn schema_with(fields: &crate::arrow::datatypes::Fields, meta: &Meta) -> Arc<Schema> {
    let meta = meta.iter().map(|(k, v)| (k.clone(), v.clone())).collect::<HashMap<_, _>>();
    Arc::new(Schema::new_with_metadata(fields.clone(), meta))
}

fn write_with(path: &Path, batch: &RecordBatch, meta: &Meta, audience: Audience, durability: Durability) -> Result<()> {
    let mut meta = meta.clone();
    meta.insert(super::checksum::KEY.into(), super::checksum::of(batch));
    let meta = &meta;
    let props = properties(meta, audience)?.build();
    let schema = schema_with(batch.schema().fields(), meta);
    let batch = batch.clone().with_schema(schema.clone())?;
    super::atomic::write_durable(path, durability, |file| {
        let mut writer = ArrowWriter::try_new(file, schema, Some(props))?;
        writer.write(&batch)?;
        writer.close()?;
        Ok(())
    })
}

/// The `ipva.*` entries of a file's key-value metadata.
pub fn ipva_meta(kv: Option<&Vec<KeyValue>>) -> Meta {
    kv.map(|kv| {
        kv.iter()
            .filter(|e| e.key.starts_with("ipva."))
            .map(|e| (e.key.clone(), e.value.clone().unwrap_or_default()))
            .collect()
    })
    .unwrap_or_default()
}

/// The positions of the fields of `schema` named in `names`, in schema order.
pub fn positions(schema: &Schema, names: &[&str]) -> Vec<usize> {
    schema.fields().iter().enumerate().filter(|(_, f)| names.contains(&f.name().as_str())).map(|(i, _)| i).collect()
}

/// A file's bytes, read in one call. A Parquet reader on a `File` clones the descriptor, seeks
/// and reads once per column chunk (about 150 of them in a wide row), which made those system
/// calls the larger part of merging thousands of small shard files.
pub fn whole_file(path: &Path) -> std::io::Result<bytes::Bytes> {
    std::fs::read(path).map(bytes::Bytes::from)
}

/// Read a whole Parquet file: its rows as one batch and its key-value metadata.
pub fn read(path: &Path) -> Result<(RecordBatch, Meta)> {
    let inner = || -> std::result::Result<(RecordBatch, Meta), super::Cause> {
        let builder = ParquetRecordBatchReaderBuilder::try_new(whole_file(path)?)?;
        let meta = ipva_meta(builder.metadata().file_metadata().key_value_metadata());
        // The reader copies the file's key-value metadata into the schema; keep it only in
        // `Meta` so that schemas of files from different shards compare equal.
        let schema = Arc::new(Schema::new(builder.schema().fields().clone()));
        let batches = builder.build()?.collect::<Result<Vec<_>, _>>()?;
        Ok((crate::arrow::compute::concat_batches(&schema, &batches)?, meta))
    };
    inner().map_err(at("reading", path))
}

/// Read a whole Parquet file and check its values against the checksum it carries: a file
/// that cannot be read, has no checksum or does not match it is [`Damage`]d.
///
/// [`Damage`]: super::checksum::Damage
pub fn read_verified(path: &Path) -> std::result::Result<(RecordBatch, Meta), super::checksum::Damage> {
    use super::checksum::{Damage, verify};
    let (batch, meta) = read(path).map_err(|e| {
        // The causes without the "reading PATH" line: the caller names the file.
        let causes = e.causes();
        Damage::Unreadable(if causes.is_empty() { e.to_string() } else { causes.join(": ") })
    })?;
    verify(&batch, &meta)?;
    Ok((batch, meta))
}

/// A metadata value that must be present.
pub fn require<'a>(meta: &'a Meta, key: &str, path: &Path) -> Result<&'a str> {
    match meta.get(key) {
        Some(v) => Ok(v),
        None => Err(FileError::NotIpva { path: path.to_path_buf(), key: key.to_string() }),
    }
}

/// A text column by name, stored plain or dictionary-encoded (`pdf_class` is a dictionary;
/// files of engines before 0.2 hold it plain); a null reads as "".
pub fn strings(batch: &RecordBatch, name: &str) -> Result<Vec<String>> {
    let c = batch.column_by_name(name).ok_or_else(|| FileError::column(name, "missing"))?;
    let plain = match c.data_type() {
        DataType::Utf8 => c.clone(),
        // A column without rows may have an empty dictionary, which has no keys to normalize.
        DataType::Dictionary(_, value) if **value == DataType::Utf8 && c.is_empty() => return Ok(Vec::new()),
        DataType::Dictionary(_, value) if **value == DataType::Utf8 => {
            let dict = c.as_any_dictionary();
            let keys = UInt32Array::from_iter_values(dict.normalized_keys().into_iter().map(|k| k as u32));
            crate::arrow::compute::take(dict.values().as_ref(), &keys, None)?
        }
        other => return Err(FileError::column(name, format!("is {other}, not text"))),
    };
    let a = plain.as_any().downcast_ref::<StringArray>().ok_or_else(|| FileError::column(name, "is not text"))?;
    Ok((0..a.len()).map(|i| if c.is_null(i) { String::new() } else { a.value(i).to_string() }).collect())
}

/// A column by name, downcast to its array type.
pub fn column<'a, T: Array + 'static>(batch: &'a RecordBatch, name: &str) -> Result<&'a T> {
    batch
        .column_by_name(name)
        .ok_or_else(|| FileError::column(name, "missing"))?
        .as_any()
        .downcast_ref::<T>()
        .ok_or_else(|| FileError::column(name, "has an unexpected type"))
}
