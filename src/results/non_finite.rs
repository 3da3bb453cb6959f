//! Non-finite realizations counted over the rows of a shard or a points table (`[ensemble]
//! max_non_finite` excludes them from the statistics): the count a finished shard stores in its
//! footer and its `.done` marker, summed by `ipva status` and `ipva report`.

use crate::arrow::array::UInt64Array;
use crate::arrow::record_batch::RecordBatch;
use crate::io::table;

/// The metadata key of a shard's non-finite count ([`NonFinite::to_meta`]).
pub const NON_FINITE_KEY: &str = "ipva.non_finite";

/// Non-finite realizations counted over rows (for `ipva status`): how many were dropped, of
/// how many, at how many of the points.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NonFinite {
    pub realizations: u64,
    pub total: u64,
    pub points: usize,
    pub of_points: usize,
}

impl NonFinite {
    pub fn of_batch(batch: &RecordBatch) -> NonFinite {
        let column = |name: &str| table::column::<UInt64Array>(batch, name).map(|c| c.values().to_vec());
        let (Ok(nf), Ok(total)) = (column("non_finite"), column("realizations")) else {
            return NonFinite::default();
        };
        NonFinite {
            realizations: nf.iter().sum(),
            total: total.iter().sum(),
            points: nf.iter().filter(|&&n| n > 0).count(),
            of_points: nf.len(),
        }
    }

    /// As stored in a shard's metadata ([`NON_FINITE_KEY`]): `realizations total points of_points`.
    pub fn to_meta(&self) -> String {
        format!("{} {} {} {}", self.realizations, self.total, self.points, self.of_points)
    }

    pub fn from_meta(text: &str) -> Option<NonFinite> {
        let f: Vec<u64> = text.split_whitespace().map(str::parse).collect::<Result<_, _>>().ok()?;
        let [realizations, total, points, of_points] = f[..] else {
            return None;
        };
        Some(NonFinite { realizations, total, points: points as usize, of_points: of_points as usize })
    }

    pub fn add(&mut self, other: &NonFinite) {
        self.realizations += other.realizations;
        self.total += other.total;
        self.points += other.points;
        self.of_points += other.of_points;
    }

    /// `N of M realizations non-finite, excluded, at P of Q points`.
    pub fn summary(&self) -> String {
        format!(
            "{} of {} realizations non-finite, excluded, at {} of {} points",
            self.realizations, self.total, self.points, self.of_points
        )
    }

    /// ` (N of M realizations non-finite, excluded, at P of Q points)`, or nothing.
    pub fn note(&self) -> String {
        if self.realizations == 0 { String::new() } else { format!(" ({})", self.summary()) }
    }
}
