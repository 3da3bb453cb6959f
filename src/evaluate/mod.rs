//! Evaluators: the ways to turn one planned point into its row — a fixed or sequential Monte
//! Carlo ensemble ([`monte_carlo`]), the moment method ([`moments`]), the averaged pendulum
//! dynamics ([`averaged`]) or the WPI detector ([`wpi`], a line of points at a time). The executor
//! ([`crate::execute`]) owns shards, checkpoints, resume and progress for all of them and asks an
//! evaluator for one point at a time, so a new way to classify points is one `impl` here.

mod averaged;
mod moments;
pub mod monte_carlo;
pub mod wpi;

use std::collections::HashMap;

use crate::ensemble::Progress;
use crate::ensemble::sequential::Outcome;
use crate::io::table::Table;
use crate::sweep_spec::{Evaluation, Plan, PlannedPoint};

/// One way to evaluate the points of a plan.
pub trait Evaluator: Sync {
    /// Evaluate one point into its row of the points table.
    fn evaluate(&self, plan: &Plan, point: &PlannedPoint, progress: &dyn Progress) -> Result<Evaluated, Failure>;

    /// Evaluate the points `todo` of a shard together with those they depend on among
    /// `points` (the whole shard), where a point's value depends on its neighbours' (WPI's
    /// continuation along a line): every point of `todo`, by index. `None`: each point is
    /// independent, and the executor asks [`Evaluator::evaluate`] one at a time.
    fn evaluate_lines(
        &self,
        _plan: &Plan,
        _points: &[PlannedPoint],
        _todo: &[&PlannedPoint],
        _progress: &dyn Progress,
    ) -> Option<HashMap<usize, Result<Evaluated, Failure>>> {
        None
    }

    /// The realizations one point costs at most (the progress bar's unit); 0 for detectors.
    fn realizations_per_point(&self, _plan: &Plan) -> u64 {
        0
    }
}

/// A point's row, with what the log says of it.
pub struct Evaluated {
    pub row: Table,
    /// The class, e.g. `bimodal` or `monomodal (moments)`.
    pub summary: String,
    /// Realizations used and how a sequential ensemble stopped.
    pub sequential: Option<(u64, Outcome)>,
}

/// Why a point has no row.
pub enum Failure {
    /// A stop was requested (SIGTERM, SIGINT) while the point ran.
    Cancelled,
    /// The point cannot be evaluated; the others can.
    Point(String),
    /// Writing or reading failed.
    Io(crate::io::Cause),
}

/// The evaluator of a plan's `[method]`.
pub fn for_plan(plan: &Plan) -> Box<dyn Evaluator> {
    match plan.method.evaluation {
        Evaluation::MonteCarlo => Box::new(monte_carlo::MonteCarlo),
        Evaluation::Moments { param, reference } => Box::new(moments::MomentMethod { param, reference }),
        Evaluation::Averaged => Box::new(averaged::Averaged),
        Evaluation::Wpi => Box::new(wpi::Wpi),
    }
}
