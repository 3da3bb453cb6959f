//! The averaged-dynamics evaluator (`[method] kind = "averaged"`): the slow pendulum angle's
//! one-dimensional Fokker–Planck equation from stochastic averaging ([`crate::detect::averaged`],
//! `docs/averaged.md`), no Monte Carlo. Each row says whether the detector is `confident`;
//! in the screen stage of a pruned sweep a point the reduction refuses is a row that is not.

use super::{Evaluated, Evaluator, Failure};
use crate::detect::averaged::{self, AveragedSettings, Horizon};
use crate::ensemble::Progress;
use crate::results::rows;
use crate::sweep_spec::{Plan, PlannedPoint};

pub struct Averaged;

impl Evaluator for Averaged {
    fn evaluate(&self, plan: &Plan, point: &PlannedPoint, _progress: &dyn Progress) -> Result<Evaluated, Failure> {
        let horizon = Horizon::of(&plan.settings);
        let (r, refusal) = match averaged::predict(&point.config.params, &horizon, &AveragedSettings::default()) {
            Ok(r) => (r, None),
            // A screen sends the points the reduction refuses to Monte Carlo; the boundary
            // strategy's detector start refines around them.
            Err(e)
                if matches!(
                    plan.stage.as_deref(),
                    Some(crate::results::SCREEN_STAGE | crate::results::DETECTOR_STAGE)
                ) =>
            {
                (averaged::AveragedPrediction::refused(), Some(e))
            }
            Err(e) => return Err(Failure::Point(format!("averaged pendulum dynamics: {e}"))),
        };
        let row = rows::averaged_rows(plan, &[(point, &r)]).map_err(|e| Failure::Io(e.into()))?;
        let summary = match refusal {
            Some(e) => format!("refused (averaged): {e}; Monte Carlo decides"),
            None if r.confident => format!("{} (averaged)", r.class.name()),
            None => "not confident (averaged)".into(),
        };
        Ok(Evaluated { row, summary, sequential: None })
    }
}
