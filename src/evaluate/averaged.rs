//! The averaged-dynamics evaluator (`[method] kind = "averaged"`): the slow pendulum angle's
//! one-dimensional Fokker–Planck equation from stochastic averaging ([`crate::detect::averaged`],
//! `docs/averaged.md`), no Monte Carlo. Each row says whether the detector is `confident`.

use super::{Evaluated, Evaluator, Failure};
use crate::detect::averaged::{self, Horizon, Settings};
use crate::ensemble::Progress;
use crate::io::rows;
use crate::spec::{Plan, PlannedPoint};

pub struct Averaged;

impl Evaluator for Averaged {
    fn evaluate(&self, plan: &Plan, point: &PlannedPoint, _progress: &dyn Progress) -> Result<Evaluated, Failure> {
        let horizon = Horizon::of(&plan.settings);
        let r = averaged::predict(&point.config.params, &horizon, &Settings::default())
            .map_err(|e| Failure::Point(format!("averaged pendulum dynamics: {e}")))?;
        let row = rows::averaged_rows(plan, &[(point, &r)]).map_err(Failure::Io)?;
        let summary =
            if r.confident { format!("{} (averaged)", r.class.name()) } else { "not confident (averaged)".into() };
        Ok(Evaluated { row, summary, sequential: None })
    }
}
