//! Axes and their Cartesian product: the grid of points of a sweep.
//!
//! An axis sweeps one key (a model parameter such as `eta`, `xi_e`, `d`, or a physical key
//! such as `V`, `road_class`, `table`, `R_l`) over a list, a linear range or a log range.
//! A *derived* axis sweeps a key as a fraction of a per-point value, as ch. 3.4 sweeps
//! xi_e / xi_e,bif:
//!
//! - `fraction_of = "xi_e_max"`: the generator's xi_e,max from the point's physical table
//!   (ch. 3.4.1), so `values = [0.5]` means xi_e = 0.5 xi_e,max;
//! - `fraction_of = "NAME"` with a `[reference.NAME]` table `{ by, at, values }`: a value
//!   interpolated piecewise linearly in the point's resolved parameter `by` (e.g. a
//!   bifurcation value xi_e,bif(d) read off a previous sweep); outside `at` is an error.
//!
//! Points are ordered row-major: the first axis varies slowest. A point's identity is its key
//! (`PointConfig::key`, a hash of its resolved values), never its position, so adding a value
//! to an axis leaves every existing point's random streams and results unchanged.

use crate::model::{ModelKind, ParamError, PointConfig, Value};

/// A per-point value a derived axis is a fraction of.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// xi_e,max of the generator, from the point's physical table.
    XiEMax,
    /// A table `values` over `at` of the resolved parameter `by`, interpolated linearly.
    Table { name: String, by: String, at: Vec<f64>, values: Vec<f64> },
}

impl Reference {
    /// The reference value at a resolved point.
    pub fn value(&self, point: &PointConfig) -> Result<f64, String> {
        match self {
            Reference::XiEMax => {
                point.xi_e_max().ok_or_else(|| "xi_e_max needs a physical table with a generator".to_string())
            }
            Reference::Table { name, by, at, values } => {
                point.params.spec(by).map_err(|e| e.to_string())?;
                let x = point.params.get(by);
                interpolate(at, values, x).ok_or_else(|| {
                    format!(
                        "reference `{name}` is given for {by} in [{}, {}], but this point has {by} = {x}",
                        at[0],
                        at[at.len() - 1]
                    )
                })
            }
        }
    }
}

/// Piecewise-linear interpolation on increasing `at`; `None` outside.
fn interpolate(at: &[f64], values: &[f64], x: f64) -> Option<f64> {
    let i = at.iter().position(|&a| a >= x)?;
    if at[i] == x {
        return Some(values[i]);
    }
    if i == 0 {
        return None;
    }
    let t = (x - at[i - 1]) / (at[i] - at[i - 1]);
    Some(values[i - 1] + t * (values[i] - values[i - 1]))
}

/// One swept key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<Value>,
    /// For a derived axis, what the values are fractions of.
    pub fraction_of: Option<Reference>,
}

impl Axis {
    /// The Parquet column holding this axis's swept values: the key itself, or
    /// `<key>_fraction` for a derived axis (the key's column then holds the resolved value).
    pub fn column(&self) -> String {
        match self.fraction_of {
            Some(_) => format!("{}_fraction", self.key),
            None => value_column(&self.key).to_string(),
        }
    }
}

/// The Parquet column that holds a key's resolved value: the parameter's own name, or for
/// the physical keys a name with its unit (DuckDB folds case, so `V` would clash with `v`).
pub fn value_column(key: &str) -> &str {
    match key {
        "V" => "speed_m_s",
        "R_l" => "load_resistance_ohm",
        "table" => "physical_table",
        other => other,
    }
}

/// `num` values from `start` to `stop` inclusive, evenly spaced.
///
/// Where the spec's start and stop are decimals and the step is one too (0.005 to 0.08 in 4
/// values: step 0.025), value i is start + i·step computed in decimal and then rounded once
/// to the nearest f64, so that `xi_e = 0.055` in a query finds the row the spec meant
/// (a binary start + i·(stop − start)/(num − 1) gives 0.05499999999999999). Otherwise (a
/// step like 1/3) the binary formula, with `stop` exact.
pub fn linear(start: f64, stop: f64, num: usize) -> Vec<f64> {
    if num >= 2
        && let Some(values) = decimal_linear(start, stop, num)
    {
        return values;
    }
    match num {
        0 => Vec::new(),
        1 => vec![start],
        _ => (0..num)
            .map(|i| if i == num - 1 { stop } else { start + (stop - start) * i as f64 / (num - 1) as f64 })
            .collect(),
    }
}

/// The most fraction digits a decimal grid may need (beyond that, the binary formula).
const MAX_DECIMALS: u32 = 15;

/// The decimal grid of [`linear`], if start, stop and the step are all whole multiples of
/// 10^−k for some k ≤ [`MAX_DECIMALS`].
fn decimal_linear(start: f64, stop: f64, num: usize) -> Option<Vec<f64>> {
    let (a, ka) = decimal(start)?;
    let (b, kb) = decimal(stop)?;
    let gaps = i128::try_from(num - 1).ok()?;
    for k in ka.max(kb)..=MAX_DECIMALS {
        let a = a.checked_mul(10i128.checked_pow(k - ka)?)?;
        let b = b.checked_mul(10i128.checked_pow(k - kb)?)?;
        let span = b.checked_sub(a)?;
        if span % gaps != 0 {
            continue;
        }
        let step = span / gaps;
        return (0..gaps + 1)
            .map(|i| {
                let units = a.checked_add(step.checked_mul(i)?)?;
                format!("{units}e-{k}").parse::<f64>().ok()
            })
            .collect();
    }
    None
}

/// `x` as an integer count of 10^−k (k the digits after the point of its shortest decimal
/// form, which is how the spec wrote it), if that fits.
fn decimal(x: f64) -> Option<(i128, u32)> {
    // Rust's `Display` of an f64 is the shortest decimal that reads back as the same f64,
    // and never uses an exponent.
    let text = format!("{x}");
    let (whole, fraction) = text.split_once('.').unwrap_or((&text, ""));
    let k = u32::try_from(fraction.len()).ok()?;
    if k > MAX_DECIMALS || whole.trim_start_matches('-').len() > 20 {
        return None;
    }
    format!("{whole}{fraction}").parse::<i128>().ok().map(|units| (units, k))
}

/// `num` values from `start` to `stop` inclusive, evenly spaced in the logarithm.
pub fn log(start: f64, stop: f64, num: usize) -> Vec<f64> {
    let (a, b) = (start.ln(), stop.ln());
    linear(a, b, num)
        .into_iter()
        .enumerate()
        .map(|(i, x)| match i {
            0 => start,
            _ if i == num - 1 => stop,
            _ => x.exp(),
        })
        .collect()
}

/// Every combination of indices into axes of the given lengths, first axis slowest.
pub fn product(lengths: &[usize]) -> Vec<Vec<usize>> {
    let total: usize = lengths.iter().product();
    (0..total)
        .map(|mut flat| {
            let mut coords = vec![0; lengths.len()];
            for (c, len) in coords.iter_mut().zip(lengths).rev() {
                *c = flat % len;
                flat /= len;
            }
            coords
        })
        .collect()
}

/// Why a grid point cannot be resolved: the key at fault and the message.
#[derive(Debug, Clone, PartialEq)]
pub struct PointError {
    pub key: String,
    pub message: String,
    /// The key itself is unknown (rather than its value refused).
    pub unknown_key: bool,
}

impl From<ParamError> for PointError {
    fn from(e: ParamError) -> Self {
        let key = match &e {
            ParamError::Unknown { key, .. } | ParamError::OutOfRange { key, .. } | ParamError::Invalid { key, .. } => {
                key.clone()
            }
        };
        PointError { key, unknown_key: matches!(e, ParamError::Unknown { .. }), message: e.to_string() }
    }
}

/// One grid point: its indices, the swept values (by axis column) and the resolved point.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPoint {
    pub coords: Vec<usize>,
    pub swept: Vec<(String, Value)>,
    pub config: PointConfig,
}

/// Resolve the point at `coords`: fixed values, then plain axes, then derived axes.
pub fn resolve(
    kind: ModelKind,
    fixed: &[(String, Value)],
    axes: &[Axis],
    coords: &[usize],
) -> Result<GridPoint, PointError> {
    let mut assignments = fixed.to_vec();
    let mut swept = Vec::new();
    for (axis, &c) in axes.iter().zip(coords) {
        swept.push((axis.column(), axis.values[c].clone()));
        if axis.fraction_of.is_none() {
            assignments.push((axis.key.clone(), axis.values[c].clone()));
        }
    }
    let mut config = PointConfig::resolve(kind, &assignments)?;
    for (axis, &c) in axes.iter().zip(coords) {
        let Some(reference) = &axis.fraction_of else {
            continue;
        };
        let base = reference.value(&config).map_err(|message| PointError {
            key: axis.key.clone(),
            message,
            unknown_key: false,
        })?;
        let Value::Number(fraction) = axis.values[c] else {
            return Err(PointError {
                key: axis.key.clone(),
                message: "a derived axis needs numbers (fractions)".into(),
                unknown_key: false,
            });
        };
        assignments.push((axis.key.clone(), Value::Number(fraction * base)));
        config = PointConfig::resolve(kind, &assignments)?;
    }
    Ok(GridPoint { coords: coords.to_vec(), swept, config })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_hit_both_ends() {
        assert_eq!(linear(0.0, 1.0, 3), vec![0.0, 0.5, 1.0]);
        let l = log(0.01, 1.0, 3);
        assert_eq!((l[0], l[2]), (0.01, 1.0));
        assert!((l[1] - 0.1).abs() < 1e-15);
        assert!(linear(0.0, 1.0, 0).is_empty());
    }

    #[test]
    fn decimal_ranges_give_the_decimals_the_spec_meant() {
        // The binary formula gives 0.05499999999999999 for the third value.
        assert_eq!(linear(0.005, 0.08, 4), vec![0.005, 0.03, 0.055, 0.08]);
        assert_eq!(linear(0.01, 0.19, 10)[4], 0.09);
        assert_eq!(linear(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(linear(-0.3, 0.3, 3), vec![-0.3, 0.0, 0.3]);
        assert_eq!(linear(0.002, 0.06, 30)[14], 0.03);
        // No decimal step: the binary formula, both ends exact.
        let thirds = linear(0.0, 1.0, 4);
        assert_eq!((thirds[0], thirds[1], thirds[3]), (0.0, 1.0 / 3.0, 1.0));
        let odd = linear(0.005, 0.08, 30);
        assert_eq!((odd[0], odd[29]), (0.005, 0.08));
        assert!((odd[1] - (0.005 + 0.075 / 29.0)).abs() < 1e-17);
        // Digits beyond f64's reach fall back too.
        assert_eq!(linear(1e-20, 2e-20, 2), vec![1e-20, 2e-20]);
    }

    #[test]
    fn product_is_row_major() {
        assert_eq!(product(&[2, 3]), vec![vec![0, 0], vec![0, 1], vec![0, 2], vec![1, 0], vec![1, 1], vec![1, 2]]);
    }

    #[test]
    fn derived_axis_scales_by_xi_e_max_and_reference_tables() {
        let fixed = vec![("table".to_string(), Value::Text("table-3.3".into()))];
        let axes =
            vec![Axis { key: "xi_e".into(), values: vec![Value::Number(0.5)], fraction_of: Some(Reference::XiEMax) }];
        let p = resolve(ModelKind::QuarterCar, &fixed, &axes, &[0]).unwrap();
        let max = p.config.xi_e_max().unwrap();
        assert_eq!(p.config.params.get("xi_e"), 0.5 * max);
        assert_eq!(p.swept[0].0, "xi_e_fraction");

        let axes = vec![
            Axis { key: "d".into(), values: vec![Value::Number(0.2), Value::Number(0.5)], fraction_of: None },
            Axis {
                key: "xi_e".into(),
                values: vec![Value::Number(2.0)],
                fraction_of: Some(Reference::Table {
                    name: "bif".into(),
                    by: "d".into(),
                    at: vec![0.1, 0.3],
                    values: vec![0.01, 0.03],
                }),
            },
        ];
        let p = resolve(ModelKind::QuarterCar, &[], &axes, &[0, 0]).unwrap();
        assert!((p.config.params.get("xi_e") - 0.04).abs() < 1e-12);
        let err = resolve(ModelKind::QuarterCar, &[], &axes, &[1, 0]).unwrap_err();
        assert!(err.key == "xi_e" && err.message.contains("d in [0.1, 0.3]"), "{err:?}");
    }

    #[test]
    fn adding_an_axis_value_keeps_existing_keys() {
        let axis = |v: &[f64]| Axis {
            key: "eta".into(),
            values: v.iter().map(|x| Value::Number(*x)).collect(),
            fraction_of: None,
        };
        let small = resolve(ModelKind::QuarterCar, &[], &[axis(&[0.5, 0.9])], &[1]).unwrap();
        let big = resolve(ModelKind::QuarterCar, &[], &[axis(&[0.3, 0.5, 0.9])], &[2]).unwrap();
        assert_eq!(small.config.key(), big.config.key());
    }
}
