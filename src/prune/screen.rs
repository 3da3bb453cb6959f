//! `screen`: running and merging a screened sweep (`[prune] method = "screen"`, see
//! [`crate::sweep_spec::prune`]). The screen stage runs the averaged pendulum dynamics
//! (`detect::averaged`) on every cell (`shards/screen/`); from its verdicts the monte-carlo
//! stage runs the sweep's own ensemble — sequential where `[ensemble] adaptive` is set — on
//! the cells the detector is not confident about, near its predicted class changes, and on an
//! audit sample (`shards/monte-carlo/`). Both stages have the usual checkpoints, resumption and
//! bit-identity; a Monte Carlo cell is bit-identical to the same cell of the unscreened sweep.
//!
//! The merged `points.parquet` has a row per grid cell: `class_source` is `monte-carlo` or
//! `averaged` (a confident verdict, not audited, away from any predicted change — the detector
//! fills no other cell), beside the detector's own `averaged_class`, `averaged_confident` and
//! `averaged_curvature` for every cell and `screen_reason` for the Monte Carlo ones. The audit
//! ([`Audit`]) compares the detector with Monte Carlo on the audited cells: the measured error
//! of the filled cells on this map.

use std::collections::HashMap;
use std::path::Path;

use crate::arrow::array::{Array, BooleanArray, Float64Array, StringArray, UInt64Array};
use crate::arrow::record_batch::RecordBatch;

use super::cells;
use crate::io::table::{self, Table};
use crate::merge::{self, MergeError, Merged};
use crate::sweep::SweepError;
use crate::sweep_spec::prune::{CellVerdict, FROM_AVERAGED, SCREEN_STAGES, Screen, ScreenReason};
use crate::sweep_spec::{Evaluation, Method, Plan};

pub use crate::sweep_spec::prune::SCREEN_STAGES as STAGES;

/// The screen stage: the averaged detector on every cell.
fn screen_stage(plan: &Plan) -> Plan {
    let all: Vec<usize> = (0..plan.points.len()).collect();
    let method = Method { evaluation: Evaluation::Averaged, limit_curves: None };
    plan.stage_evaluated_by(SCREEN_STAGES[0], &all, method)
}

/// The screen's verdict on each grid cell (plan order), from the screen stage's rows.
struct Verdicts {
    class: Vec<Option<String>>,
    confident: Vec<bool>,
    curvature: Vec<f64>,
}

impl Verdicts {
    fn read(plan: &Plan, rows: &RecordBatch) -> Result<Verdicts, MergeError> {
        let keys = table::column::<UInt64Array>(rows, "key_u64")?;
        let class = table::strings(rows, "pdf_class")?;
        let confident = table::column::<BooleanArray>(rows, "confident")?;
        let curvature = table::column::<Float64Array>(rows, "curvature")?;
        let row_of: HashMap<u64, usize> = (0..rows.num_rows()).map(|r| (keys.value(r), r)).collect();
        let row: Vec<Option<usize>> = plan.points.iter().map(|p| row_of.get(&p.key).copied()).collect();
        Ok(Verdicts {
            class: row.iter().map(|r| r.map(|r| class[r].clone())).collect(),
            confident: row.iter().map(|r| r.is_some_and(|r| confident.value(r))).collect(),
            curvature: row.iter().map(|r| r.map_or(f64::NAN, |r| curvature.value(r))).collect(),
        })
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

/// The screen stage's rows as merged (with their units and the spec file they were run
/// from), the verdicts they hold, and the cells Monte Carlo runs on: what `run`, `stages`
/// and `merge` all start from.
struct Screened {
    rows: RecordBatch,
    units: String,
    spec_file: Option<String>,
    verdicts: Verdicts,
    chosen: Vec<(usize, ScreenReason)>,
}

impl Screened {
    fn read(plan: &Plan, screen: &Screen, dir: &Path) -> Result<Screened, MergeError> {
        let (rows, units, spec_file) = merge::collect(&screen_stage(plan), dir)?;
        let verdicts = Verdicts::read(plan, &rows)?;
        let chosen = selection(plan, screen, &verdicts);
        Ok(Screened { rows, units, spec_file, verdicts, chosen })
    }
}

/// The monte-carlo stage's plan.
fn monte_carlo_stage(plan: &Plan, chosen: &[(usize, ScreenReason)]) -> Plan {
    let indices: Vec<usize> = chosen.iter().map(|(k, _)| *k).collect();
    plan.stage(SCREEN_STAGES[1], &indices)
}

/// The stages whose points are known now: the screen, and the monte-carlo stage once the
/// screen can be merged.
pub fn stages(plan: &Plan, screen: &Screen) -> Vec<Plan> {
    let second = Screened::read(plan, screen, &plan.out_dir).ok().map(|s| monte_carlo_stage(plan, &s.chosen));
    std::iter::once(screen_stage(plan)).chain(second).collect()
}

/// Run a screened sweep to the end: screen, Monte Carlo where needed, merge.
pub fn run(plan: &Plan, screen: &Screen) -> anyhow::Result<Merged> {
    let first = screen_stage(plan);
    eprintln!("[ipva] {}: screen stage, the averaged detector on {} points", plan.name, plan.points.len());
    crate::sweep::run_all_shards(&first).map_err(SweepError::into_anyhow)?;
    let chosen = Screened::read(plan, screen, &plan.out_dir)?.chosen;
    let count = |r: ScreenReason| chosen.iter().filter(|(_, x)| *x == r).count();
    eprintln!(
        "[ipva] {}: monte-carlo stage, {} of {} points ({} not confident, {} near a predicted class change, {} audit); {} filled from the detector",
        plan.name,
        chosen.len(),
        plan.points.len(),
        count(ScreenReason::Unconfident),
        count(ScreenReason::ClassChange),
        count(ScreenReason::Audit),
        plan.points.len() - chosen.len()
    );
    crate::sweep::run_all_shards(&monte_carlo_stage(plan, &chosen)).map_err(SweepError::into_anyhow)?;
    let merged = super::merge_with(plan, &plan.out_dir)?;
    Ok(merged)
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

/// Merge both stages into one row per grid cell, and report the audit.
pub fn merge(plan: &Plan, screen: &Screen, dir: &Path) -> Result<Merged, MergeError> {
    let rerun = |e| super::unfinished(dir, e);
    let Screened { rows: screen_rows, units: screen_units, spec_file, verdicts, chosen } =
        Screened::read(plan, screen, dir).map_err(rerun)?;
    let second = monte_carlo_stage(plan, &chosen);
    let mut plan = plan.clone();
    if let Some(file) = spec_file {
        plan.source.file = file;
    }
    let mut reason: Vec<Option<&str>> = vec![None; plan.points.len()];
    for &(k, r) in &chosen {
        reason[k] = Some(r.name());
    }
    let mut extra = Table::default();
    extra.opt_text("averaged_class", verdicts.class.iter().map(|c| c.as_deref()));
    extra.bool("averaged_confident", verdicts.confident.iter().copied());
    extra.f64("averaged_curvature", "1/rad^3", verdicts.curvature.iter().copied());
    extra.opt_text("screen_reason", reason.iter().copied());
    let filled: Vec<&str> = verdicts.class.iter().map(|c| c.as_deref().unwrap_or("undetermined")).collect();
    let (all, units) = if second.points.is_empty() {
        // Nothing for Monte Carlo (audit = 0, the detector sure everywhere): the screen's rows.
        let none = vec![None; plan.points.len()];
        (cells::every_cell(&plan, &screen_rows, &none, &filled, FROM_AVERAGED, Some(extra))?, screen_units)
    } else {
        let (computed, units, _) = merge::collect(&second, dir).map_err(rerun)?;
        let rows = cells::computed_rows(&plan, &computed)?;
        (cells::every_cell(&plan, &computed, &rows, &filled, FROM_AVERAGED, Some(extra))?, units)
    };
    let audit = Audit::of(&all)?;
    eprintln!("[ipva] {}: {}", plan.name, audit.describe());
    merge::write_outputs(&plan, &all, units, dir)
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
    pub fn of(points: &RecordBatch) -> Result<Audit, MergeError> {
        let reason = table::column::<StringArray>(points, "screen_reason")?;
        let predicted = table::column::<StringArray>(points, "averaged_class")?;
        let class = table::strings(points, "pdf_class")?;
        let source = table::column::<StringArray>(points, "class_source")?;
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
