//! `screen` (`[prune] method = "screen"`): two stages. The **screen** stage runs the averaged
//! pendulum dynamics (`detect::averaged`, `docs/averaged.md`) on every cell (`shards/screen/`),
//! each with its own `confident` verdict; from its verdicts the **monte-carlo** stage runs the
//! sweep's own ensemble — sequential where `[ensemble] adaptive` is set — on every cell the
//! detector is not confident about, on every cell within `band` cells of a predicted class
//! change, and on an `audit` fraction of the remaining confident cells, drawn by key
//! (`shards/monte-carlo/`). A Monte Carlo cell is bit-identical to the same cell of the
//! unscreened sweep.
//!
//! The merged `points.parquet` has a row per grid cell: `class_source` is `monte-carlo` or
//! `averaged` (a confident verdict, not audited, away from any predicted change — the detector
//! fills no other cell), beside the detector's own `averaged_class`, `averaged_confident` and
//! `averaged_curvature` for every cell and `screen_reason` for the Monte Carlo ones. The audit
//! ([`Audit`]) compares the detector with Monte Carlo on the audited cells: the measured error
//! of the filled cells on this map.

use std::collections::HashMap;

use crate::arrow::array::{Array, BooleanArray, Float64Array, StringArray, UInt64Array};
use crate::arrow::record_batch::RecordBatch;

use super::cells::{self, FROM_AVERAGED, rows_error};
use super::{Filled, PruneError, Stage, StageRows, Strategy};
use crate::ensemble::pdf::PdfClass;
use crate::io::table::{self, Table};
pub use crate::sweep_spec::prune::Screen;
use crate::sweep_spec::{Evaluation, Method, Plan};

/// The stages, in order (each names its shard directory). The averaged evaluator turns a
/// refused point of the first into a row that is not confident.
pub const STAGES: [&str; 2] = [crate::results::SCREEN_STAGE, "monte-carlo"];

/// The averaged detector on `cells` of the grid (all of them for the screen and the boundary
/// strategy's detector start): a stage named `name`, no Monte Carlo.
pub(crate) fn averaged_stage(name: &str, cells: usize) -> Stage {
    let method = Method { evaluation: Evaluation::Averaged, limit_curves: None };
    Stage { method: Some(method), ..Stage::of(name, (0..cells).collect()) }
}

/// The averaged detector's verdict on each grid cell (plan order), from its stage's rows.
pub(crate) struct Verdicts {
    /// The predicted class (`None`: no row for the cell).
    pub class: Vec<Option<String>>,
    pub confident: Vec<bool>,
    pub curvature: Vec<f64>,
}

impl Verdicts {
    pub(crate) fn read(plan: &Plan, rows: &RecordBatch) -> Result<Verdicts, PruneError> {
        let keys = table::column::<UInt64Array>(rows, "key_u64").map_err(rows_error)?;
        let class = table::strings(rows, "pdf_class").map_err(rows_error)?;
        let confident = table::column::<BooleanArray>(rows, "confident").map_err(rows_error)?;
        let curvature = table::column::<Float64Array>(rows, "curvature").map_err(rows_error)?;
        let row_of: HashMap<u64, usize> = (0..rows.num_rows()).map(|r| (keys.value(r), r)).collect();
        let row: Vec<Option<usize>> = plan.points.iter().map(|p| row_of.get(&p.key).copied()).collect();
        Ok(Verdicts {
            class: row.iter().map(|r| r.map(|r| class[r].clone())).collect(),
            confident: row.iter().map(|r| r.is_some_and(|r| confident.value(r))).collect(),
            curvature: row.iter().map(|r| r.map_or(f64::NAN, |r| curvature.value(r))).collect(),
        })
    }

    /// From the screen stage, the first of `done`.
    fn of(plan: &Plan, done: &[StageRows]) -> Result<Verdicts, PruneError> {
        let rows = done.first().and_then(|d| d.rows.as_ref());
        let rows = rows.ok_or_else(|| rows_error("screen: the screen stage has no rows"))?;
        Verdicts::read(plan, rows)
    }

    /// The detector's columns beside the merged rows: `averaged_class`, `averaged_confident`,
    /// `averaged_curvature`.
    pub(crate) fn columns(&self, extra: &mut Table) {
        extra.opt_text("averaged_class", self.class.iter().map(|c| c.as_deref()));
        extra.bool("averaged_confident", self.confident.iter().copied());
        extra.f64("averaged_curvature", "1/rad^3", self.curvature.iter().copied());
    }

    fn as_verdicts(&self) -> Vec<Option<CellVerdict<'_>>> {
        self.class
            .iter()
            .zip(&self.confident)
            .map(|(c, &confident)| c.as_deref().map(|class| CellVerdict { class, confident }))
            .collect()
    }
}

/// The cells Monte Carlo runs on, with their reasons.
fn selection(plan: &Plan, screen: &Screen, verdicts: &Verdicts) -> Vec<(usize, ScreenReason)> {
    let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
    let keys: Vec<u64> = plan.points.iter().map(|p| p.key).collect();
    screen.select(&plan.lengths(), &coords, &verdicts.as_verdicts(), &keys, plan.seed)
}

impl Strategy for Screen {
    fn method(&self) -> &'static str {
        "screen"
    }

    /// The averaged detector on every cell.
    fn first(&self, grid: &Plan) -> Stage {
        averaged_stage(STAGES[0], grid.points.len())
    }

    fn next(&self, grid: &Plan, done: &[StageRows]) -> Result<Option<Stage>, PruneError> {
        if done.len() != 1 {
            return Ok(None);
        }
        let chosen = selection(grid, self, &Verdicts::of(grid, done)?);
        Ok(Some(Stage::of(STAGES[1], chosen.iter().map(|(k, _)| *k).collect())))
    }

    fn announce(&self, grid: &Plan, stage: &Stage, done: &[StageRows]) -> String {
        let n = grid.points.len();
        if done.is_empty() {
            return format!("screen stage, the averaged detector on {n} points");
        }
        let chosen = Verdicts::of(grid, done).map(|v| selection(grid, self, &v)).unwrap_or_default();
        let count = |r: ScreenReason| chosen.iter().filter(|(_, x)| *x == r).count();
        format!(
            "monte-carlo stage, {} of {n} points ({} not confident, {} near a predicted class change, {} audit); {} filled from the detector",
            stage.cells.len(),
            count(ScreenReason::Unconfident),
            count(ScreenReason::ClassChange),
            count(ScreenReason::Audit),
            n - stage.cells.len()
        )
    }

    /// Both stages into one row per grid cell, with the audit as the note.
    fn fill(&self, grid: &Plan, done: &[StageRows]) -> Result<Filled, PruneError> {
        let verdicts = Verdicts::of(grid, done)?;
        let chosen = selection(grid, self, &verdicts);
        let mut reason: Vec<Option<&str>> = vec![None; grid.points.len()];
        for &(k, r) in &chosen {
            reason[k] = Some(r.name());
        }
        let mut extra = Table::default();
        verdicts.columns(&mut extra);
        extra.opt_text("screen_reason", reason.iter().copied());
        let filled: Vec<&str> = verdicts.class.iter().map(|c| c.as_deref().unwrap_or("undetermined")).collect();
        let (rows, units) = match cells::joined(&done[1..].iter().collect::<Vec<_>>())? {
            Some((computed, units)) => {
                let rows = cells::computed_rows(grid, &computed)?;
                (cells::every_cell(grid, &computed, &rows, &filled, FROM_AVERAGED, Some(extra))?, units)
            }
            // Nothing for Monte Carlo (audit = 0, the detector sure everywhere): the screen's rows.
            None => {
                let screen = &done[0];
                let rows = screen.rows.as_ref().ok_or_else(|| rows_error("screen: the screen stage has no rows"))?;
                let none = vec![None; grid.points.len()];
                (cells::every_cell(grid, rows, &none, &filled, FROM_AVERAGED, Some(extra))?, screen.units.clone())
            }
        };
        let audit = Audit::of(&rows)?;
        Ok(Filled { rows, units, note: Some(audit.describe()) })
    }

    fn stage_names(&self) -> Vec<String> {
        STAGES.map(String::from).to_vec()
    }
}

/// What the screen would send to Monte Carlo, without running a stage (for `ipva plan`): the
/// detector on every point in parallel, nothing written. A point the reduction refuses is
/// not confident, as in the screen stage.
pub fn preview(plan: &Plan, screen: &Screen) -> Vec<(usize, ScreenReason)> {
    use crate::detect::averaged::{self, AveragedSettings, Horizon};
    use rayon::prelude::*;
    let horizon = Horizon::of(&plan.settings);
    let predictions: Vec<averaged::AveragedPrediction> = plan
        .points
        .par_iter()
        .map(|p| {
            averaged::predict(&p.config.params, &horizon, &AveragedSettings::default())
                .unwrap_or_else(|_| averaged::AveragedPrediction::refused())
        })
        .collect();
    let verdicts = Verdicts {
        class: predictions.iter().map(|p| Some(p.class.name().to_string())).collect(),
        confident: predictions.iter().map(|p| p.confident).collect(),
        curvature: predictions.iter().map(|p| p.curvature).collect(),
    };
    selection(plan, screen, &verdicts)
}

/// The audit of a screened sweep: on the audited cells, the detector's class against Monte
/// Carlo's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Audit {
    /// Cells audited.
    pub audited: usize,
    /// Of those, Monte Carlo determined the class.
    pub determined: usize,
    /// Of those, the detector's class was Monte Carlo's.
    pub agree: usize,
    /// Cells filled from the detector.
    pub filled: usize,
}

impl Audit {
    /// From a merged screened points table (`None`: not a screened sweep).
    pub fn of(points: &RecordBatch) -> Result<Audit, PruneError> {
        let reason = table::column::<StringArray>(points, "screen_reason").map_err(rows_error)?;
        let predicted = table::column::<StringArray>(points, "averaged_class").map_err(rows_error)?;
        let class = table::strings(points, "pdf_class").map_err(rows_error)?;
        let source = table::column::<StringArray>(points, "class_source").map_err(rows_error)?;
        let mut a = Audit::default();
        for (r, class) in class.iter().enumerate() {
            if source.value(r) == FROM_AVERAGED {
                a.filled += 1;
            }
            if reason.is_null(r) || reason.value(r) != ScreenReason::Audit.name() {
                continue;
            }
            a.audited += 1;
            if class != "undetermined" {
                a.determined += 1;
                a.agree += usize::from(!predicted.is_null(r) && predicted.value(r) == class);
            }
        }
        Ok(a)
    }

    /// Counts one filled cell: `audited` is Monte Carlo's class where the audit ran it (`None`:
    /// not audited, one of the other filled cells), `filled` the class it was given.
    pub fn tally(&mut self, audited: Option<&str>, filled: &str) {
        let Some(class) = audited else {
            self.filled += 1;
            return;
        };
        self.audited += 1;
        if class != PdfClass::Undetermined.name() {
            self.determined += 1;
            self.agree += usize::from(class == filled);
        }
    }

    /// The upper 95 % bound of the detector's error rate on confident cells (Clopper–Pearson;
    /// for no disagreement, 1 − 0.05^(1/n)).
    pub fn error_bound(&self) -> Option<f64> {
        let n = self.determined;
        if n == 0 {
            return None;
        }
        let k = n - self.agree;
        // Bisect the binomial tail P(X ≤ k; n, p) = 0.05 for p.
        let tail = |p: f64| -> f64 {
            let mut term = (1.0 - p).powi(n as i32);
            let mut sum = term;
            for i in 0..k {
                term *= (n - i) as f64 / (i + 1) as f64 * p / (1.0 - p);
                sum += term;
            }
            sum
        };
        let (mut lo, mut hi) = (k as f64 / n as f64, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if tail(mid) > 0.05 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(hi)
    }

    pub fn describe(&self) -> String {
        match self.error_bound() {
            None => format!(
                "screen audit: {} cells audited, none determined by Monte Carlo; the {} filled cells are unchecked on this map",
                self.audited, self.filled
            ),
            Some(bound) => format!(
                "screen audit: the detector agrees with Monte Carlo on {} of {} audited cells{}; its error on the {} filled cells is below {:.1} % (95 % bound)",
                self.agree,
                self.determined,
                match self.audited - self.determined {
                    0 => String::new(),
                    k => format!(" (of {} audited; Monte Carlo left {k} undetermined)", self.audited),
                },
                self.filled,
                100.0 * bound
            ),
        }
    }
}

/// Why the screen sends a cell to Monte Carlo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScreenReason {
    /// The detector is not confident here (or refused the point).
    Unconfident,
    /// Within `band` of two neighbouring confident cells of different predicted class.
    ClassChange,
    /// Drawn for the audit of the detector's confident verdicts.
    Audit,
}

impl ScreenReason {
    pub const ALL: [ScreenReason; 3] = [ScreenReason::Unconfident, ScreenReason::ClassChange, ScreenReason::Audit];

    pub fn name(self) -> &'static str {
        match self {
            ScreenReason::Unconfident => "unconfident",
            ScreenReason::ClassChange => "class-change",
            ScreenReason::Audit => "audit",
        }
    }
}

/// A screened cell's verdict, as the screen stage wrote it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellVerdict<'a> {
    pub class: &'a str,
    pub confident: bool,
}

impl Screen {
    /// The cells Monte Carlo runs on, ascending, each with its reason. `verdict[k]` is `None`
    /// where the detector has no row for cell k; `keys` are the cells' keys, which draw the
    /// audit sample reproducibly (the `audit` fraction of the remaining confident cells, at
    /// least one where the fraction is positive, with the smallest hash of (seed, key)).
    pub fn select(
        &self,
        lengths: &[usize],
        coords: &[Vec<usize>],
        verdict: &[Option<CellVerdict>],
        keys: &[u64],
        seed: u64,
    ) -> Vec<(usize, ScreenReason)> {
        let index: std::collections::HashMap<&[usize], usize> =
            coords.iter().enumerate().map(|(k, c)| (c.as_slice(), k)).collect();
        let confident = |k: usize| verdict[k].filter(|v| v.confident);
        let mut reason: Vec<Option<ScreenReason>> =
            (0..coords.len()).map(|k| confident(k).is_none().then_some(ScreenReason::Unconfident)).collect();
        // Both cells of every neighbouring pair whose confident classes differ, widened by band.
        let mut centres = Vec::new();
        for (k, c) in coords.iter().enumerate() {
            let Some(here) = confident(k) else { continue };
            for a in 0..lengths.len() {
                let mut other = c.clone();
                other[a] += 1;
                let Some(&o) = index.get(other.as_slice()) else { continue };
                if confident(o).is_some_and(|there| there.class != here.class) {
                    centres.extend([k, o]);
                }
            }
        }
        for (k, c) in coords.iter().enumerate() {
            if reason[k].is_none()
                && centres.iter().any(|&j| coords[j].iter().zip(c).all(|(&x, &y)| x.abs_diff(y) <= self.band))
            {
                reason[k] = Some(ScreenReason::ClassChange);
            }
        }
        let mut rest: Vec<(u64, usize)> =
            (0..coords.len()).filter(|&k| reason[k].is_none()).map(|k| (audit_draw(seed, keys[k]), k)).collect();
        rest.sort_unstable();
        let audited = if self.audit > 0.0 { ((self.audit * rest.len() as f64).ceil() as usize).max(1) } else { 0 };
        for &(_, k) in rest.iter().take(audited) {
            reason[k] = Some(ScreenReason::Audit);
        }
        reason.iter().enumerate().filter_map(|(k, r)| r.map(|r| (k, r))).collect()
    }
}

/// A cell's audit draw: SplitMix64 of (seed, key), so the sample is fixed by the spec.
pub(crate) fn audit_draw(seed: u64, key: u64) -> u64 {
    let mut z = seed ^ key.rotate_left(32) ^ 0x5c72_eee4_a0d1_3b0f;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn audit_bound_is_clopper_pearson() {
        // No disagreement in 20: 1 − 0.05^(1/20) = 0.1391.
        let a = Audit { audited: 25, determined: 20, agree: 20, filled: 100 };
        assert!((a.error_bound().unwrap() - (1.0 - 0.05f64.powf(1.0 / 20.0))).abs() < 1e-9);
        // One in 10: the exact upper bound is 0.3942 (tables of the binomial).
        let b = Audit { audited: 10, determined: 10, agree: 9, filled: 0 };
        assert!((b.error_bound().unwrap() - 0.3942).abs() < 5e-4, "{:?}", b.error_bound());
        assert_eq!(Audit { determined: 0, ..a }.error_bound(), None);
    }
}

#[cfg(test)]
mod geometry_tests {
    use super::*;

    fn grid(n0: usize, n1: usize) -> Vec<Vec<usize>> {
        (0..n0).flat_map(|i| (0..n1).map(move |j| vec![i, j])).collect()
    }

    fn verdicts(
        coords: &[Vec<usize>],
        f: impl Fn(&[usize]) -> (&'static str, bool),
    ) -> Vec<Option<CellVerdict<'static>>> {
        coords.iter().map(|c| f(c)).map(|(class, confident)| Some(CellVerdict { class, confident })).collect()
    }

    /// A straight predicted boundary after column 4 of a 10 × 10 grid, one unconfident cell:
    /// Monte Carlo on that cell, on the two columns either side of the boundary (band 0) or
    /// four (band 1), and on the audit share of the rest, drawn the same way every time.
    #[test]
    fn screen_runs_monte_carlo_where_the_detector_is_not_sure() {
        let coords = grid(10, 10);
        let keys: Vec<u64> = (0..100u64).map(|k| k.wrapping_mul(0x9e37_79b9_7f4a_7c15)).collect();
        let v = verdicts(&coords, |c| (if c[1] <= 4 { "bimodal" } else { "monomodal" }, c != [7, 1]));
        let pick = |audit: f64, band: usize| Screen { audit, band }.select(&[10, 10], &coords, &v, &keys, 7);
        let chosen = pick(0.0, 0);
        let at = |r: ScreenReason| {
            chosen.iter().filter(|(_, x)| *x == r).map(|(k, _)| coords[*k].clone()).collect::<Vec<_>>()
        };
        assert_eq!(at(ScreenReason::Unconfident), vec![vec![7, 1]]);
        let change = at(ScreenReason::ClassChange);
        assert_eq!(change.len(), 20);
        assert!(change.iter().all(|c| c[1] == 4 || c[1] == 5));
        assert_eq!(pick(0.0, 1).len(), 1 + 40);
        // Audit: 10 % of the 79 remaining confident cells, rounded up; reproducible, and only
        // from cells not chosen for another reason.
        let audited = pick(0.1, 0);
        let audit: Vec<usize> = audited.iter().filter(|(_, r)| *r == ScreenReason::Audit).map(|(k, _)| *k).collect();
        assert_eq!(audit.len(), 8);
        assert!(audit.iter().all(|&k| coords[k][1] != 4 && coords[k][1] != 5 && coords[k] != [7, 1]));
        assert_eq!(audited, pick(0.1, 0));
        assert_ne!(
            audit,
            Screen { audit: 0.1, band: 0 }
                .select(&[10, 10], &coords, &v, &keys, 8)
                .iter()
                .filter(|(_, r)| *r == ScreenReason::Audit)
                .map(|(k, _)| *k)
                .collect::<Vec<_>>()
        );
        // A cell without a verdict (refused) is unconfident; everything audited at 1.
        let mut missing = v.clone();
        missing[0] = None;
        let all = Screen { audit: 1.0, band: 0 }.select(&[10, 10], &coords, &missing, &keys, 7);
        assert_eq!(all.len(), 100);
        assert_eq!(all[0], (0, ScreenReason::Unconfident));
    }
}
