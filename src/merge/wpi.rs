//! `wpi_map.parquet`: the WPI stage's shards joined in point order, with the Monte Carlo class
//! of each point beside its WPI class where the sweep's `points.parquet` is there, and whether
//! they agree (a kept WPI sign and a determined Monte Carlo class; null otherwise).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{Result, io};
use crate::arrow::array::{ArrayRef, BooleanArray, Float64Array, StringArray};
use crate::arrow::datatypes::{DataType, Field, Schema};
use crate::arrow::record_batch::RecordBatch;
use crate::io::table;
use crate::results::ResultsDir;
use crate::sweep_spec::Plan;

/// What [`write_map`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub path: PathBuf,
    pub points: usize,
    pub converged: usize,
    pub kept: usize,
    /// Points with both a kept WPI sign and a Monte Carlo class other than undetermined, and
    /// how many of them agree.
    pub compared: usize,
    pub agree: usize,
    /// Whether the Monte Carlo results were there to compare with.
    pub monte_carlo: bool,
    /// Detector time over the converged points.
    pub seconds: f64,
}

/// Join the WPI stage `stage` of the sweep in `dir` into `dir/wpi_map.parquet`.
pub fn write_map(stage: &Plan, dir: &Path) -> Result<Summary> {
    let (rows, units, _) = super::collect(stage, dir)?;
    let results = ResultsDir::new(dir);
    let mc = match results.points().exists() {
        true => {
            let (batch, _) = table::read(&results.points()).map_err(io)?;
            Some(crate::results::rows::classes_by_key(&batch).map_err(io)?)
        }
        false => None,
    };
    let keys = table::column::<crate::arrow::array::UInt64Array>(&rows, "key_u64").map_err(io)?;
    let wpi_class = table::strings(&rows, "wpi_class").map_err(io)?;
    let kept = table::column::<BooleanArray>(&rows, "kept").map_err(io)?;
    let converged = table::column::<BooleanArray>(&rows, "converged").map_err(io)?;
    let seconds = table::column::<Float64Array>(&rows, "seconds").map_err(io)?;
    let n = rows.num_rows();
    let count = |a: &BooleanArray| (0..n).filter(|&i| a.value(i)).count();
    let mut summary = Summary {
        path: results.wpi_map(),
        points: n,
        converged: count(converged),
        kept: count(kept),
        compared: 0,
        agree: 0,
        monte_carlo: mc.is_some(),
        seconds: (0..n).filter(|&i| converged.value(i)).map(|i| seconds.value(i)).sum(),
    };
    let mut fields: Vec<Field> = rows.schema().fields().iter().map(|f| f.as_ref().clone()).collect();
    let mut columns: Vec<ArrayRef> = rows.columns().to_vec();
    let mut units: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&units).map_err(|e| io(format!("the WPI shards' units: {e}")))?;
    if let Some(mc) = &mc {
        let class: Vec<Option<&str>> = (0..n).map(|i| mc.get(&keys.value(i)).map(String::as_str)).collect();
        let agrees: Vec<Option<bool>> = (0..n)
            .map(|i| {
                let wpi = wpi_class.get(i).filter(|c| !c.is_empty() && kept.value(i))?;
                let c = class[i].filter(|c| *c != "undetermined")?;
                Some(wpi.as_str() == c)
            })
            .collect();
        summary.compared = agrees.iter().flatten().count();
        summary.agree = agrees.iter().flatten().filter(|a| **a).count();
        fields.push(Field::new("mc_class", DataType::Utf8, true));
        columns.push(Arc::new(StringArray::from(class)));
        fields.push(Field::new("agrees", DataType::Boolean, true));
        columns.push(Arc::new(BooleanArray::from(agrees)));
        units.insert("mc_class".into(), "".into());
        units.insert("agrees".into(), "".into());
    }
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).map_err(io)?;
    let mut meta = crate::results::rows::meta(stage, "wpi_map", None, serde_json::Value::Object(units).to_string());
    let s = &stage.wpi;
    meta.insert(
        "ipva.wpi".into(),
        serde_json::json!({
            "bc": s.boundary.name(), "tau_f": s.horizon, "step": s.step, "shrink": s.shrink,
            "sigma": s.sigma, "beta_ub": s.beta_ub, "perturbed": s.perturbed, "perturbation": s.perturbation,
        })
        .to_string(),
    );
    table::write(&summary.path, &batch, &meta).map_err(io)?;
    Ok(summary)
}
