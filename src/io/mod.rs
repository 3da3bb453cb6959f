//! Files: atomic writes, Parquet tables with ipva's metadata, checksums and streamed reads (no knowledge of what the rows mean: that is [`crate::results`]).
//!
//! - [`atomic`] writes every file under a temporary name in the target directory and renames
//!   it into place, so no partial file ever carries a final name;
//! - [`table`] writes and reads Parquet (ZSTD, key-value metadata) with the Apache `arrow` and
//!   `parquet` crates;
//! - [`checksum`] makes sure a checkpoint or shard read back holds the values
//!   that were written, for the points its name and metadata claim;
//! - [`stream`] writes and reads Parquet a row group at a time, so that a merge's memory does
//!   not grow with the rows, and reads a file's footer alone where that suffices;

pub mod atomic;
pub mod checksum;
pub mod error;
pub mod number;
pub mod stream;
pub mod table;

pub use error::FileError;
pub use table::{Meta, Table};

/// The git commit the engine was built from (`unknown` outside a git checkout).
pub fn git_commit() -> &'static str {
    option_env!("IPVA_GIT_COMMIT").unwrap_or("unknown")
}

/// The engine version recorded in every row.
pub const ENGINE_VERSION: &str = env!("CARGO_PKG_VERSION");

/// An error of a lower layer (reading or writing a file or a table), kept with its causes.
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// An error and every cause under it, as `what: why: root cause` (a boxed error's own
/// `Display` shows only its top line, and the root cause carries the hint).
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let next = c.to_string();
        if !text.contains(&next) {
            text = format!("{text}: {next}");
        }
        cause = c.source();
    }
    text
}
