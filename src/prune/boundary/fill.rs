//! The boundary strategy's fill of the target grid, and its audit.
//!
//! A Monte Carlo cell keeps its own row and class. Every other cell is
//! - **in the band** (`pdf_class` and `class_source` = `boundary-band`, never given a side) when
//!   its position lies inside the 95 % interval of a crossing of one of its lines (inside the
//!   bracket of one without a bounded interval);
//! - else **filled by the boundary** (`class_source = "boundary"`) with the class all its Monte
//!   Carlo neighbours share: the corners of the finest lattice box around it whose corners are
//!   all computed, and the nearest computed cell either side along each of its lines (within
//!   one box spacing of that box, where there is one); they must all be computed with one
//!   determined class;
//! - else **filled by the local surface** (`class_source = "boundary-surface"`) where the
//!   quadratic surface of the curvature over the computed cells around its box decides the
//!   sign at the cell and no Monte Carlo neighbour says otherwise ([`super::pooled`]);
//! - else **unresolved** (`undetermined`, `class_source = "unresolved"`): its neighbours disagree
//!   or are undetermined and no located crossing explains it (the budget ran out first).
//!
//! Four more columns: `boundary_class` and `boundary_source`, the class the fill gives every
//! cell before the audit and which rule gave it (a Monte Carlo cell's own class and
//! `monte-carlo`), `boundary_audit`, whether the audit stage ran the cell, and
//! `boundary_stage`, the stage of a Monte Carlo cell's row (null on the others). The audit's
//! agreement, for each of the two filling rules, is the log's note (a Clopper–Pearson bound as
//! the screen's, [`crate::prune::screen::Audit::error_bound`]).

use super::pooled::{FROM_SURFACE, LatticeBox, Surfaces};
use super::{Boundary, Cells, audit_round, lines};
use crate::ensemble::pdf::PdfClass;
use crate::io::table::Table;
use crate::prune::cells::{self, FROM_MONTE_CARLO, rows_error};
use crate::prune::screen::Audit;
use crate::prune::{Filled, PruneError, StageRows};
use crate::sweep_spec::Plan;

/// `class_source` of a cell given its side's class by the boundary.
pub const FROM_BOUNDARY: &str = "boundary";
/// `class_source` of a cell inside a crossing's interval.
pub const BAND: &str = "boundary-band";
/// `pdf_class` of a cell inside a crossing's interval.
pub const BAND_CLASS: &str = "boundary-band";
/// `class_source` of a cell neither filled nor in a band.
pub const UNRESOLVED: &str = "unresolved";

/// The `class_source` of each rule that gives a cell its side's class without Monte Carlo: its
/// neighbours' class, the local surface; each audited on its own, in this order.
pub const FILL_RULES: [&str; 2] = [FROM_BOUNDARY, FROM_SURFACE];

/// Whether `class_source` says a cell was given its side's class without Monte Carlo, by
/// either rule of [`FILL_RULES`].
pub fn is_filled(class_source: &str) -> bool {
    FILL_RULES.contains(&class_source)
}

/// Each cell's class and where it comes from, before the audit.
pub(super) struct Classified {
    pub class: Vec<String>,
    pub source: Vec<&'static str>,
    /// The crossings of every line the fill read (the locate rounds ask from them).
    pub crossings: Vec<lines::LineCrossing>,
    /// Those located to within the band.
    pub narrow: usize,
    /// Monte Carlo cells undetermined inside a crossing's interval: on the boundary, where no
    /// cap decides them.
    pub undetermined_on_boundary: usize,
}

/// The fill of every cell from what the stages before the audit computed.
pub(super) fn classify(boundary: &Boundary, cells: &Cells) -> Classified {
    let crossings = lines::all_crossings(cells);
    let narrow = crossings.iter().filter(|x| x.width() < boundary.band).count();
    let mut banded = vec![false; cells.computed.len()];
    for x in &crossings {
        for (i, &k) in x.line.iter().enumerate() {
            banded[k] |= x.covers(i);
        }
    }
    let undetermined_on_boundary = (0..cells.computed.len())
        .filter(|&k| banded[k] && cells.computed[k].is_some_and(|c| c.class == PdfClass::Undetermined))
        .count();
    let mut class = Vec::with_capacity(cells.computed.len());
    let mut source = Vec::with_capacity(cells.computed.len());
    let mut surfaces = Surfaces::default();
    for (k, (computed, &in_band)) in cells.computed.iter().zip(&banded).enumerate() {
        let (c, s) = match computed {
            Some(c) => (c.class.name().to_string(), FROM_MONTE_CARLO),
            None if in_band => (BAND_CLASS.to_string(), BAND),
            None => match side(boundary, cells, k, &mut surfaces) {
                Some((c, from)) => (c.name().to_string(), from),
                None => (PdfClass::Undetermined.name().to_string(), UNRESOLVED),
            },
        };
        class.push(c);
        source.push(s);
    }
    Classified { class, source, crossings, narrow, undetermined_on_boundary }
}

/// The class of an uncomputed cell and its source: the one determined class all its Monte
/// Carlo neighbours share, else the local surface's over its box ([`pooled`]).
fn side(boundary: &Boundary, cells: &Cells, k: usize, surfaces: &mut Surfaces) -> Option<(PdfClass, &'static str)> {
    let (around, lattice_box) = neighbourhood(boundary, cells, k);
    if let Some(c) = lines::common_class(cells, &around) {
        return Some((c, FROM_BOUNDARY));
    }
    surfaces.side(cells, k, &lattice_box?, &around).map(|c| (c, FROM_SURFACE))
}

/// An uncomputed cell's Monte Carlo neighbours: the corners of the finest lattice box around
/// it whose corners are all computed, and the nearest computed cell either side along each of
/// its lines — where there is a box, within one box spacing h of it: a cell just beyond a face
/// sees a boundary that bulges into the box between its corners, while a cell further away
/// says nothing the box's neighbours do not (on a fine grid the nearest computed cell of a
/// line can lie across the boundary tens of cells away, and vetoed boxes whose corners agree).
pub(super) fn neighbours(boundary: &Boundary, cells: &Cells, k: usize) -> Vec<usize> {
    neighbourhood(boundary, cells, k).0
}

/// [`neighbours`], and the finest lattice box around the cell whose corners are all computed.
fn neighbourhood(boundary: &Boundary, cells: &Cells, k: usize) -> (Vec<usize>, Option<LatticeBox>) {
    let c = cells.coords(k);
    let mut lattice_box = None;
    let mut h = 1;
    while h <= boundary.stride {
        let (lo, hi): (Vec<usize>, Vec<usize>) =
            c.iter().zip(&cells.lengths).map(|(&i, &n)| lines::enclosing(i, n, h)).unzip();
        if lines::corners(cells, &lo, &hi).iter().all(|&j| cells.computed[j].is_some()) {
            lattice_box = Some((lo, hi, h));
            break;
        }
        h *= 2;
    }
    let mut neighbours = Vec::new();
    for a in 0..c.len() {
        let at = |i: usize| {
            let mut o = c.clone();
            o[a] = i;
            cells.flat(&o)
        };
        let (from, to) = lattice_box.as_ref().map_or((0, cells.lengths[a] - 1), |(lo, hi, h)| {
            (lo[a].saturating_sub(*h), (hi[a] + h).min(cells.lengths[a] - 1))
        });
        neighbours.extend((from..c[a]).rev().map(at).find(|&j| cells.computed[j].is_some()));
        neighbours.extend((c[a] + 1..=to).map(at).find(|&j| cells.computed[j].is_some()));
    }
    if let Some((lo, hi, _)) = &lattice_box {
        neighbours.extend(lines::corners(cells, lo, hi));
    }
    (neighbours, lattice_box)
}

/// What the unresolved cells ask for: each undetermined Monte Carlo neighbour of theirs below
/// the sweep's cap, revisited one cap level up (a neighbour that decides its class lets the
/// cells around it be filled), with the number of unresolved cells that ask for it.
pub(super) fn decide_requests(
    boundary: &Boundary,
    cells: &Cells,
    classified: &Classified,
) -> Vec<((usize, u32), usize)> {
    let mut asked: std::collections::BTreeMap<(usize, u32), usize> = std::collections::BTreeMap::new();
    for k in (0..cells.computed.len()).filter(|&k| classified.source[k] == UNRESOLVED) {
        let mut around = neighbours(boundary, cells, k);
        around.sort_unstable();
        around.dedup();
        for j in around {
            let Some(c) = cells.computed[j] else { continue };
            if c.class == PdfClass::Undetermined && c.level < boundary.top() {
                *asked.entry((j, c.level + 1)).or_insert(0) += 1;
            }
        }
    }
    asked.into_iter().collect()
}

/// The fill of the stages before the audit (the fill the audit checks).
pub(super) fn classify_before_audit(
    grid: &Plan,
    boundary: &Boundary,
    done: &[StageRows],
) -> Result<Classified, PruneError> {
    let before: Vec<StageRows> = done.iter().filter(|d| audit_round(&d.stage.name).is_none()).cloned().collect();
    Ok(classify(boundary, &Cells::read(grid, boundary, &before)?))
}

/// Which of `cells` cells an audit round ran.
pub(super) fn audited(cells: usize, done: &[StageRows]) -> Vec<bool> {
    let mut audited = vec![false; cells];
    for d in done.iter().filter(|d| audit_round(&d.stage.name).is_some()) {
        for &k in &d.stage.cells {
            audited[k] = true;
        }
    }
    audited
}

/// Every grid cell's row after every stage, with the audit as the log's note.
pub(super) fn fill(grid: &Plan, boundary: &Boundary, done: &[StageRows]) -> Result<Filled, PruneError> {
    let classified = classify_before_audit(grid, boundary, done)?;
    let audited = audited(grid.points.len(), done);
    // The stage of each cell's final row (a revisit supersedes the row of an earlier stage).
    let mut stage: Vec<Option<&str>> = vec![None; grid.points.len()];
    for d in done.iter().filter(|d| d.rows.is_some()) {
        for &k in &d.stage.cells {
            stage[k] = Some(d.stage.name.as_str());
        }
    }
    let all: Vec<&StageRows> = done.iter().collect();
    let (computed, units) = cells::joined(&all)?.ok_or_else(|| rows_error("boundary: no stage has rows"))?;
    let rows = cells::computed_rows(grid, &computed)?;
    let filled: Vec<&str> = classified.class.iter().map(String::as_str).collect();
    let mut extra = Table::default();
    extra.text("boundary_class", classified.class.iter());
    extra.text("boundary_source", classified.source.iter().copied());
    extra.bool("boundary_audit", audited.iter().copied());
    extra.opt_text("boundary_stage", stage.iter().copied());
    let table = cells::every_cell_sourced(grid, &computed, &rows, &filled, &classified.source, Some(extra))?;
    // The audit: the fill's class against Monte Carlo's on the audited cells, for each rule.
    let own = cells::computed_classes(&computed, &rows)?;
    let mut audits = [Audit::default(), Audit::default()];
    for k in 0..grid.points.len() {
        let Some(rule) = FILL_RULES.iter().position(|&s| s == classified.source[k]) else {
            continue;
        };
        let mc = audited[k].then(|| own[k].as_deref().unwrap_or(PdfClass::Undetermined.name()));
        audits[rule].tally(mc, &classified.class[k]);
    }
    let count = |s: &str| classified.source.iter().filter(|&&x| x == s).count();
    let spent = super::spent(done)?;
    let note = format!(
        "boundary: {} of {} crossings located to less than {} cells; {} realizations spent (budget {}); {} cells by Monte Carlo ({} of them undetermined, {} of those inside a crossing's interval), {} filled by the boundary ({} by their neighbours' class, {} by the local surface), {} in the band, {} unresolved; neighbours' class {}; local surface {}",
        classified.narrow,
        classified.crossings.len(),
        boundary.band,
        spent,
        boundary.budget,
        count(FROM_MONTE_CARLO),
        (0..grid.points.len())
            .filter(
                |&k| classified.source[k] == FROM_MONTE_CARLO && classified.class[k] == PdfClass::Undetermined.name()
            )
            .count(),
        classified.undetermined_on_boundary,
        count(FROM_BOUNDARY) + count(FROM_SURFACE),
        count(FROM_BOUNDARY),
        count(FROM_SURFACE),
        count(BAND),
        count(UNRESOLVED),
        describe(&audits[0]),
        describe(&audits[1])
    );
    Ok(Filled { rows: table, units, note: Some(note) })
}

/// The audit's line of the note.
pub fn describe(audit: &Audit) -> String {
    match audit.error_bound() {
        None => format!("audit: {} cells audited, none determined by Monte Carlo", audit.audited),
        Some(bound) => format!(
            "audit: the boundary's fill agrees with Monte Carlo on {} of {} audited cells Monte Carlo determined (of {} audited); its error on the {} other filled cells is below {:.1} % (95 % bound)",
            audit.agree,
            audit.determined,
            audit.audited,
            audit.filled,
            100.0 * bound
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::super::Computed;
    use super::*;

    /// A 41 × 41 grid with its stride-8 lattice monomodal, one bimodal cell on row 4 far below
    /// (row 36) and one just past the box's face (row 4, column 10).
    #[test]
    fn line_neighbours_are_read_within_a_box_spacing_of_the_box() {
        let boundary = Boundary { band: 0.5, budget: 1, stride: 8, audit: 0.0, start: 1, cap: 1, detector: None };
        let (lengths, steps) = (vec![41, 41], vec![41, 1]);
        let mut cells = Cells { lengths, steps, computed: vec![None; 41 * 41], spent: 0, decided: (0, 0) };
        let at = |class| Some(Computed { curvature: f64::NAN, se: f64::NAN, class, level: 0 });
        for i in (0..41).step_by(8) {
            for j in (0..41).step_by(8) {
                cells.computed[41 * i + j] = at(PdfClass::Monomodal);
            }
        }
        let far = 41 * 36 + 4;
        cells.computed[far] = at(PdfClass::Bimodal);
        let cell = 41 * 4 + 4;
        let around = neighbours(&boundary, &cells, cell);
        assert!(!around.contains(&far), "a cell 32 rows away, beyond a box spacing, is not a neighbour");
        assert_eq!(lines::common_class(&cells, &around), Some(PdfClass::Monomodal));
        let near = 41 * 4 + 10;
        cells.computed[near] = at(PdfClass::Bimodal);
        let around = neighbours(&boundary, &cells, cell);
        assert!(around.contains(&near), "a cell two columns past the box's face is");
        assert_eq!(lines::common_class(&cells, &around), None);
    }
}
