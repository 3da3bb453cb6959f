//! `boundary` (`[prune] method = "boundary"`): Monte Carlo spent on locating the class
//! boundary of the target grid (the spec's axes), stage after stage, rather than on deciding
//! every cell near it.
//!
//! **Stages** (their names are their shard directories):
//!
//! 1. **coarse**: the lattice of every `stride`-th cell along each axis (and the last), as
//!    `mc-refine`'s coarse stage, each cell at the first cap ([`Boundary::start`]: a sixteenth
//!    of the sweep's `realizations`, at least the sequential ensemble's first batch);
//! 2. **refine-h** (h = stride/2, stride/4, …, 1): the spacing-h lattice cells inside every
//!    lattice box of spacing 2h that the boundary may cross (corners of two determined
//!    classes, or curvature estimates of both signs: [`lines::may_cross`]) — a quadtree (in
//!    n-D, a 2ⁿ-tree) refinement of the class map down to neighbouring cells, whose cost grows
//!    with the boundary's length in cells, not with the grid's area (boxes whose corners are
//!    merely undetermined, of one sign, stay closed: on a fine grid a strip of cells several
//!    cells wide along the boundary is undetermined at the first cap). Whole boxes, sure
//!    class changes first, as far as the budget (less the audit's reserve) pays for them at
//!    the first cap;
//! 3. **locate-k**: every line of the grid along every axis is read by the boundary
//!    estimator ([`crate::boundary::locate`], the merge's: a GLS line over four points around
//!    each sign change of the curvature ∂²p/∂φ² at φ = 0, the seed's P-bifurcation criterion
//!    of ch. 3.2.3, with Fieller's 95 % interval), each crossing refitted by the local surface
//!    over the neighbouring lines ([`crate::boundary::surface`]) where that locates it, in
//!    grid-index units (the fit scale of a linear or a log axis, where the grid steps are
//!    equal). A crossing whose interval is at least `band` cells wide asks for more: where an
//!    uncomputed cell of its line lies inside its interval, the one nearest the estimate (the
//!    bracket's middle where there is none) — bisection of the bracket, narrowed by the fit;
//!    where none does, the least-sampled cells of its fit's window revisited at twice their
//!    cap (a revisit recomputes the cell with the new cap, same streams, [`crate::prune`]).
//!    The cells the fill leaves unresolved ask too: each undetermined Monte Carlo neighbour
//!    of theirs, revisited one cap up (on a fine grid whole lattice boxes have undetermined
//!    corners at the first cap; a corner that decides lets the box be filled).
//!    Each round runs the requests of its lowest cap, those most wide crossings ask for
//!    first, then the widest, then those most unresolved cells ask for, as far as the
//!    `budget` allows counting every cell at its cap; the rounds end when every crossing is
//!    narrower than `band` and no unresolved cell has an undetermined neighbour below the
//!    sweep's own cap, or at the budget;
//! 4. **audit**, **audit-k**: an `audit` share of the cells the boundary filled (by their
//!    neighbours' class or by the local surface of the curvature around them, [`pooled`]), drawn
//!    by key, run by Monte Carlo at the first cap and compared with the fill ([`fill`]). The
//!    stages before leave its expected cost in the budget: the share of the cells filled so far,
//!    each at the mean realizations of the rows the first cap decided (filled cells lie away
//!    from the boundary, where a sequential ensemble stops early; their bound, the first cap
//!    itself, held back two to three times what the audit used). Each audit round takes as many
//!    of the share's cells as the budget pays for at the first cap, so the budget stays a
//!    bound, and the rounds go on until the share is run or nothing more is affordable.
//!
//! With `start = "averaged"` a **detector** stage comes first, the averaged detector on every
//! cell, and the coarse stage is finer inside the stride boxes where it predicts a class change
//! ([`detector`]); the stages after it are these, and Monte Carlo decides every class.
//!
//! Measured against the uniform maps in docs/boundary-adaptive.md.

mod detector;
mod fill;
mod lines;
mod pooled;

use std::collections::HashMap;

use super::cells::rows_error;
use super::{Filled, PruneError, Stage, StageRows, Strategy};
use crate::arrow::array::{Array, Float64Array, UInt64Array};
use crate::ensemble::pdf::PdfClass;
use crate::io::table;
use crate::sweep_spec::Plan;
pub use crate::sweep_spec::prune::Boundary;
use crate::sweep_spec::prune::Lattice;

pub use detector::DETECTOR;
pub use fill::{BAND, BAND_CLASS, FILL_RULES, FROM_BOUNDARY, UNRESOLVED, describe as describe_audit, is_filled};
pub use pooled::FROM_SURFACE;

/// The first stage's name.
pub const COARSE: &str = "coarse";
/// The last stage's name.
pub const AUDIT: &str = "audit";

/// A computed cell as the strategy reads it: its latest row.
#[derive(Debug, Clone, Copy)]
struct Computed {
    curvature: f64,
    se: f64,
    class: PdfClass,
    /// The cap level it was run at (the sweep's own cap is [`Boundary::top`]).
    level: u32,
}

/// The grid and what the stages so far computed on it.
struct Cells {
    lengths: Vec<usize>,
    /// Flat-index step of each axis (row-major, first axis slowest: the plan's order).
    steps: Vec<usize>,
    computed: Vec<Option<Computed>>,
    /// Realizations of every row of every stage, superseded rows included.
    spent: u64,
    /// Realizations and number of the rows the first cap decided (a determined class at
    /// level 0): what a cell away from the boundary costs.
    decided: (u64, u64),
}

impl Cells {
    fn read(grid: &Plan, boundary: &Boundary, done: &[StageRows]) -> Result<Cells, PruneError> {
        let cell_of: HashMap<u64, usize> = grid.points.iter().enumerate().map(|(k, p)| (p.key, k)).collect();
        let mut cells = Cells { spent: spent(done)?, ..Cells::empty(&grid.lengths()) };
        for d in done {
            let Some(rows) = &d.rows else { continue };
            let cap = d.stage.settings.as_ref().map_or(boundary.cap, |s| s.realizations);
            let level = (0..=boundary.top()).find(|&l| boundary.cap_of(l) == cap).unwrap_or(boundary.top());
            let keys = table::column::<UInt64Array>(rows, "key_u64").map_err(rows_error)?;
            let curvature = table::column::<Float64Array>(rows, "curvature").map_err(rows_error)?;
            let se = table::column::<Float64Array>(rows, "curvature_se").map_err(rows_error)?;
            let class = table::strings(rows, "pdf_class").map_err(rows_error)?;
            let used = table::column::<UInt64Array>(rows, "realizations").map_err(rows_error)?;
            let value = |c: &Float64Array, r: usize| if c.is_null(r) { f64::NAN } else { c.value(r) };
            for (r, name) in class.iter().enumerate() {
                let Some(&k) = cell_of.get(&keys.value(r)) else { continue };
                let class = PdfClass::from_name(name).unwrap_or(PdfClass::Undetermined);
                if level == 0 && matches!(class, PdfClass::Bimodal | PdfClass::Monomodal) && !used.is_null(r) {
                    cells.decided = (cells.decided.0 + used.value(r), cells.decided.1 + 1);
                }
                cells.computed[k] = Some(Computed { curvature: value(curvature, r), se: value(se, r), class, level });
            }
        }
        Ok(cells)
    }

    /// A grid of `lengths` with nothing computed.
    fn empty(lengths: &[usize]) -> Cells {
        let steps = (0..lengths.len()).map(|a| lengths[a + 1..].iter().product()).collect();
        let n = lengths.iter().product();
        Cells { lengths: lengths.to_vec(), steps, computed: vec![None; n], spent: 0, decided: (0, 0) }
    }

    fn flat(&self, coords: &[usize]) -> usize {
        coords.iter().zip(&self.steps).map(|(c, s)| c * s).sum()
    }

    fn coords(&self, flat: usize) -> Vec<usize> {
        self.steps.iter().zip(&self.lengths).map(|(s, n)| flat / s % n).collect()
    }
}

/// Realizations of every row of every stage, superseded rows included.
fn spent(done: &[StageRows]) -> Result<u64, PruneError> {
    let mut total = 0;
    for rows in done.iter().filter_map(|d| d.rows.as_ref()) {
        let used = table::column::<UInt64Array>(rows, "realizations").map_err(rows_error)?;
        total += used.iter().flatten().sum::<u64>();
    }
    Ok(total)
}

/// Where a staged boundary sweep is, from the name of its last stage.
enum Phase {
    /// After the coarse stage or a refine stage: the lattice spacing reached.
    Refining(usize),
    /// After `k` locate rounds.
    Locating(usize),
    /// After `k` audit rounds.
    Auditing(usize),
}

impl Phase {
    fn of(boundary: &Boundary, done: &[StageRows]) -> Phase {
        let Some(last) = done.last() else { return Phase::Refining(boundary.stride) };
        let name = last.stage.name.as_str();
        if let Some(k) = audit_round(name) {
            Phase::Auditing(k)
        } else if let Some(h) = name.strip_prefix("refine-").and_then(|h| h.parse().ok()) {
            Phase::Refining(h)
        } else if let Some(k) = name.strip_prefix("locate-").and_then(|k| k.parse().ok()) {
            Phase::Locating(k)
        } else {
            Phase::Refining(boundary.stride)
        }
    }
}

impl Boundary {
    /// A stage of `cells` at cap level `level` (the sweep's own settings at the top level).
    fn stage_at(&self, grid: &Plan, name: String, cells: Vec<usize>, level: u32) -> Stage {
        let cap = self.cap_of(level);
        let mut settings = grid.settings.clone();
        settings.realizations = cap;
        let settings = (cap != grid.settings.realizations).then_some(settings);
        Stage { settings, ..Stage::of(name, cells) }
    }

    /// The audit's expected cost, kept out of the later stages' budget: the `audit` share of the
    /// cells the boundary fills now, each at the mean realizations of the rows the first cap
    /// decided (the first cap itself before any did). Cells filled by later rounds, or an audit
    /// dearer than expected, may find the budget short; the audit then runs what it allows and
    /// says so.
    fn audit_reserve(&self, cells: &Cells, classified: &fill::Classified) -> u64 {
        let filled = classified.source.iter().filter(|&&s| is_filled(s)).count();
        let (used, rows) = cells.decided;
        let each = if rows == 0 { self.start } else { used.div_ceil(rows).min(self.start) };
        audit_count(self.audit, filled) as u64 * each
    }

    /// The cells of `boxes`, whole boxes in their order, as many as the budget less the audit's
    /// reserve pays for with every cell at the first cap.
    fn affordable_boxes(&self, cells: &Cells, reserve: u64, boxes: Vec<Vec<usize>>) -> Vec<usize> {
        let left = self.budget.saturating_sub(cells.spent).saturating_sub(reserve);
        let affordable = (left / self.start.max(1)) as usize;
        let mut chosen: std::collections::BTreeSet<usize> = std::collections::BTreeSet::new();
        for open in boxes {
            // Boxes share their edges: count only the cells not chosen already.
            if chosen.len() + open.iter().filter(|k| !chosen.contains(k)).count() > affordable {
                break;
            }
            chosen.extend(open);
        }
        chosen.into_iter().collect()
    }

    /// The next audit round (`audit`, then `audit-2`, …): of the `audit` share of the cells the
    /// fill `filled` gives a class (at least one where the share is positive; those with the
    /// smallest draw of (seed, key)), the ones no round ran yet, as many as the budget pays for
    /// at the first cap (of the budget less `spent`); `None` when the share is run or nothing is
    /// affordable.
    fn audit_stage(
        &self,
        grid: &Plan,
        spent: u64,
        audited: &[bool],
        filled: &fill::Classified,
        rounds: usize,
    ) -> Option<Stage> {
        let mut candidates: Vec<(u64, usize)> = (0..grid.points.len())
            .filter(|&k| is_filled(filled.source[k]))
            .map(|k| (super::screen::audit_draw(grid.seed, grid.points[k].key), k))
            .collect();
        candidates.sort_unstable();
        let wanted = audit_count(self.audit, candidates.len());
        let affordable = (self.budget.saturating_sub(spent) / self.start.max(1)) as usize;
        let mut chosen: Vec<usize> =
            candidates.iter().take(wanted).map(|&(_, k)| k).filter(|&k| !audited[k]).take(affordable).collect();
        chosen.sort_unstable();
        let name = if rounds == 0 { AUDIT.to_string() } else { format!("{AUDIT}-{}", rounds + 1) };
        (!chosen.is_empty()).then(|| self.stage_at(grid, name, chosen, 0))
    }
}

/// The round of an audit stage's name (`audit` is the first, `audit-k` the k-th); `None` for
/// the other stages.
pub fn audit_round(name: &str) -> Option<usize> {
    if name == AUDIT {
        return Some(1);
    }
    name.strip_prefix(AUDIT).and_then(|r| r.strip_prefix('-')).and_then(|k| k.parse().ok()).filter(|&k| k > 1)
}

/// Cells an audit of share `audit` runs among `of`: the share rounded up, at least one.
fn audit_count(audit: f64, of: usize) -> usize {
    if audit > 0.0 && of > 0 { ((audit * of as f64).ceil() as usize).max(1) } else { 0 }
}

impl Strategy for Boundary {
    fn method(&self) -> &'static str {
        "boundary"
    }

    fn first(&self, grid: &Plan) -> Stage {
        if self.detector.is_some() {
            return detector::stage(grid);
        }
        let coords: Vec<Vec<usize>> = grid.points.iter().map(|p| p.coords.clone()).collect();
        let coarse = Lattice { stride: self.stride, band: 0 }.coarse(&grid.lengths(), &coords);
        self.stage_at(grid, COARSE.to_string(), coarse, 0)
    }

    fn next(&self, grid: &Plan, done: &[StageRows]) -> Result<Option<Stage>, PruneError> {
        if let Some(start) = self.detector
            && done.len() == 1
        {
            let coarse = self.coarse_from_detector(grid, start, done)?;
            return Ok(Some(self.stage_at(grid, COARSE.to_string(), coarse.cells, 0)));
        }
        // The rest reads the Monte Carlo stages alone: no cell takes the detector's class.
        let done = self.monte_carlo(done);
        let mut phase = Phase::of(self, done);
        if let Phase::Auditing(rounds) = phase {
            let classified = fill::classify_before_audit(grid, self, done)?;
            return Ok(self.audit_stage(
                grid,
                spent(done)?,
                &fill::audited(grid.points.len(), done),
                &classified,
                rounds,
            ));
        }
        let cells = Cells::read(grid, self, done)?;
        // The fill of the cells so far: the audit's reserve, the locate rounds' crossings and
        // the unresolved cells' requests all read it.
        let classified = fill::classify(self, &cells);
        let reserve = self.audit_reserve(&cells, &classified);
        if let Phase::Refining(mut h) = phase {
            let unresolved: Vec<bool> = classified.source.iter().map(|&s| s == fill::UNRESOLVED).collect();
            while h > 1 {
                h /= 2;
                let refine = self.affordable_boxes(&cells, reserve, lines::refine(&cells, h, &unresolved));
                if !refine.is_empty() {
                    return Ok(Some(self.stage_at(grid, format!("refine-{h}"), refine, 0)));
                }
            }
            phase = Phase::Locating(0);
        }
        let Phase::Locating(k) = phase else { return Ok(None) };
        let decide = fill::decide_requests(self, &cells, &classified);
        Ok(match lines::round(self, &cells, &classified.crossings, reserve, &decide) {
            Some((chosen, level)) => Some(self.stage_at(grid, format!("locate-{}", k + 1), chosen, level)),
            None => self.audit_stage(grid, cells.spent, &vec![false; grid.points.len()], &classified, 0),
        })
    }

    fn fill(&self, grid: &Plan, done: &[StageRows]) -> Result<Filled, PruneError> {
        let filled = fill::fill(grid, self, self.monte_carlo(done))?;
        if self.detector.is_none() {
            return Ok(filled);
        }
        let rows = detector::with_verdicts(filled.rows, &self.verdicts(grid, done)?)?;
        Ok(Filled { rows, ..filled })
    }

    fn announce(&self, grid: &Plan, stage: &Stage, done: &[StageRows]) -> String {
        if let Some(start) = self.detector {
            if done.is_empty() {
                return format!(
                    "{DETECTOR} stage, the averaged detector on {} points (no realizations): its predicted class changes choose the coarse stage's finer cells",
                    grid.points.len()
                );
            }
            if let (1, Some(line)) = (done.len(), self.announce_coarse(grid, start, done)) {
                return line;
            }
        }
        let spent = spent(self.monte_carlo(done)).unwrap_or(0);
        let cap = stage.settings.as_ref().map_or(self.cap, |s| s.realizations);
        format!(
            "{} stage, {} of {} points at cap {cap} ({spent} of the budget's {} realizations spent)",
            stage.name,
            stage.cells.len(),
            grid.points.len(),
            self.budget
        )
    }
}

#[cfg(test)]
mod tests {
    use super::audit_round;

    #[test]
    fn audit_rounds_by_name() {
        assert_eq!(audit_round("audit"), Some(1));
        assert_eq!(audit_round("audit-2"), Some(2));
        assert_eq!(audit_round("audit-1"), None, "the first round is `audit`");
        assert_eq!(audit_round("audit-x"), None);
        assert_eq!(audit_round("locate-2"), None);
        assert_eq!(audit_round("auditor"), None);
    }
}
