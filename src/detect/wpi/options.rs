//! The detector's options as a user gives them: one type for a spec's `[wpi]` table (serde) and
//! for the flags of `ipva wpi` (clap), applied over [`WpiSettings`] by one function, so that a
//! key means the same and is refused with the same words wherever it is written. Errors name
//! the key (`shrink`); the spec maps it to its `file:line:column`, the CLI to its flag
//! (`--shrink`, [`WpiOptions::flag`]).

use serde::{Deserialize, Deserializer};

use super::WpiError;
use super::settings::{Boundary, HorizonRule, PseudoStates, SensitivityMethod, Terminal, WpiSettings};

/// `[wpi]` of a sweep spec, or the detector flags. A key left out keeps the setting it is
/// applied over (the seed's values or ipva's defaults, [`WpiSettings::default`]).
#[derive(Debug, Clone, Default, PartialEq, clap::Args, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WpiOptions {
    /// Boundary conditions: seed, rest or stationary.
    #[arg(long)]
    #[serde(default, deserialize_with = "name")]
    pub bc: Option<String>,
    /// Horizon tau_f (dimensionless).
    #[arg(long, conflicts_with = "horizon_s")]
    pub tau_f: Option<f64>,
    /// Horizon in physical seconds (tau_f = omega_0 t; the seed's fig. 3.3: 50).
    #[arg(long)]
    pub horizon_s: Option<f64>,
    /// S' and S'': bvp (differentiate the boundary-value problem) or seed (the
    /// terminal-value variational equations, eq. 3.17-3.22).
    #[arg(long)]
    #[serde(default, deserialize_with = "name")]
    pub sensitivity: Option<String>,
    /// Terminal conditions: joint (every state at rest) or marginal (only phi pinned).
    #[arg(long)]
    #[serde(default, deserialize_with = "name")]
    pub terminal: Option<String>,
    /// On a solver failure: halving (halve the parameter step first) or seed (shorten the
    /// horizon by N at once, fig. 3.2).
    #[arg(long)]
    #[serde(default, deserialize_with = "name")]
    pub horizon_rule: Option<String>,
    /// With --bc seed, the pseudo-states held at tau = 0: pontryagin (ipva's costates) or
    /// seed (the seed's lambda, lambda' of eq. 3.12).
    #[arg(long)]
    #[serde(default, deserialize_with = "name")]
    pub pseudo_states: Option<String>,
    /// Mesh step of the transcription.
    #[arg(long)]
    pub step: Option<f64>,
    /// N < 1: horizon factor on failure or when a state exceeds sigma.
    #[arg(long)]
    pub shrink: Option<f64>,
    /// sigma: largest |state| before the next horizon is shortened.
    #[arg(long)]
    pub sigma: Option<f64>,
    /// beta_ub: keep a value only where |beta| < beta_ub.
    #[arg(long)]
    pub beta_ub: Option<f64>,
    /// Pseudo-state perturbed at tau_f in the first backward integration (a whole number):
    /// 0 = Psi_r', 1..=6 = costate of theta, phi, s, theta', phi', psi_us'.
    #[arg(long)]
    pub perturbed: Option<f64>,
    /// Its value.
    #[arg(long)]
    pub perturbation: Option<f64>,
    /// Newton iterations per solve before it counts as a failure (fig. 3.2 l. 19; a whole
    /// number).
    #[arg(long)]
    pub newton_iterations: Option<f64>,
}

/// A choice's name; a number where a name belongs is kept as written, so that it is refused
/// with the names allowed rather than as a type.
fn name<'de, D: Deserializer<'de>>(d: D) -> Result<Option<String>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Raw {
        Text(String),
        Number(f64),
    }
    Ok(Some(match Raw::deserialize(d)? {
        Raw::Text(s) => s,
        Raw::Number(x) => x.to_string(),
    }))
}

impl WpiOptions {
    /// These options over `base`, each validated with its allowed range, then the
    /// combination checked ([`WpiSettings::check`]). A dimensionless `tau_f` replaces a horizon
    /// given in seconds in `base` (a flag over a spec's `horizon_s`).
    pub fn apply(&self, base: WpiSettings) -> Result<WpiSettings, WpiError> {
        let mut s = base;
        if let Some(v) = &self.bc {
            s.boundary = choice("bc", v, Boundary::parse(v))?;
        }
        if let Some(x) = self.tau_f {
            s.horizon = positive("tau_f", x, "a horizon > 0")?;
            s.horizon_seconds = None;
        }
        if let Some(x) = self.horizon_s {
            s.horizon_seconds = Some(positive("horizon_s", x, "a horizon > 0 in seconds")?);
        }
        if let Some(v) = &self.sensitivity {
            s.sensitivity = choice("sensitivity", v, SensitivityMethod::parse(v))?;
        }
        if let Some(v) = &self.terminal {
            s.terminal = choice("terminal", v, Terminal::parse(v))?;
        }
        if let Some(v) = &self.horizon_rule {
            s.horizon_rule = choice("horizon_rule", v, HorizonRule::parse(v))?;
        }
        if let Some(v) = &self.pseudo_states {
            s.pseudo_states = choice("pseudo_states", v, PseudoStates::parse(v))?;
        }
        if let Some(x) = self.step {
            s.step = positive("step", x, "a mesh step > 0")?;
        }
        if let Some(x) = self.shrink {
            s.shrink = within("shrink", x, |x| x > 0.0 && x < 1.0, "N in (0, 1)")?;
        }
        if let Some(x) = self.sigma {
            s.sigma = positive("sigma", x, "sigma > 0")?;
        }
        if let Some(x) = self.beta_ub {
            s.beta_ub = positive("beta_ub", x, "beta_ub > 0")?;
        }
        if let Some(x) = self.perturbed {
            let allowed = "an index 0..=6 (0 = Psi_r', i = costate of path state i-1)";
            s.perturbed = whole("perturbed", x, 0..=6, allowed)?;
        }
        if let Some(x) = self.perturbation {
            s.perturbation = within("perturbation", x, f64::is_finite, "a number")?;
        }
        if let Some(x) = self.newton_iterations {
            let allowed = "a whole number 1..=1000 (Newton iterations per solve before it counts as failed)";
            s.newton.max_iterations = whole("newton_iterations", x, 1..=1000, allowed)?;
        }
        s.check()?;
        Ok(s)
    }

    /// The flag a command-line user writes for `key`: `--horizon-rule` for `horizon_rule`.
    pub fn flag(key: &str) -> String {
        format!("--{}", key.replace('_', "-"))
    }
}

fn refused(key: &str, value: impl std::fmt::Display, allowed: &str) -> WpiError {
    WpiError::Setting { key: key.to_string(), message: format!("{value} is not allowed; expected {allowed}") }
}

/// A choice parsed from its name, refused with the names allowed.
fn choice<T>(key: &str, value: &str, parsed: Result<T, String>) -> Result<T, WpiError> {
    parsed.map_err(|allowed| refused(key, format!("{value:?}"), &allowed))
}

fn within(key: &str, x: f64, ok: impl Fn(f64) -> bool, allowed: &str) -> Result<f64, WpiError> {
    if x.is_finite() && ok(x) { Ok(x) } else { Err(refused(key, x, allowed)) }
}

fn positive(key: &str, x: f64, allowed: &str) -> Result<f64, WpiError> {
    within(key, x, |x| x > 0.0, allowed)
}

fn whole(key: &str, x: f64, range: std::ops::RangeInclusive<usize>, allowed: &str) -> Result<usize, WpiError> {
    let (lo, hi) = (*range.start() as f64, *range.end() as f64);
    within(key, x, |x| x.fract() == 0.0 && (lo..=hi).contains(&x), allowed).map(|x| x as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No options leave the settings as they were; each error names its key and the range.
    #[test]
    fn options_apply_over_the_settings_and_errors_name_their_key() {
        assert_eq!(WpiOptions::default().apply(WpiSettings::default()).unwrap(), WpiSettings::default());
        let given = WpiOptions { shrink: Some(0.5), perturbed: Some(2.0), ..Default::default() };
        let s = given.apply(WpiSettings::default()).unwrap();
        assert_eq!((s.shrink, s.perturbed), (0.5, 2));
        let key = |o: WpiOptions| match o.apply(WpiSettings::default()) {
            Err(WpiError::Setting { key, message }) => format!("{key}: {message}"),
            other => panic!("{other:?}"),
        };
        assert!(key(WpiOptions { shrink: Some(1.0), ..Default::default() }).starts_with("shrink: 1 is not allowed"));
        let bad = key(WpiOptions { horizon_rule: Some("fast".into()), ..Default::default() });
        assert_eq!(bad, "horizon_rule: \"fast\" is not allowed; expected one of halving, seed");
        let s = WpiOptions { bc: Some("stationary".into()), ..Default::default() }.apply(WpiSettings::default());
        assert_eq!(s.unwrap().boundary, Boundary::Stationary);
        assert!(key(WpiOptions { newton_iterations: Some(2.5), ..Default::default() }).contains("1..=1000"));
        assert_eq!(WpiOptions::flag("horizon_rule"), "--horizon-rule");
    }
}
