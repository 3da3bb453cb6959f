//! What a points file's metadata says of the sweep that made it, read in one place (the
//! writer is [`super::rows::meta`]): its axes with their spacing and what a derived axis is a
//! fraction of, the spec's description, its hash and provenance. `ipva plot` and
//! `ipva report` read this instead of parsing the stored spec themselves.

use crate::io::Meta;
use crate::sweep_spec::{Source, SweepSpec};

/// One swept axis as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredAxis {
    /// The Parquet column of the swept values.
    pub column: String,
    /// Given as a `log` range in the spec (plots draw it on a log scale).
    pub log: bool,
    /// For a derived axis, the name of what its values are fractions of.
    pub fraction_of: Option<String>,
}

/// The sweep behind a points file.
#[derive(Debug, Clone)]
pub struct StoredSweep {
    pub axes: Vec<StoredAxis>,
    /// The spec's `description`, where it has one.
    pub description: Option<String>,
}

impl StoredSweep {
    /// From a points file's metadata. `ipva.axes` is required; a file without a readable
    /// `ipva.spec` (not written by ipva) has its log axes recognised from `values` instead,
    /// which the caller passes per axis.
    pub fn read(meta: &Meta, values: impl Fn(&str) -> Option<Vec<f64>>) -> Result<StoredSweep, String> {
        let columns: Vec<String> = match meta.get("ipva.axes") {
            Some(text) => serde_json::from_str(text).map_err(|e| format!("metadata ipva.axes: {e}"))?,
            None => return Err("not an ipva points file (metadata `ipva.axes` missing)".into()),
        };
        let spec: Option<SweepSpec> =
            meta.get("ipva.spec").and_then(|text| Source { file: "ipva.spec".into(), text: text.clone() }.parse().ok());
        let axes = columns
            .into_iter()
            .enumerate()
            .map(|(a, column)| {
                let given = spec.as_ref().and_then(|s| s.axis.get(a)).map(|s| s.get_ref());
                let log = match given {
                    Some(axis) => axis.log.is_some(),
                    None => values(&column).is_some_and(|v| looks_logarithmic(&v)),
                };
                let fraction_of = given.and_then(|s| s.fraction_of.as_ref()).map(|f| f.get_ref().clone());
                StoredAxis { column, log, fraction_of }
            })
            .collect();
        Ok(StoredSweep { axes, description: spec.and_then(|s| s.description) })
    }
}

/// Values evenly spaced in the logarithm rather than linearly (for files without a spec).
fn looks_logarithmic(values: &[f64]) -> bool {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v.dedup();
    if v.len() < 3 || v[0] <= 0.0 {
        return false;
    }
    let even = |w: &[f64]| {
        let steps: Vec<f64> = w.windows(2).map(|p| p[1] - p[0]).collect();
        let mean = steps.iter().sum::<f64>() / steps.len() as f64;
        steps.iter().all(|s| (s - mean).abs() <= 1e-6 * mean.abs())
    };
    let logs: Vec<f64> = v.iter().map(|x| x.ln()).collect();
    even(&logs) && !even(&v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_spacing_is_recognised() {
        assert!(looks_logarithmic(&crate::grid::log(0.02, 0.2, 4)));
        assert!(!looks_logarithmic(&crate::grid::linear(0.02, 0.08, 4)));
        assert!(!looks_logarithmic(&[0.1, 0.2]));
    }

    #[test]
    fn axes_come_from_the_stored_spec() {
        let spec = "name = \"s\"\nmodel = \"sdof\"\ndescription = \"two axes\"\n[[axis]]\nkey = \"eta\"\nlog = { start = 0.1, stop = 1.0, num = 3 }\n[[axis]]\nkey = \"d\"\nvalues = [0.1, 0.2]\n";
        let mut meta = Meta::new();
        meta.insert("ipva.axes".into(), "[\"eta\",\"d\"]".into());
        meta.insert("ipva.spec".into(), spec.into());
        let s = StoredSweep::read(&meta, |_| None).unwrap();
        assert_eq!(s.axes.iter().map(|a| a.log).collect::<Vec<_>>(), vec![true, false]);
        assert_eq!(s.description.as_deref(), Some("two axes"));
        meta.remove("ipva.axes");
        assert!(StoredSweep::read(&meta, |_| None).unwrap_err().contains("ipva.axes"));
    }
}
