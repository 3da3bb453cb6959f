//! Shards: contiguous runs of grid points, balanced by estimated cost, and the one place
//! that names every file a shard leaves behind.
//!
//! A shard is `I/N` with `I` counted from 0, matching SLURM's `$SLURM_ARRAY_TASK_ID` for an
//! `--array=0-(N-1)` job. Under `<out>/shards/` a shard writes
//!
//! ```text
//! shard-IIII-of-NNNN.parquet   its rows, once every point is done (atomic rename)
//! shard-IIII-of-NNNN.ckpt/     one Parquet file per finished point while it runs
//! shard-IIII-of-NNNN.failed    the error, if a point failed (removed by a successful rerun)
//! shard-IIII-of-NNNN.stopped   why a run stopped early (SIGTERM: time limit, preemption,
//!                              scancel); removed when the shard runs again
//! shard-IIII-of-NNNN.lock      who runs the shard (PID, host, start), while it runs
//! shard-IIII-of-NNNN.done      written with the shard file: its spec hash, rows, size and
//!                              non-finite count, so that `ipva status` need not open it
//! shard-IIII-of-NNNN.parquet.damaged   a shard file that failed its checks, set aside
//! ```

use std::ops::Range;

use crate::ensemble::EnsembleSettings;

/// Shard `index` of `count`, counted from 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ShardId {
    pub index: usize,
    pub count: usize,
}

impl std::fmt::Display for ShardId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl ShardId {
    /// Parse `I/N` (0 <= I < N).
    pub fn parse(text: &str) -> Result<ShardId, String> {
        let bad = || format!("--shard {text}: expected I/N with 0 <= I < N, e.g. --shard 0/4");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(ShardId { index, count })
    }

    /// Parse `I/N`, or `A-B/N` (shards A to B, 0 <= A <= B < N) as one SLURM task of
    /// `--shards-per-task` runs them.
    pub fn parse_range(text: &str) -> Result<Vec<ShardId>, String> {
        let Some((range, n)) = text.split_once('/').filter(|(r, _)| r.contains('-')) else {
            return ShardId::parse(text).map(|id| vec![id]);
        };
        let bad = || format!("--shard {text}: expected I/N or A-B/N with 0 <= A <= B < N, e.g. --shard 0-3/16");
        let (a, b) = range.split_once('-').ok_or_else(bad)?;
        let (first, last, count): (usize, usize, usize) = match (a.trim().parse(), b.trim().parse(), n.trim().parse()) {
            (Ok(a), Ok(b), Ok(n)) => (a, b, n),
            _ => return Err(bad()),
        };
        if count == 0 || first > last || last >= count {
            return Err(bad());
        }
        Ok((first..=last).map(|index| ShardId { index, count }).collect())
    }

    fn stem(&self) -> String {
        format!("shard-{:04}-of-{:04}", self.index, self.count)
    }

    /// The finished shard's Parquet file.
    pub fn file_name(&self) -> String {
        format!("{}.parquet", self.stem())
    }

    /// The directory of per-point checkpoints while the shard runs.
    pub fn checkpoint_dir(&self) -> String {
        format!("{}.ckpt", self.stem())
    }

    /// The marker left when a point of the shard failed, holding the error.
    pub fn failed_marker(&self) -> String {
        format!("{}.failed", self.stem())
    }

    /// The marker left when a run of the shard was stopped by a signal, holding why and when.
    pub fn stopped_marker(&self) -> String {
        format!("{}.stopped", self.stem())
    }

    /// The marker written beside a finished shard file ([`crate::results::DoneMarker`]).
    pub fn done_marker(&self) -> String {
        format!("{}.done", self.stem())
    }

    /// The lock file held while a run computes the shard ([`crate::lock`]).
    pub fn lock_file(&self) -> String {
        format!("{}.lock", self.stem())
    }

    /// The shard a file or directory name belongs to, if it is one of the names above.
    pub fn from_file_name(name: &str) -> Option<ShardId> {
        let rest = name.strip_prefix("shard-")?;
        let (i, rest) = rest.split_once("-of-")?;
        let (n, _) = rest.split_once('.')?;
        let (index, count) = (i.parse().ok()?, n.parse().ok()?);
        (index < count).then_some(ShardId { index, count })
    }
}

/// The checkpoint file of one finished point inside a shard's checkpoint directory.
pub fn checkpoint_file(point_index: usize, key: u64) -> String {
    format!("point-{point_index:06}-{key:016x}.parquet")
}

/// The point index a checkpoint file name carries.
pub fn checkpoint_point(name: &str) -> Option<(usize, u64)> {
    let rest = name.strip_prefix("point-")?.strip_suffix(".parquet")?;
    let (i, k) = rest.split_once('-')?;
    Some((i.parse().ok()?, u64::from_str_radix(k, 16).ok()?))
}

/// Estimated cost of one point in realization-steps weighted by the scheme's stages. Every
/// point of a sweep shares the ensemble settings, so today all points cost the same; the
/// partition below takes per-point costs so that a cost model can refine it later.
pub fn point_cost(settings: &EnsembleSettings) -> f64 {
    let (steps, _) = settings.steps();
    settings.realizations as f64 * steps as f64 * f64::from(settings.scheme.stages())
}

/// Split points with the given costs into `count` contiguous non-empty runs of nearly
/// equal total cost. `count` must be between 1 and `costs.len()`.
pub fn partition(costs: &[f64], count: usize) -> Vec<Range<usize>> {
    let n = costs.len();
    assert!(count >= 1 && count <= n, "partition of {n} points into {count}");
    let prefix = prefix_sums(costs);
    let total = prefix[n];
    let mut bounds = vec![0];
    for k in 1..count {
        let target = total * k as f64 / count as f64;
        let lo = bounds[k - 1] + 1;
        let hi = n - (count - k);
        bounds.push(closest(&prefix, lo, hi, target));
    }
    bounds.push(n);
    bounds.windows(2).map(|w| w[0]..w[1]).collect()
}

/// prefix[a] = the cost of points 0..a.
fn prefix_sums(costs: &[f64]) -> Vec<f64> {
    let mut prefix = vec![0.0; costs.len() + 1];
    for (i, c) in costs.iter().enumerate() {
        prefix[i + 1] = prefix[i] + c;
    }
    prefix
}

/// The boundary in `lo..=hi` whose prefix cost is closest to `target`, ties to the left: the
/// first minimum of `|prefix[a] - target|`. The prefix is nondecreasing (costs are >= 0), so
/// the distance falls to the first prefix at or above the target and rises after it; a binary
/// search finds that place, and the run of equal prefixes before it gives the first minimum.
/// O(log n) a boundary, so 10^6 points in 10^4 shards partition at once.
fn closest(prefix: &[f64], lo: usize, hi: usize, target: f64) -> usize {
    let distance = |a: usize| (prefix[a] - target).abs();
    let above = lo + prefix[lo..=hi].partition_point(|&p| p < target);
    let right = (above <= hi).then_some(above);
    let left = (above > lo).then(|| {
        let value = prefix[above - 1];
        lo + prefix[lo..above].partition_point(|&p| p < value)
    });
    match (left, right) {
        (Some(l), Some(r)) => {
            if distance(r).total_cmp(&distance(l)).is_lt() {
                r
            } else {
                l
            }
        }
        (Some(l), None) => l,
        (None, Some(r)) => r,
        (None, None) => lo,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The partition as it was first written: a scan of every candidate boundary.
    fn partition_by_scan(costs: &[f64], count: usize) -> Vec<Range<usize>> {
        let n = costs.len();
        let prefix = prefix_sums(costs);
        let total = prefix[n];
        let mut bounds = vec![0];
        for k in 1..count {
            let target = total * k as f64 / count as f64;
            let (lo, hi) = (bounds[k - 1] + 1, n - (count - k));
            let best = (lo..=hi)
                .min_by(|&a, &b| (prefix[a] - target).abs().total_cmp(&(prefix[b] - target).abs()))
                .unwrap_or(lo);
            bounds.push(best);
        }
        bounds.push(n);
        bounds.windows(2).map(|w| w[0]..w[1]).collect()
    }

    #[test]
    fn the_binary_search_partition_is_the_scanning_one() {
        let mut costs: Vec<f64> = Vec::new();
        let mut x = 12345u64;
        for _ in 0..400 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            // Zero costs too, for runs of equal prefixes.
            costs.push(((x >> 33) % 5) as f64 * 0.5);
        }
        for count in [1, 2, 3, 7, 40, 399, 400] {
            assert_eq!(partition(&costs, count), partition_by_scan(&costs, count), "{count}");
            assert_eq!(partition(&[1.0; 400], count), partition_by_scan(&[1.0; 400], count), "{count}");
        }
        assert_eq!(partition(&[0.0; 10], 4), partition_by_scan(&[0.0; 10], 4));
    }

    #[test]
    fn names_round_trip() {
        let id = ShardId::parse("2/12").unwrap();
        assert_eq!(id.file_name(), "shard-0002-of-0012.parquet");
        assert_eq!(ShardId::from_file_name(&id.file_name()), Some(id));
        assert_eq!(ShardId::from_file_name(&id.checkpoint_dir()), Some(id));
        assert_eq!(ShardId::from_file_name(&id.stopped_marker()), Some(id));
        assert!(ShardId::parse("3/3").is_err() && ShardId::parse("x").is_err());
        assert_eq!(checkpoint_point(&checkpoint_file(7, 0xab)), Some((7, 0xab)));
    }

    #[test]
    fn partition_is_contiguous_and_balanced() {
        assert_eq!(partition(&[1.0; 10], 3), vec![0..3, 3..7, 7..10]);
        assert_eq!(partition(&[1.0; 3], 3), vec![0..1, 1..2, 2..3]);
        // One expensive point gets a shard of its own.
        assert_eq!(partition(&[1.0, 1.0, 6.0, 1.0, 1.0], 3), vec![0..2, 2..3, 3..5]);
    }
}
