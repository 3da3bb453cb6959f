//! The Monte Carlo evaluator: one ensemble per point (fixed, or sequential where the spec has
//! `adaptive`), its metrics normalized by the linear benchmark ([`super`]).

use super::EvaluateError;
use crate::evaluate::{Evaluated, Evaluator, Failure};
use crate::ensemble::{EnsembleError, Progress};
use crate::results::rows;
use crate::sweep_spec::{Plan, PlannedPoint};

pub struct MonteCarlo;

impl Evaluator for MonteCarlo {
    fn evaluate(&self, plan: &Plan, point: &PlannedPoint, progress: &dyn Progress) -> Result<Evaluated, Failure> {
        let r = match super::evaluate(&point.config, &plan.settings, plan.seed, progress) {
            Ok(r) => r,
            Err(EvaluateError::Ensemble(EnsembleError::Cancelled)) => return Err(Failure::Cancelled),
            Err(e) => return Err(Failure::Point(e.to_string())),
        };
        let row = rows::point_rows(plan, &[(point, &r)]).map_err(Failure::Io)?;
        let summary = match &r.sequential {
            Some(o) => format!(
                "{} after {} of {} realizations ({})",
                r.curvature.class.name(),
                r.stats.realizations,
                o.cap,
                o.reason.name()
            ),
            None => r.curvature.class.name().to_string(),
        };
        Ok(Evaluated { row, summary, sequential: r.sequential.map(|o| (r.stats.realizations, o)) })
    }

    fn realizations_per_point(&self, plan: &Plan) -> u64 {
        plan.settings.realizations
    }
}
