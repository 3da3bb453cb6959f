//! The boundary strategy's detector start (`[prune] start = "averaged"`): the averaged
//! detector's predicted boundary chooses where the coarse lattice is finer, Monte Carlo decides
//! every class.
//!
//! The first stage, **detector**, runs the averaged pendulum dynamics (`detect::averaged`,
//! `docs/averaged.md`, the screen's stage: [`crate::prune::screen::averaged_stage`]) on every
//! cell: no realizations. The **coarse** stage is then the stride lattice and, inside every
//! stride box over which the detector's predicted class is not one (a predicted class change,
//! or a point the reduction refused), the cells of the `start_spacing` lattice, all at the
//! first cap. Its confidence is not read: on the 30 × 30 class-F map it is not confident on 452
//! of the 900 cells, and those boxes (39 of 64) would make the start nearly a uniform lattice
//! (docs/boundary-adaptive.md, "Detector start"). From there the stages are the lattice
//! start's (refine, locate, audit), which read only the Monte Carlo stages: a refine stage takes
//! only cells no stage computed, so none of the detector's finer cells is run twice at one cap,
//! and no cell takes the detector's class. The merged rows carry its `averaged_class`,
//! `averaged_confident` and `averaged_curvature` beside them, as the screen's do.

use std::sync::Arc;

use super::{Boundary, COARSE, Cells, lines};
use crate::arrow::datatypes::Schema;
use crate::arrow::record_batch::RecordBatch;
use crate::io::table::Table;
use crate::prune::cells::rows_error;
use crate::prune::screen::{Verdicts, averaged_stage};
use crate::prune::{PruneError, Stage, StageRows};
use crate::sweep_spec::Plan;
use crate::sweep_spec::prune::{DetectorStart, Lattice};

/// The detector stage's name (its shard directory).
pub const DETECTOR: &str = crate::results::DETECTOR_STAGE;

/// The detector stage: the averaged detector on every cell of the grid.
pub(super) fn stage(grid: &Plan) -> Stage {
    averaged_stage(DETECTOR, grid.points.len())
}

/// The coarse stage the detector's verdicts choose, and what chose it.
pub(super) struct Coarse {
    /// Grid cells, ascending: the stride lattice and the finer cells.
    pub cells: Vec<usize>,
    /// Of them, on the stride lattice.
    pub lattice: usize,
    /// Stride boxes over which the predicted class is not one, and all stride boxes.
    pub boxes: (usize, usize),
}

/// The coarse stage of a grid of `lengths` (plan order, row-major) from the predicted class of
/// every cell (`None`: no row): the stride lattice, and the `start.spacing` lattice cells of
/// every stride box whose cells are not all of one predicted class.
pub(super) fn coarse(stride: usize, start: DetectorStart, lengths: &[usize], class: &[Option<String>]) -> Coarse {
    let cells = Cells::empty(lengths);
    let coords: Vec<Vec<usize>> = (0..class.len()).map(|k| cells.coords(k)).collect();
    let lattice = Lattice { stride, band: 0 }.coarse(lengths, &coords);
    let mut chosen: std::collections::BTreeSet<usize> = lattice.iter().copied().collect();
    let all = lines::boxes(lengths, stride);
    let mut changed = 0;
    for (lo, hi) in &all {
        let inside = lines::box_cells(&cells, lo, hi, 1);
        let first = &class[inside[0]];
        if inside.iter().all(|&k| class[k] == *first) {
            continue;
        }
        changed += 1;
        chosen.extend(lines::box_cells(&cells, lo, hi, start.spacing));
    }
    Coarse { cells: chosen.into_iter().collect(), lattice: lattice.len(), boxes: (changed, all.len()) }
}

impl Boundary {
    /// The stages of `done` that ran Monte Carlo: all but the detector's.
    pub(super) fn monte_carlo<'a>(&self, done: &'a [StageRows]) -> &'a [StageRows] {
        match done.first() {
            Some(d) if self.detector.is_some() && d.stage.name == DETECTOR => &done[1..],
            _ => done,
        }
    }

    /// The detector's verdicts, from its stage (the first of `done`).
    pub(super) fn verdicts(&self, grid: &Plan, done: &[StageRows]) -> Result<Verdicts, PruneError> {
        let rows = done.first().filter(|d| d.stage.name == DETECTOR).and_then(|d| d.rows.as_ref());
        Verdicts::read(grid, rows.ok_or_else(|| rows_error("boundary: the detector stage has no rows"))?)
    }

    /// The coarse stage after the detector's.
    pub(super) fn coarse_from_detector(
        &self,
        grid: &Plan,
        start: DetectorStart,
        done: &[StageRows],
    ) -> Result<Coarse, PruneError> {
        Ok(coarse(self.stride, start, &grid.lengths(), &self.verdicts(grid, done)?.class))
    }

    /// The log line of the coarse stage after the detector's.
    pub(super) fn announce_coarse(&self, grid: &Plan, start: DetectorStart, done: &[StageRows]) -> Option<String> {
        let c = self.coarse_from_detector(grid, start, done).ok()?;
        Some(format!(
            "{COARSE} stage, {} of {} points at cap {}: the stride-{} lattice's {} and {} cells of the spacing-{} lattice in the {} of {} stride boxes over which the averaged detector's predicted class changes (Monte Carlo decides them all)",
            c.cells.len(),
            grid.points.len(),
            self.start,
            self.stride,
            c.lattice,
            c.cells.len() - c.lattice,
            start.spacing,
            c.boxes.0,
            c.boxes.1
        ))
    }
}

/// `rows` (one per grid cell, plan order) with the detector's columns after them.
pub(super) fn with_verdicts(rows: RecordBatch, verdicts: &Verdicts) -> Result<RecordBatch, PruneError> {
    let mut extra = Table::default();
    verdicts.columns(&mut extra);
    let extra = extra.finish().map_err(rows_error)?;
    let (schema, added) = (rows.schema(), extra.schema());
    let fields = schema.fields().iter().chain(added.fields()).map(|f| f.as_ref().clone());
    let columns = rows.columns().iter().chain(extra.columns()).cloned().collect();
    let schema = Schema::new_with_metadata(fields.collect::<Vec<_>>(), schema.metadata().clone());
    RecordBatch::try_new(Arc::new(schema), columns).map_err(rows_error)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ensemble::pdf::PdfClass;

    /// A 17 × 17 grid whose predicted boundary runs between columns 5 and 6 (and a refused
    /// point far from it): the stride-4 lattice (25 cells), plus the spacing-2 cells of the
    /// four boxes of columns 4–8 and of the box around the refused point; after it, the first
    /// refine stage takes no cell the coarse stage computed.
    #[test]
    fn finer_cells_where_the_predicted_class_changes() {
        let lengths = [17, 17];
        let mut class: Vec<Option<String>> =
            (0..289).map(|k| Some(if k % 17 <= 5 { "bimodal" } else { "monomodal" }.to_string())).collect();
        class[14 * 17 + 14] = Some(PdfClass::Undetermined.name().to_string());
        let c = coarse(4, DetectorStart { spacing: 2 }, &lengths, &class);
        assert_eq!(c.lattice, 25);
        assert_eq!(c.boxes, (5, 16));
        let grid = Cells::empty(&lengths);
        let extra: Vec<Vec<usize>> =
            c.cells.iter().map(|&k| grid.coords(k)).filter(|x| x.iter().any(|i| i % 4 != 0)).collect();
        // Four boxes of columns 4-8: their spacing-2 cells off the stride lattice (5 × 3 − 3 × 2
        // per box, shared edges once: rows 0..16 by 2 at columns 4, 6, 8 less the lattice).
        assert!(extra.iter().filter(|x| x[1] >= 4 && x[1] <= 8).all(|x| x[0] % 2 == 0 && x[1] % 2 == 0));
        assert_eq!(extra.iter().filter(|x| x[1] >= 4 && x[1] <= 8).count(), 9 * 3 - 5 * 2);
        assert_eq!(extra.iter().filter(|x| x[1] > 8).count(), 5, "the refused point's box: 9 cells less 4 corners");
        // Where the prediction is right, the spacing-2 refine stage has nothing left to run, and
        // the spacing-1 stage takes only new cells.
        let mut cells = Cells::empty(&lengths);
        for &k in &c.cells {
            let truth = if k % 17 <= 5 { PdfClass::Bimodal } else { PdfClass::Monomodal };
            cells.computed[k] =
                Some(super::super::Computed { curvature: f64::NAN, se: f64::NAN, class: truth, level: 0 });
        }
        assert!(lines::refine(&cells, 2, &vec![false; 289]).is_empty(), "the detector's spacing-2 cells are computed");
        let refine = lines::refine(&cells, 1, &vec![false; 289]).concat();
        assert!(!refine.is_empty() && refine.iter().all(|&k| cells.computed[k].is_none()));
    }
}
