//! The moment-method evaluator (`[method] kind = "moments"`): the Gaussian-closure moment
//! equations continued from a reference value (ch. 2.2.1, eq. 2.13–2.17), no Monte Carlo.

use super::{Evaluated, Evaluator, Failure};
use crate::detect::moments;
use crate::ensemble::Progress;
use crate::results::rows;
use crate::sweep_spec::{Plan, PlannedPoint};

pub struct MomentMethod {
    /// The parameter continued in, and its reference value (where the trivial branch is known).
    pub param: &'static str,
    pub reference: f64,
}

impl Evaluator for MomentMethod {
    fn evaluate(&self, plan: &Plan, point: &PlannedPoint, _progress: &dyn Progress) -> Result<Evaluated, Failure> {
        let (param, reference) = (self.param, self.reference);
        let r = moments::predict(&point.config.params, param, reference)
            .map_err(|e| Failure::Point(format!("moment method, continued in {param} from {reference}: {e}")))?;
        let row = rows::moment_rows(plan, &[(point, &r)]).map_err(|e| Failure::Io(e.into()))?;
        let summary = if r.bimodal { "bimodal (moments)" } else { "monomodal (moments)" };
        Ok(Evaluated { row, summary: summary.to_string(), sequential: None })
    }
}
