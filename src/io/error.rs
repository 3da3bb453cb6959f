//! The one error type of [`crate::io`]: what was being done to which file, and why it failed.

use std::path::{Path, PathBuf};

use super::Cause;

/// A failed read or write of a file or a table, with the path and the lower layer's cause.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileError {
    /// An operation on a named file failed (`action` is a gerund: "reading", "writing", …).
    #[error("{action} {}", path.display())]
    File {
        action: &'static str,
        path: PathBuf,
        #[source]
        cause: Cause,
    },
    /// A write ran into a limit of the machine (disk full, quota, `ulimit -f`), not of ipva.
    #[error("{why} while writing {}", path.display())]
    Limit {
        why: &'static str,
        path: PathBuf,
        #[source]
        cause: Box<FileError>,
    },
    /// A Parquet file without one of ipva's metadata entries.
    #[error("{}: not an ipva file (metadata `{key}` missing)", path.display())]
    NotIpva { path: PathBuf, key: String },
    /// A column of a batch that is missing or of another type.
    #[error("column `{name}` {problem}")]
    Column { name: String, problem: String },
    /// Arrow refused a batch (columns of unequal length, a schema that does not match).
    #[error(transparent)]
    Arrow(#[from] crate::arrow::datatypes::ArrowError),
    /// The Parquet writer or reader failed outside any one named file.
    #[error(transparent)]
    Parquet(#[from] parquet::errors::ParquetError),
}

/// Results of [`crate::io`].
pub type Result<T, E = FileError> = std::result::Result<T, E>;

impl FileError {
    /// `cause` met while `action` the file at `path`.
    pub fn at(action: &'static str, path: &Path, cause: impl Into<Cause>) -> FileError {
        FileError::File { action, path: path.to_path_buf(), cause: cause.into() }
    }

    /// A column problem.
    pub fn column(name: &str, problem: impl Into<String>) -> FileError {
        FileError::Column { name: name.to_string(), problem: problem.into() }
    }

    /// The errors under this one, from the top (without this one's own line).
    pub fn causes(&self) -> Vec<String> {
        std::iter::successors(std::error::Error::source(self), |e| e.source()).map(|c| c.to_string()).collect()
    }

    /// The deepest cause: the one that says what went wrong at the bottom.
    pub fn root_cause(&self) -> &(dyn std::error::Error + 'static) {
        let mut e: &(dyn std::error::Error + 'static) = self;
        while let Some(next) = e.source() {
            e = next;
        }
        e
    }

    /// The operating system's error code somewhere under this error, if any.
    pub fn os_code(&self) -> Option<i32> {
        std::iter::successors(Some(self as &(dyn std::error::Error + 'static)), |e| e.source())
            .find_map(|c| c.downcast_ref::<std::io::Error>().and_then(std::io::Error::raw_os_error))
    }
}

/// A closure for `map_err`: the cause, met while `action` `path`.
pub fn at<'a, E: Into<Cause>>(action: &'static str, path: &'a Path) -> impl FnOnce(E) -> FileError + use<'a, E> {
    move |e| FileError::at(action, path, e)
}
