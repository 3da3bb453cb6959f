//! The axes of a spec: each `[[axis]]` table resolved to its values (a list, a linear or a
//! log range), checked, and its reference for a derived axis.

use super::plan::values_span;
use super::{AxisSpec, Source, SpecError, SweepSpec, bounds};
use crate::grid::{self, Axis, Reference};
use crate::model::Value;

/// The axes of `spec`, in order.
pub(super) fn resolve(src: &Source, spec: &SweepSpec) -> Result<Vec<Axis>, SpecError> {
    let mut out: Vec<Axis> = Vec::new();
    for spanned in &spec.axis {
        let a: &AxisSpec = spanned.get_ref();
        let key = a.key.get_ref().clone();
        let err = |message: String| src.error(values_span(a), &key, message);
        if out.iter().any(|b| b.key == key) {
            return Err(src.error(a.key.span(), &key, "swept by two axes; allowed: one axis per key"));
        }
        if spec.fixed.contains_key(&key) {
            return Err(src.error(a.key.span(), &key, "both fixed and swept; allowed: one of [fixed] or [[axis]]"));
        }
        let values: Vec<Value> = match (&a.values, &a.linear, &a.log) {
            (Some(v), None, None) => v.get_ref().iter().map(|v| v.to_value()).collect(),
            (None, Some(r), None) => {
                let r = r.get_ref();
                bounds::check_range(r).map_err(err)?;
                grid::linear(r.start, r.stop, r.num as usize).into_iter().map(Value::Number).collect()
            }
            (None, None, Some(r)) => {
                let r = r.get_ref();
                bounds::check_range(r).map_err(err)?;
                if !(r.start > 0.0 && r.stop > 0.0) {
                    return Err(err(format!(
                        "log range from {} to {}: allowed: start > 0 and stop > 0",
                        r.start, r.stop
                    )));
                }
                grid::log(r.start, r.stop, r.num as usize).into_iter().map(Value::Number).collect()
            }
            _ => {
                return Err(err(
                    "give exactly one of values = [...], linear = { start, stop, num }, log = { start, stop, num }"
                        .into(),
                ));
            }
        };
        if values.is_empty() {
            return Err(err("empty axis; allowed: at least one value (values = [..] non-empty, num >= 1)".into()));
        }
        if let Some(bad) = values.iter().find_map(|v| match v {
            Value::Number(x) if !x.is_finite() => Some(*x),
            _ => None,
        }) {
            return Err(err(format!("value {bad}: allowed: finite numbers")));
        }
        let fraction_of = match &a.fraction_of {
            None => None,
            Some(name) => Some(reference(src, spec, name)?),
        };
        out.push(Axis { key, values, fraction_of });
    }
    Ok(out)
}

fn reference(src: &Source, spec: &SweepSpec, name: &toml::Spanned<String>) -> Result<Reference, SpecError> {
    let n = name.get_ref();
    if n == "xi_e_max" {
        return Ok(Reference::XiEMax);
    }
    let Some(table) = spec.reference.get(n) else {
        let mut allowed = vec!["xi_e_max".to_string()];
        allowed.extend(spec.reference.keys().map(|k| format!("{k} (from [reference.{k}])")));
        return Err(src.error(
            name.span(),
            "fraction_of",
            format!("unknown reference {n:?}; allowed: {}", allowed.join(", ")),
        ));
    };
    let r = table.get_ref();
    let increasing = r.at.windows(2).all(|w| w[0] < w[1]);
    if r.at.is_empty() || r.at.len() != r.values.len() || !increasing {
        return Err(src.error(
            table.span(),
            &format!("reference.{n}"),
            "`at` and `values` must have the same non-zero length, with `at` strictly increasing",
        ));
    }
    Ok(Reference::Table { name: n.clone(), by: r.by.clone(), at: r.at.clone(), values: r.values.clone() })
}
