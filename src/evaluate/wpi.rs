//! The WPI evaluator (`ipva wpi SPEC`, fig. 3.3a along eta, fig. 3.7a in the (d, xi_e)
//! plane): the sign of ∂²p/∂φ_f² from the most probable path (ch. 3.2.2–3.2.3, eq. 3.17–3.25)
//! with the plan's `[wpi]` settings. Fig. 3.2's loop starts every point from its neighbour's
//! converged path, so the points are evaluated a line at a time — a line is the points that
//! differ only in the last axis, in its order — and the lines of a shard run in parallel. The
//! shards of a WPI plan hold whole lines ([`line_shards`]), so every value is the same for
//! any thread count, shard count or resume.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::ops::Range;

use rayon::prelude::*;

use super::{Evaluated, Evaluator, Failure};
use crate::detect::wpi::{WpiError, WpiPoint, class_of, scan_sets};
use crate::ensemble::Progress;
use crate::results::rows;
use crate::sweep_spec::{Plan, PlannedPoint};

/// The stage name of a sweep's WPI detector run (`ipva wpi SPEC`): its shards are under
/// `DIR/shards/wpi/`.
pub const STAGE: &str = "wpi";

pub struct Wpi;

/// The line a point sits on: its grid position without the last axis.
fn line_of(plan: &Plan, p: &PlannedPoint) -> Vec<usize> {
    let last = plan.axes.len().saturating_sub(1);
    p.coords.get(..last).map(<[usize]>::to_vec).unwrap_or_default()
}

/// Shards of whole lines for `plan`'s points (in grid order, where a line's points are
/// consecutive), `lines_per_shard` lines each. A shard's lines run in parallel and its points
/// are checkpointed when they are done, so a few lines per core keep the cores busy (lines
/// differ in cost) while an interrupted run loses at most one shard's work.
pub fn line_shards(plan: &Plan, lines_per_shard: usize) -> Vec<Range<usize>> {
    let mut starts: Vec<usize> = Vec::new();
    let mut previous: Option<Vec<usize>> = None;
    for (i, p) in plan.points.iter().enumerate() {
        let line = line_of(plan, p);
        if previous.as_ref() != Some(&line) {
            starts.push(i);
            previous = Some(line);
        }
    }
    starts.push(plan.points.len());
    let per_shard = lines_per_shard.max(1);
    let bounds: Vec<usize> = starts.iter().step_by(per_shard).copied().chain([plan.points.len()]).collect();
    let mut shards: Vec<Range<usize>> = bounds.windows(2).map(|w| w[0]..w[1]).filter(|r| !r.is_empty()).collect();
    if shards.is_empty() {
        shards.push(0..0);
    }
    shards
}

/// The plan's `[wpi]` settings at a point: `horizon_s` in the point's physical time scale.
fn settings_at(plan: &Plan, point: &PlannedPoint) -> Result<crate::detect::wpi::WpiSettings, WpiError> {
    plan.wpi.for_table(point.config.table.map(|t| t.omega_0()))
}

/// One point's row: the detector's answer, or the reason it has none (still a row: a
/// point where the continuation fails is a result, not a failed shard).
fn row(plan: &Plan, point: &PlannedPoint, result: &Result<WpiPoint, WpiError>) -> Result<Evaluated, Failure> {
    let row = rows::wpi_row(plan, point, result).map_err(|e| Failure::Io(e.into()))?;
    let summary = match result {
        Ok(r) if r.kept => format!("{} (wpi sign {:+}, beta {:.3})", class_of(r.sign), r.sign, r.beta),
        Ok(r) => format!("sign {:+} dropped by the beta filter (beta {:.3})", r.sign, r.beta),
        Err(e) => format!("not converged: {e}"),
    };
    Ok(Evaluated { row, summary, sequential: None })
}

impl Evaluator for Wpi {
    /// A point on its own: a line of one (the grid path evaluates whole lines).
    fn evaluate(&self, plan: &Plan, point: &PlannedPoint, _progress: &dyn Progress) -> Result<Evaluated, Failure> {
        let result = match settings_at(plan, point)
            .and_then(|settings| scan_sets(std::slice::from_ref(&point.config.params), &settings))
        {
            Ok(mut r) => r.pop().unwrap_or_else(|| Err(WpiError::Unsupported("no point to continue".into()))),
            Err(e) => Err(e),
        };
        row(plan, point, &result)
    }

    fn evaluate_lines(
        &self,
        plan: &Plan,
        points: &[PlannedPoint],
        todo: &[&PlannedPoint],
        _progress: &dyn Progress,
    ) -> Option<HashMap<usize, Result<Evaluated, Failure>>> {
        let wanted: BTreeSet<Vec<usize>> = todo.iter().map(|p| line_of(plan, p)).collect();
        let mut lines: BTreeMap<Vec<usize>, Vec<&PlannedPoint>> = BTreeMap::new();
        for p in points.iter().filter(|p| wanted.contains(&line_of(plan, p))) {
            lines.entry(line_of(plan, p)).or_default().push(p);
        }
        let last = plan.axes.len().saturating_sub(1);
        let lines: Vec<Vec<&PlannedPoint>> = lines
            .into_values()
            .map(|mut line| {
                line.sort_by_key(|p| p.coords.get(last).copied().unwrap_or(0));
                line
            })
            .collect();
        let todo: BTreeSet<usize> = todo.iter().map(|p| p.index).collect();
        let out = lines
            .par_iter()
            .flat_map_iter(|line| {
                let sets: Vec<_> = line.iter().map(|p| p.config.params.clone()).collect();
                // A line whose first solution fails gives that error at each of its points.
                let results = settings_at(plan, line[0])
                    .and_then(|settings| scan_sets(&sets, &settings))
                    .unwrap_or_else(|e| vec![Err(e); line.len()]);
                line.iter().zip(results).map(|(p, r)| (p.index, row(plan, p, &r))).collect::<Vec<_>>()
            })
            .filter(|(index, _)| todo.contains(index))
            .collect();
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_shards_hold_whole_lines() {
        let text = "name = \"w\"\nmodel = \"quarter-car\"\n[fixed]\ntable = \"table-3.2\"\nroad_class = \"C\"\nV = 31.3\n[[axis]]\nkey = \"d\"\nvalues = [0.02, 0.03, 0.04]\n[[axis]]\nkey = \"eta\"\nvalues = [0.5, 0.7]\n";
        let plan = Plan::from_text("w.toml", text).unwrap();
        // Three lines of two points (eta is the last axis).
        assert_eq!(line_shards(&plan, 2), vec![0..4, 4..6]);
        assert_eq!(line_shards(&plan, 1), vec![0..2, 2..4, 4..6]);
        assert_eq!(line_shards(&plan, 8), vec![0..6]);
    }
}
