//! A checksum of a table's values, stored in the file's metadata (`ipva.checksum`) by
//! [`super::table::write`] and checked by [`super::table::read_verified`], so that a file
//! damaged on disk (a flipped bit that still decodes, a truncated copy) is never read as a
//! result.
//!
//! The checksum covers the column names, the row count and every value as decoded (floats by
//! their bits, nulls marked), not the encoded bytes: it is the same whatever compression or
//! page layout wrote the file, and it changes with any value.

use crate::arrow::array::{
    Array, AsArray, BooleanArray, Float64Array, Int8Array, Int64Array, ListArray, StringArray, UInt64Array,
};
use crate::arrow::datatypes::DataType;
use crate::arrow::record_batch::RecordBatch;

use crate::hash::Fnv;

/// The metadata key of the checksum.
pub const KEY: &str = "ipva.checksum";

/// The checksum of a table's values, as stored: `fnv1a64-values:<16 hex digits>`.
pub fn of(batch: &RecordBatch) -> String {
    let mut h = Fnv::new();
    h.write(&(batch.num_rows() as u64).to_le_bytes());
    for (field, column) in batch.schema().fields().iter().zip(batch.columns()) {
        h.write(field.name().as_bytes());
        values(&mut h, column.as_ref());
    }
    format!("fnv1a64-values:{:016x}", h.finish())
}

/// The prefix of the checksum of a table written a row group at a time ([`Streaming`]).
pub const COLUMNS_PREFIX: &str = "fnv1a64-columns:";

/// The checksum of a table whose rows arrive in batches (a merge writes row group by row
/// group): one hash per column over its values in row order, then the row count and each
/// column's name and hash. Like [`of`], it covers every value as decoded and does not depend on
/// how the rows were cut into batches or pages; it is stored as `fnv1a64-columns:<hex>`.
#[derive(Debug, Clone, Default)]
pub struct Streaming {
    names: Vec<String>,
    columns: Vec<Fnv>,
    rows: u64,
}

impl Streaming {
    pub fn add(&mut self, batch: &RecordBatch) {
        if self.names.is_empty() {
            self.names = batch.schema().fields().iter().map(|f| f.name().clone()).collect();
            self.columns = vec![Fnv::new(); self.names.len()];
        }
        self.rows += batch.num_rows() as u64;
        for (h, column) in self.columns.iter_mut().zip(batch.columns()) {
            rows(h, column.as_ref());
        }
    }

    pub fn finish(&self) -> String {
        let mut h = Fnv::new();
        h.write(&self.rows.to_le_bytes());
        for (name, column) in self.names.iter().zip(&self.columns) {
            h.write(name.as_bytes());
            h.write(&column.finish().to_le_bytes());
        }
        format!("{COLUMNS_PREFIX}{:016x}", h.finish())
    }
}

/// [`Streaming`]'s checksum of a whole table.
pub fn of_columns(batch: &RecordBatch) -> String {
    let mut s = Streaming::default();
    s.add(batch);
    s.finish()
}

/// Hash every value of an array in row order, after its length; a null is marked, not skipped.
fn values(h: &mut Fnv, array: &dyn Array) {
    h.write(&(array.len() as u64).to_le_bytes());
    rows(h, array);
}

/// Hash every value of an array in row order (a list value with its length).
fn rows(h: &mut Fnv, array: &dyn Array) {
    let any = array.as_any();
    // A dictionary's keys, normalized once for all its rows (each call builds all of them);
    // none for an empty dictionary (no values to point at: every row is null).
    let keys = match array.data_type() {
        DataType::Dictionary(..) if !array.as_any_dictionary().values().is_empty() => {
            Some(array.as_any_dictionary().normalized_keys())
        }
        _ => None,
    };
    for i in 0..array.len() {
        if array.is_null(i) {
            h.write(b"null");
            continue;
        }
        let hashed = match array.data_type() {
            DataType::Float64 => {
                any.downcast_ref::<Float64Array>().map(|a| h.write(&a.value(i).to_bits().to_le_bytes()))
            }
            DataType::UInt64 => any.downcast_ref::<UInt64Array>().map(|a| h.write(&a.value(i).to_le_bytes())),
            DataType::Int64 => any.downcast_ref::<Int64Array>().map(|a| h.write(&a.value(i).to_le_bytes())),
            DataType::Int8 => any.downcast_ref::<Int8Array>().map(|a| h.write(&a.value(i).to_le_bytes())),
            DataType::Boolean => any.downcast_ref::<BooleanArray>().map(|a| h.write(&[u8::from(a.value(i))])),
            DataType::Utf8 => any.downcast_ref::<StringArray>().map(|a| h.write(a.value(i).as_bytes())),
            DataType::List(_) => any.downcast_ref::<ListArray>().map(|a| values(h, a.value(i).as_ref())),
            // A dictionary value as the value itself, so that it hashes as the plain column would.
            DataType::Dictionary(..) => keys.as_ref().map(|keys| {
                let values = array.as_any_dictionary().values();
                rows(h, values.slice(keys[i], 1).as_ref());
            }),
            _ => None,
        };
        if hashed.is_none() {
            // Types ipva does not write: their debug form, which shows every value.
            h.write(format!("{:?}", array.slice(i, 1)).as_bytes());
        }
    }
}

/// Why a file's values cannot be trusted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Damage {
    #[error("it cannot be read ({0})")]
    Unreadable(String),
    #[error("it has no checksum of its values (`{KEY}`)")]
    NoChecksum,
    #[error("its values do not match their checksum (stored {stored}, computed {computed})")]
    Mismatch { stored: String, computed: String },
}

/// Check a table read back against the checksum in its metadata.
pub fn verify(batch: &RecordBatch, meta: &super::Meta) -> Result<(), Damage> {
    let stored = meta.get(KEY).ok_or(Damage::NoChecksum)?;
    let computed = if stored.starts_with(COLUMNS_PREFIX) { of_columns(batch) } else { of(batch) };
    if *stored != computed {
        return Err(Damage::Mismatch { stored: stored.clone(), computed });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::Table;

    fn table(x: f64, list: &[u64]) -> RecordBatch {
        let mut t = Table::default();
        t.f64("x", "", [x]);
        t.opt_f64("y", "", [None]);
        t.text("s", ["a"]);
        t.u64_lists("h", "", &[list]);
        t.finish().unwrap()
    }

    #[test]
    fn any_changed_value_changes_the_checksum() {
        let base = of(&table(1.0, &[1, 2]));
        assert_eq!(of(&table(1.0, &[1, 2])), base);
        assert_ne!(of(&table(f64::from_bits(1.0f64.to_bits() ^ 1), &[1, 2])), base);
        assert_ne!(of(&table(1.0, &[1, 3])), base);
        assert_ne!(of(&table(1.0, &[1, 2, 0])), base);
    }

    /// A dictionary column hashes as the plain column of its values, whole or sliced.
    #[test]
    fn a_dictionary_column_hashes_as_its_values() {
        let words = ["b", "a", "b", "c", "a"];
        let (mut plain, mut dict) = (Table::default(), Table::default());
        plain.text("s", words);
        dict.dictionary("s", words);
        let (plain, dict) = (plain.finish().unwrap(), dict.finish().unwrap());
        assert!(matches!(dict.column(0).data_type(), DataType::Dictionary(..)));
        assert_eq!(of(&dict), of(&plain));
        assert_eq!(of(&dict.slice(1, 3)), of(&plain.slice(1, 3)));
        assert_ne!(of(&dict.slice(1, 3)), of(&plain.slice(0, 3)));
        // All null, with nothing in the dictionary: hashed as the nulls they are.
        let nulls: crate::arrow::array::DictionaryArray<crate::arrow::datatypes::Int8Type> =
            [None::<&str>, None].into_iter().collect();
        assert!(nulls.values().is_empty());
        let mut h = Fnv::new();
        rows(&mut h, &nulls);
        let mut two = Fnv::new();
        two.write(b"null");
        two.write(b"null");
        assert_eq!(h.finish(), two.finish());
    }

    #[test]
    fn the_streamed_checksum_does_not_depend_on_the_batches() {
        let whole =
            crate::arrow::compute::concat_batches(&table(1.0, &[1]).schema(), &[table(1.0, &[1]), table(2.0, &[2, 3])])
                .unwrap();
        let mut s = Streaming::default();
        s.add(&whole.slice(0, 1));
        s.add(&whole.slice(1, 1));
        assert_eq!(s.finish(), of_columns(&whole));
        assert!(of_columns(&whole).starts_with(COLUMNS_PREFIX));
        assert_ne!(of_columns(&whole), of_columns(&table(1.0, &[1])));
        let mut meta = crate::io::table::Meta::new();
        meta.insert(KEY.into(), of_columns(&whole));
        assert!(verify(&whole, &meta).is_ok());
    }
}
