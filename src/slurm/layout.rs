//! How the shards of a sweep become SLURM array tasks, and the tasks array jobs.
//!
//! Task `t` runs shards `t·K .. (t+1)·K` in turn (`--shards-per-task K`, default 1). SLURM
//! refuses an array index at or above the cluster's `MaxArraySize` (1001 by default), so the
//! tasks are cut into blocks of `MaxArraySize`: block `b` is one array job whose task ids are
//! `t − b·MaxArraySize`, and its script is given the offset `b·MaxArraySize` as its argument.
//! Every array job of a block layout is recorded in `jobs.tsv` with its offset and K, so that
//! `status` and `--resume` find the task of any shard whatever the layout.

use std::ops::Range;

/// SLURM's default `MaxArraySize`: array indices 0 to 1000.
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

/// The mapping of shards to tasks to array jobs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Shards of the sweep.
    pub shards: usize,
    /// Shards each task runs (K >= 1).
    pub per_task: usize,
    /// The cluster's `MaxArraySize`: array task ids run from 0 to this minus one.
    pub max_array_size: usize,
}

/// One array job to submit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArrayPart {
    /// Added to `$SLURM_ARRAY_TASK_ID` to give the task (the script's first argument).
    pub offset: usize,
    /// The array task ids (`--array`), each below `max_array_size`.
    pub indices: Vec<usize>,
    /// Every shard the tasks of this array run, in order.
    pub shards: Vec<usize>,
}

impl Layout {
    pub fn new(shards: usize, per_task: usize, max_array_size: usize) -> Layout {
        Layout { shards, per_task: per_task.max(1), max_array_size: max_array_size.max(1) }
    }

    /// Tasks needed for every shard.
    pub fn tasks(&self) -> usize {
        self.shards.div_ceil(self.per_task)
    }

    pub fn task_of(&self, shard: usize) -> usize {
        shard / self.per_task
    }

    /// The shards task `t` runs.
    pub fn shards_of(&self, task: usize) -> Range<usize> {
        (task * self.per_task).min(self.shards)..((task + 1) * self.per_task).min(self.shards)
    }

    /// The array jobs that run every shard in `shards` (the tasks holding them, in blocks of
    /// `max_array_size`), in order.
    pub fn arrays(&self, shards: &[usize]) -> Vec<ArrayPart> {
        let mut tasks: Vec<usize> = shards.iter().map(|&s| self.task_of(s)).collect();
        tasks.sort_unstable();
        tasks.dedup();
        let mut parts: Vec<ArrayPart> = Vec::new();
        for t in tasks {
            let offset = t / self.max_array_size * self.max_array_size;
            if parts.last().is_none_or(|p| p.offset != offset) {
                parts.push(ArrayPart { offset, indices: Vec::new(), shards: Vec::new() });
            }
            let part = parts.last_mut().expect("pushed above");
            part.indices.push(t - offset);
            part.shards.extend(self.shards_of(t));
        }
        parts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_array_when_it_fits() {
        let l = Layout::new(5, 1, 1001);
        let parts = l.arrays(&[0, 1, 2, 3, 4]);
        assert_eq!(parts, vec![ArrayPart { offset: 0, indices: vec![0, 1, 2, 3, 4], shards: vec![0, 1, 2, 3, 4] }]);
    }

    #[test]
    fn blocks_of_max_array_size_with_offsets() {
        let l = Layout::new(10, 1, 4);
        let all: Vec<usize> = (0..10).collect();
        let parts = l.arrays(&all);
        assert_eq!(parts.len(), 3);
        assert_eq!(
            (parts[1].offset, parts[1].indices.clone(), parts[1].shards.clone()),
            (4, vec![0, 1, 2, 3], vec![4, 5, 6, 7])
        );
        assert_eq!((parts[2].offset, parts[2].indices.clone()), (8, vec![0, 1]));
        assert!(parts.iter().all(|p| p.indices.iter().all(|&i| i < 4)));
        // A resubmission of a few shards: only the blocks that hold them.
        let parts = l.arrays(&[1, 9]);
        assert_eq!(
            parts.iter().map(|p| (p.offset, p.indices.clone())).collect::<Vec<_>>(),
            vec![(0, vec![1]), (8, vec![1])]
        );
    }

    #[test]
    fn several_shards_per_task() {
        let l = Layout::new(10, 3, 2);
        assert_eq!(l.tasks(), 4);
        assert_eq!(l.shards_of(3), 9..10);
        let parts = l.arrays(&(0..10).collect::<Vec<_>>());
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0].shards, (0..6).collect::<Vec<_>>());
        assert_eq!(
            (parts[1].offset, parts[1].indices.clone(), parts[1].shards.clone()),
            (2, vec![0, 1], vec![6, 7, 8, 9])
        );
        // A failed shard resubmits its whole task (its done shards are skipped at once).
        assert_eq!(l.arrays(&[4])[0].shards, vec![3, 4, 5]);
    }
}
