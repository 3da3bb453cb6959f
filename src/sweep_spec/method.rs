//! `[method]`: how a sweep's points are evaluated — by Monte Carlo (the default) or by the
//! moment-equation detector (ch. 2.2.1, 4.3.1) — and whether the moment method's limit-point
//! curves (eq. 2.17) are traced in the plane of a 2-D sweep and drawn on its map.
//!
//! ```toml
//! [method]
//! kind = "moments"            # or "monte-carlo", or "averaged" (detect::averaged)
//! reference = { eta = 0.3 }   # a monomodal value of one parameter (kind = "moments")
//! limit_curves = true         # default: true for kind = "moments", false otherwise
//! curve_step = 0.01           # arc-length step of the curves, as a fraction of the box
//! ```

use std::collections::BTreeMap;
use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;

use super::{Source, SpecError};
use crate::grid::Axis;
use crate::model::{ModelKind, Value, params};

/// `[method]`, as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodSpec {
    pub kind: Option<Spanned<String>>,
    pub reference: Option<Spanned<BTreeMap<String, f64>>>,
    pub limit_curves: Option<Spanned<bool>>,
    pub curve_step: Option<Spanned<f64>>,
}

/// How each point is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Evaluation {
    /// The Monte Carlo ensemble (`[ensemble]`), with the PDF's curvature class.
    MonteCarlo,
    /// The moment method's verdict (`detect::moments::predict`): the trivial branch φ0 = 0
    /// continued in `param` from the monomodal `reference` to the point, a bimodal PDF where
    /// an odd number of pitchforks (eq. 2.16) lie between.
    Moments { param: &'static str, reference: f64 },
    /// The averaged pendulum dynamics (`detect::averaged::predict`): the slow angle's 1-D
    /// Fokker–Planck density over the `[ensemble]` observation window, its curvature class and
    /// its own confidence.
    Averaged,
    /// The WPI sign-of-curvature detector (ch. 3.2.2–3.2.3, eq. 3.17–3.25) with the plan's
    /// `[wpi]` settings; its points are continued along lines of the last axis (fig. 3.2), so
    /// they are evaluated a line at a time (`ipva wpi SPEC`).
    Wpi,
}

/// The limit-point curves of eq. 2.17 in the plane of a 2-D sweep's axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitCurves {
    /// The first axis (λ of eq. 2.17) and the second (γ).
    pub x: &'static str,
    pub y: &'static str,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub step: f64,
}

/// The resolved `[method]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Method {
    pub evaluation: Evaluation,
    pub limit_curves: Option<LimitCurves>,
}

impl Method {
    pub const MONTE_CARLO: Method = Method { evaluation: Evaluation::MonteCarlo, limit_curves: None };
    pub const WPI: Method = Method { evaluation: Evaluation::Wpi, limit_curves: None };

    pub fn name(&self) -> &'static str {
        match self.evaluation {
            Evaluation::MonteCarlo => "monte-carlo",
            Evaluation::Moments { .. } => "moments",
            Evaluation::Averaged => "averaged",
            Evaluation::Wpi => "wpi",
        }
    }

    /// What the results depend on, for the plan's hash.
    pub fn fingerprint(&self) -> String {
        let evaluation = match self.evaluation {
            Evaluation::MonteCarlo => "monte-carlo".to_string(),
            Evaluation::Moments { param, reference } => format!("moments {param} {:016x}", reference.to_bits()),
            Evaluation::Averaged => "averaged v1".to_string(),
            Evaluation::Wpi => "wpi v1".to_string(),
        };
        match self.limit_curves {
            None => evaluation,
            Some(c) => format!("{evaluation} curves {} {} {:016x}", c.x, c.y, c.step.to_bits()),
        }
    }
}

fn moment_model(kind: ModelKind) -> bool {
    matches!(kind, ModelKind::Sdof | ModelKind::SdofHarvester)
}

/// Check `[method]` against the model and the axes.
pub fn resolve(
    src: &Source,
    spec: Option<&Spanned<MethodSpec>>,
    kind: ModelKind,
    axes: &[Axis],
) -> Result<Method, SpecError> {
    let Some(spanned) = spec else {
        return Ok(Method::MONTE_CARLO);
    };
    let m = spanned.get_ref();
    let at = |s: Option<Range<usize>>| s.unwrap_or_else(|| spanned.span());
    let name = m.kind.as_ref().map_or("monte-carlo", |k| k.get_ref().as_str());
    let kind_span = at(m.kind.as_ref().map(|k| k.span()));
    let evaluation = match name {
        "monte-carlo" => {
            if let Some(r) = &m.reference {
                return Err(src.error(r.span(), "method.reference", "only for kind = \"moments\""));
            }
            Evaluation::MonteCarlo
        }
        "moments" => {
            if !moment_model(kind) {
                return Err(src.error(
                    kind_span,
                    "method.kind",
                    format!(
                        "\"moments\" needs model sdof or sdof-harvester (the moment equations of ch. 2 and 4); this sweep's model is {}",
                        kind.name()
                    ),
                ));
            }
            let default = BTreeMap::from([("eta".to_string(), 0.3)]);
            let reference = m.reference.as_ref().map_or(&default, |r| r.get_ref());
            let span = at(m.reference.as_ref().map(|r| r.span()));
            let [(key, value)] = reference.iter().collect::<Vec<_>>()[..] else {
                return Err(src.error(
                    span,
                    "method.reference",
                    "expected exactly one parameter with a monomodal value, e.g. { eta = 0.3 }",
                ));
            };
            let p = params::specs(kind).iter().find(|p| p.name == key).ok_or_else(|| {
                let allowed: Vec<&str> = params::specs(kind).iter().map(|p| p.name).collect();
                src.error(
                    span.clone(),
                    "method.reference",
                    format!("unknown parameter `{key}` of {}; allowed: {}", kind.name(), allowed.join(", ")),
                )
            })?;
            if !p.range.contains(*value) {
                return Err(src.error(
                    span,
                    "method.reference",
                    format!("{key} = {value} is out of range; allowed: {}", p.range),
                ));
            }
            Evaluation::Moments { param: p.name, reference: *value }
        }
        "averaged" => {
            if let Some(r) = &m.reference {
                return Err(src.error(r.span(), "method.reference", "only for kind = \"moments\""));
            }
            if !crate::detect::averaged::reduces(kind) {
                return Err(src.error(
                    kind_span,
                    "method.kind",
                    format!("\"averaged\" {}; this sweep's model is {}", crate::detect::averaged::NEEDS, kind.name()),
                ));
            }
            Evaluation::Averaged
        }
        other => {
            return Err(src.error(
                kind_span,
                "method.kind",
                format!("unknown method {other:?}; allowed: monte-carlo, moments, averaged"),
            ));
        }
    };
    let wanted = m.limit_curves.as_ref().map_or(matches!(evaluation, Evaluation::Moments { .. }), |b| *b.get_ref());
    let explicit = m.limit_curves.is_some();
    let curves_span = at(m.limit_curves.as_ref().map(|b| b.span()));
    let step = m.curve_step.as_ref().map_or(0.01, |s| *s.get_ref());
    if !(step > 0.0 && step <= 0.1) {
        let span = at(m.curve_step.as_ref().map(|s| s.span()));
        return Err(src.error(span, "method.curve_step", format!("{step}: allowed: (0, 0.1] of the box")));
    }
    let limit_curves = match (wanted, plane(kind, axes)) {
        (false, _) => None,
        (true, Ok(c)) => Some(LimitCurves { step, ..c }),
        (true, Err(why)) if explicit => return Err(src.error(curves_span, "method.limit_curves", why)),
        // The default for a moment sweep: curves where the plane allows them.
        (true, Err(_)) => None,
    };
    Ok(Method { evaluation, limit_curves })
}

/// The (x, y) plane of a 2-D sweep over two numeric model parameters of an SDOF model.
fn plane(kind: ModelKind, axes: &[Axis]) -> Result<LimitCurves, String> {
    if !moment_model(kind) {
        return Err(format!("limit curves need model sdof or sdof-harvester; this sweep's model is {}", kind.name()));
    }
    let [x, y] = axes else {
        return Err(format!(
            "limit curves need exactly two axes (the plane of eq. 2.17); this sweep has {}",
            axes.len()
        ));
    };
    let mut out = [("", (0.0, 0.0)); 2];
    for (slot, axis) in out.iter_mut().zip([x, y]) {
        let p = params::specs(kind).iter().find(|p| p.name == axis.key).filter(|_| axis.fraction_of.is_none());
        let numbers: Vec<f64> =
            axis.values.iter().filter_map(|v| if let Value::Number(x) = v { Some(*x) } else { None }).collect();
        let (Some(p), true) = (p, numbers.len() == axis.values.len()) else {
            return Err(format!(
                "limit curves need both axes to be model parameters swept directly; `{}` is not",
                axis.key
            ));
        };
        let lo = numbers.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = numbers.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi <= lo {
            return Err(format!("limit curves need at least two values on axis `{}`", axis.key));
        }
        *slot = (p.name, (lo, hi));
    }
    Ok(LimitCurves { x: out[0].0, y: out[1].0, x_range: out[0].1, y_range: out[1].1, step: 0.01 })
}

/// `[wpi]`: the WPI detector's settings over the seed's ([`crate::detect::wpi::WpiOptions`]),
/// each refused at its line with the allowed range, and the horizon given once.
pub fn resolve_wpi(
    src: &Source,
    options: &crate::detect::wpi::WpiOptions,
) -> Result<crate::detect::wpi::WpiSettings, SpecError> {
    let at = |key: &str, message: String| {
        let dotted = format!("wpi.{key}");
        src.error(src.key_span(&dotted), &dotted, message)
    };
    if options.tau_f.is_some() && options.horizon_s.is_some() {
        let message = "give the horizon once: either tau_f (dimensionless) or horizon_s (seconds)";
        return Err(at("horizon_s", message.to_string()));
    }
    options.apply(crate::detect::wpi::WpiSettings::default()).map_err(|e| {
        let key = match &e {
            crate::detect::wpi::WpiError::Setting { key, .. } => key.clone(),
            _ => "sensitivity".to_string(),
        };
        at(&key, e.to_string())
    })
}
