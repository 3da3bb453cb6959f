//! The Arrow column types and the two kernels ipva uses (concatenation and take), under one
//! name: `crate::arrow::{array, record_batch, datatypes, buffer, compute}`, laid out as in the
//! `arrow` umbrella crate.
//!
//! Why not the umbrella itself: these are the component crates that `parquet` builds anyway,
//! while `arrow` adds the cast, ordering, arithmetic, string and row kernels (with `regex`),
//! which ipva never calls: about a quarter of the CPU time of a clean release build
//! (`cargo build --release --timings`).

/// Arrays, their builders and downcasts (`arrow_array`).
pub mod array {
    pub use arrow_array::cast::*;
    pub use arrow_array::*;
}

/// [`RecordBatch`](arrow_array::RecordBatch).
pub mod record_batch {
    pub use arrow_array::{RecordBatch, RecordBatchOptions, RecordBatchReader};
}

/// Schemas, fields, data types (`arrow_schema`) and the Rust types of array values.
pub mod datatypes {
    pub use arrow_array::types::*;
    pub use arrow_schema::*;
}

/// Buffers and offsets (`arrow_buffer`).
pub mod buffer {
    pub use arrow_buffer::*;
}

/// The selection kernels ipva calls (`arrow_select`).
pub mod compute {
    pub use arrow_select::concat::{concat, concat_batches};
    pub use arrow_select::take::take;
}
