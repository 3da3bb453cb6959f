//! `mc-refine` (`[prune] method = "mc-refine"`): two stages of Monte Carlo.
//!
//! 1. **coarse**: every `stride`-th value of each axis, both ends included ([`Lattice::coarse`]);
//! 2. **refine**: wherever two coarse neighbours along an axis differ in PDF class, every cell
//!    between them and within `band` cells of that segment in every axis ([`Lattice::refine`]).
//!
//! The other cells take the class of their nearest computed cell ([`Lattice::fill`]), with
//! `class_source = "filled"` and no Monte Carlo numbers. Every computed cell is bit-identical
//! to the same cell of the unpruned sweep: a point's streams depend only on its key.

use std::ops::Range;

use super::cells::{self, FILLED};
use super::{Filled, PruneError, Stage, StageRows, Strategy};
use crate::sweep_spec::Plan;
pub use crate::sweep_spec::prune::Lattice;

/// The stages, in order (each names its shard directory).
pub const STAGES: [&str; 2] = ["coarse", "refine"];

fn coords(grid: &Plan) -> Vec<Vec<usize>> {
    grid.points.iter().map(|p| p.coords.clone()).collect()
}

impl Strategy for Lattice {
    fn method(&self) -> &'static str {
        "mc-refine"
    }

    fn first(&self, grid: &Plan) -> Stage {
        Stage::of(STAGES[0], self.coarse(&grid.lengths(), &coords(grid)))
    }

    fn next(&self, grid: &Plan, done: &[StageRows]) -> Result<Option<Stage>, PruneError> {
        let [coarse] = done else { return Ok(None) };
        let classes = match &coarse.rows {
            Some(rows) => crate::results::rows::classes_by_key(rows).map_err(cells::rows_error)?,
            None => Default::default(),
        };
        let class: Vec<Option<&str>> = grid.points.iter().map(|p| classes.get(&p.key).map(String::as_str)).collect();
        Ok(Some(Stage::of(STAGES[1], self.refine(&grid.lengths(), &coords(grid), &class))))
    }

    fn fill(&self, grid: &Plan, done: &[StageRows]) -> Result<Filled, PruneError> {
        let all: Vec<&StageRows> = done.iter().collect();
        let (computed, units) =
            cells::joined(&all)?.ok_or_else(|| cells::rows_error("mc-refine: the coarse stage has no rows"))?;
        let rows = cells::computed_rows(grid, &computed)?;
        let class = cells::computed_classes(&computed, &rows)?;
        let class: Vec<Option<&str>> = class.iter().map(|c| c.as_deref()).collect();
        let source = Lattice::fill(&coords(grid), &class);
        let filled: Vec<&str> =
            (0..rows.len()).map(|k| source[k].and_then(|j| class[j]).unwrap_or("undetermined")).collect();
        let rows = cells::every_cell(grid, &computed, &rows, &filled, FILLED, None)?;
        Ok(Filled { rows, units, note: None })
    }

    fn announce(&self, grid: &Plan, stage: &Stage, done: &[StageRows]) -> String {
        let n = grid.points.len();
        match done {
            [] => format!("coarse stage, {} of {n} points", stage.cells.len()),
            [coarse, ..] => format!(
                "refine stage, {} points near class changes ({} left to fill)",
                stage.cells.len(),
                n - coarse.stage.cells.len() - stage.cells.len()
            ),
        }
    }

    fn stage_names(&self) -> Vec<String> {
        STAGES.map(String::from).to_vec()
    }
}

impl Lattice {
    /// Whether grid index `i` of an axis of `n` values is on the coarse lattice.
    pub fn on_lattice(&self, i: usize, n: usize) -> bool {
        i.is_multiple_of(self.stride) || i + 1 == n
    }

    /// The coarse lattice's indices along an axis of `n` values, ascending.
    fn lattice(&self, n: usize) -> Vec<usize> {
        (0..n).filter(|&i| self.on_lattice(i, n)).collect()
    }

    /// The points (by grid coordinates) of the coarse stage.
    pub fn coarse(&self, lengths: &[usize], coords: &[Vec<usize>]) -> Vec<usize> {
        (0..coords.len()).filter(|&k| coords[k].iter().zip(lengths).all(|(&i, &n)| self.on_lattice(i, n))).collect()
    }

    /// The points of the refine stage: given the coarse points' classes, every point between
    /// two coarse neighbours of different class, widened by `band` in every axis, that is not
    /// coarse itself. `class[k]` is `Some` for coarse points.
    pub fn refine(&self, lengths: &[usize], coords: &[Vec<usize>], class: &[Option<&str>]) -> Vec<usize> {
        let index: std::collections::HashMap<&[usize], usize> =
            coords.iter().enumerate().map(|(k, c)| (c.as_slice(), k)).collect();
        let mut boxes: Vec<Vec<Range<usize>>> = Vec::new();
        for (k, c) in coords.iter().enumerate() {
            let Some(here) = class[k] else { continue };
            for (a, &n) in lengths.iter().enumerate() {
                let lattice = self.lattice(n);
                let Some(pos) = lattice.iter().position(|&i| i == c[a]) else { continue };
                let Some(&next) = lattice.get(pos + 1) else { continue };
                let mut other = c.clone();
                other[a] = next;
                let Some(&o) = index.get(other.as_slice()) else { continue };
                if class[o].is_some_and(|there| there != here) {
                    boxes.push(
                        (0..lengths.len())
                            .map(|b| {
                                let (lo, hi) = if b == a { (c[a], next) } else { (c[b], c[b]) };
                                lo.saturating_sub(self.band)..(hi + self.band + 1).min(lengths[b])
                            })
                            .collect(),
                    );
                }
            }
        }
        (0..coords.len())
            .filter(|&k| class[k].is_none())
            .filter(|&k| boxes.iter().any(|r| coords[k].iter().zip(r).all(|(i, range)| range.contains(i))))
            .collect()
    }

    /// For each point without a class, the nearest point with one (grid-index distance,
    /// ties to the lower point index).
    pub fn fill(coords: &[Vec<usize>], class: &[Option<&str>]) -> Vec<Option<usize>> {
        let known: Vec<usize> = (0..coords.len()).filter(|&k| class[k].is_some()).collect();
        let distance =
            |a: &[usize], b: &[usize]| -> usize { a.iter().zip(b).map(|(&x, &y)| x.abs_diff(y).pow(2)).sum() };
        (0..coords.len())
            .map(|k| match class[k] {
                Some(_) => None,
                None => known.iter().copied().min_by_key(|&j| (distance(&coords[k], &coords[j]), j)),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n0: usize, n1: usize) -> Vec<Vec<usize>> {
        (0..n0).flat_map(|i| (0..n1).map(move |j| vec![i, j])).collect()
    }

    #[test]
    fn coarse_lattice_keeps_every_stride_and_the_ends() {
        let p = Lattice { stride: 2, band: 0 };
        let coords = grid(6, 5);
        let coarse = p.coarse(&[6, 5], &coords);
        // Axis 0: 0, 2, 4, 5; axis 1: 0, 2, 4.
        assert_eq!(coarse.len(), 4 * 3);
        assert!(coarse.iter().all(|&k| [0, 2, 4, 5].contains(&coords[k][0]) && [0, 2, 4].contains(&coords[k][1])));
    }

    /// Run the two stages on a grid whose true map has a straight class boundary after
    /// column `edge`; return the fraction of cells computed, after checking that filling from
    /// the nearest coarse point reproduces the true map everywhere.
    fn pruned_fraction(n: usize, edge: usize, p: Lattice) -> f64 {
        let lengths = [n, n];
        let coords = grid(n, n);
        let truth = |c: &[usize]| if c[1] <= edge { "bimodal" } else { "monomodal" };
        let coarse = p.coarse(&lengths, &coords);
        let mut class: Vec<Option<&str>> = vec![None; coords.len()];
        for &k in &coarse {
            class[k] = Some(truth(&coords[k]));
        }
        let refine = p.refine(&lengths, &coords, &class);
        let near = |c: &[usize]| c[1] + p.stride + p.band > edge && c[1] <= edge + p.stride + p.band;
        assert!(refine.iter().all(|&k| near(&coords[k])), "refined only near the boundary");
        for &k in &refine {
            class[k] = Some(truth(&coords[k]));
        }
        let fill = Lattice::fill(&coords, &class);
        for (k, c) in coords.iter().enumerate() {
            let got = class[k].unwrap_or_else(|| class[fill[k].unwrap()].unwrap());
            assert_eq!(got, truth(c), "cell {c:?} with {p:?}");
        }
        (coarse.len() + refine.len()) as f64 / coords.len() as f64
    }

    #[test]
    fn refinement_covers_the_boundary_and_filling_recovers_the_map() {
        assert!(pruned_fraction(9, 4, Lattice { stride: 2, band: 1 }) < 0.8);
        // The saving grows with the grid and the stride.
        let f = pruned_fraction(17, 8, Lattice { stride: 4, band: 1 });
        assert!(f < 0.5, "computed fraction {f}");
        assert!(pruned_fraction(33, 13, Lattice { stride: 4, band: 1 }) < 0.35);
    }
}
