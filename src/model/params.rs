//! Named, validated model parameters.
//!
//! Every model parameter has a name from the seed (`eta`, `mu_r`, `xi_e`, ...), a default that
//! reproduces the seed's base case for that model, and an allowed range. Validation happens
//! here, once, so the integrators never see a negative damping or a pendulum that hits the ball
//! screw (eta >= 1, ch. 3.4).

use super::ModelKind;

/// The allowed range of a parameter: `min <= x` (or `min < x`) and `x < max` (or `x <= max`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub min: f64,
    pub min_inclusive: bool,
    pub max: f64,
    pub max_inclusive: bool,
}

impl Range {
    /// 0 < eta < 1: eta >= 1 makes the pendulum collide with the ball screw (ch. 3.4).
    pub const ETA: Range = Range::open(0.0, 1.0);
    /// A mass ratio that must be there: (0, 100]. The seed's reach 2.43 (table 4.2).
    pub const MASS_RATIO: Range = Range::open_closed(0.0, 100.0);
    /// An inertia ratio that may vanish: [0, 100]. The seed's reach 5.93 (alpha, table 4.2).
    pub const INERTIA_RATIO: Range = Range::closed(0.0, 100.0);
    /// A damping ratio: [0, 10]. The seed's reach 0.56 (xi_e,max, ch. 5.3); 10 is twenty
    /// times critical damping of the slowest mode, already a locked absorber.
    pub const DAMPING: Range = Range::closed(0.0, 10.0);
    /// The pendulum's pivot damping: [0, 1e6]. Past the damping ratios above, because a very
    /// large pivot damping is how the pendulum is locked (the linear benchmarks' limit, ch. 3.3.2,
    /// app. C), and the averaged detector's tests take that limit at 1e5.
    pub const PIVOT_DAMPING: Range = Range::closed(0.0, 1e6);
    /// A frequency ratio that must be there: (0, 100]. The seed's tire ratio is 4.41.
    pub const FREQUENCY_RATIO: Range = Range::open_closed(0.0, 100.0);
    /// A cutoff frequency ratio that may vanish (white noise): [0, 100].
    pub const CUTOFF: Range = Range::closed(0.0, 100.0);
    /// A noise intensity: (0, 1000]. Class H road at 50 m/s gives d = 130 (eq. 3.5, table 3.2);
    /// the seed's reach d = 0.9 and D = 0.47.
    pub const NOISE: Range = Range::open_closed(0.0, 1000.0);
    /// A coefficient of the exact model's stationary log-density: [-100, 100] (exp(100) is
    /// already past any histogram's resolution).
    pub const LOG_DENSITY_COEFFICIENT: Range = Range::closed(-100.0, 100.0);

    pub const fn open(min: f64, max: f64) -> Range {
        Range { min, min_inclusive: false, max, max_inclusive: false }
    }
    pub const fn closed_open(min: f64, max: f64) -> Range {
        Range { min, min_inclusive: true, max, max_inclusive: false }
    }
    pub const fn closed(min: f64, max: f64) -> Range {
        Range { min, min_inclusive: true, max, max_inclusive: true }
    }
    pub const fn open_closed(min: f64, max: f64) -> Range {
        Range { min, min_inclusive: false, max, max_inclusive: true }
    }
    pub fn contains(&self, x: f64) -> bool {
        let lo = if self.min_inclusive { x >= self.min } else { x > self.min };
        let hi = if self.max_inclusive { x <= self.max } else { x < self.max };
        x.is_finite() && lo && hi
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let lo = if self.min_inclusive { "[" } else { "(" };
        let hi = if self.max_inclusive { "]" } else { ")" };
        let max = if self.max.is_infinite() { "inf".to_string() } else { format!("{}", self.max) };
        write!(f, "{lo}{}, {max}{hi}", self.min)
    }
}

/// One dimensionless model parameter: its name, default, allowed range and meaning.
#[derive(Debug, Clone, Copy)]
pub struct ParameterSpec {
    pub name: &'static str,
    pub default: f64,
    pub range: Range,
    pub doc: &'static str,
}

const fn p(name: &'static str, default: f64, range: Range, doc: &'static str) -> ParameterSpec {
    ParameterSpec { name, default, range, doc }
}

/// Ch. 2 (eq. 2.5): the base case of fig. 2.2a–2.5 (mu_r = 0.3, xi = 0.02, xi_p = 0.07, D = 0.02).
pub const SDOF: &[ParameterSpec] = &[
    p("eta", 0.65, Range::ETA, "pendulum length over carrier radius, r/R_p (eq. 2.5)"),
    p("mu_r", 0.3, Range::MASS_RATIO, "pendulum mass ratio m R_p^2 / (M R^2) (eq. 2.5)"),
    p("xi", 0.02, Range::DAMPING, "structural damping ratio (eq. 2.5)"),
    p("xi_p", 0.07, Range::PIVOT_DAMPING, "pendulum pivot damping ratio (eq. 2.5)"),
    p("D", 0.02, Range::NOISE, "noise intensity, E[W W] = 2D delta (eq. 2.8)"),
];

/// Ch. 4 (eq. 4.8, tables 4.2, 4.4): the prototype with the 3.9 ohm load, 0.8 g RMS excitation.
pub const SDOF_HARVESTER: &[ParameterSpec] = &[
    p("eta", 0.45, Range::ETA, "pendulum length over carrier radius (table 4.2)"),
    p("mu_r", 2.43, Range::MASS_RATIO, "pendulum mass ratio 2 m_p R_p^2/(M_s R^2) (table 4.2)"),
    p("mu_p", 0.38, Range::INERTIA_RATIO, "pendulum and planet-gear inertia ratio (table 4.2)"),
    p("mu_g", 0.28, Range::INERTIA_RATIO, "generator and sun-gear inertia ratio (table 4.2)"),
    p("alpha", 5.93, Range::INERTIA_RATIO, "added inertance ratio (table 4.2)"),
    p("xi", 0.1093, Range::DAMPING, "mechanical damping ratio (table 4.4, 3.9 ohm)"),
    p("xi_e", 0.037, Range::DAMPING, "electrical damping ratio (table 4.1, 3.9 ohm)"),
    p("xi_f", 0.0, Range::DAMPING, "generator friction damping ratio (table 4.4)"),
    p("xi_p", 0.0, Range::PIVOT_DAMPING, "pendulum pivot damping ratio (table 4.4)"),
    p("D", 0.2687, Range::NOISE, "noise intensity, E[W W] = D delta (eq. 4.15, 4.17)"),
];

/// Ch. 3 (eq. 3.1, table 3.1) with the ch. 5 inertia terms (eq. 5.17): the base case at eta = 0.9.
pub const QUARTER_CAR: &[ParameterSpec] = &[
    p("eta", 0.9, Range::ETA, "pendulum length over carrier radius (eq. 3.1)"),
    p("mu_r", 0.1521, Range::MASS_RATIO, "pendulum mass ratio m R_p^2/(M_s R^2) (table 3.1)"),
    p("mu_g", 0.0194511, Range::INERTIA_RATIO, "generator inertia ratio J_g n_g^2/(M_s R^2) (table 3.1)"),
    p("alpha", 0.0, Range::INERTIA_RATIO, "rotating inertance ratio (eq. 5.17, table 5.3)"),
    p("mu_gear", 0.0, Range::INERTIA_RATIO, "planet-gear inertia ratio (eq. 5.17, table 5.3)"),
    p("mu_p", 0.0, Range::INERTIA_RATIO, "pendulum principal inertia ratio (eq. 5.17, table 5.3)"),
    p("xi", 0.02, Range::DAMPING, "mechanical damping ratio c_m/(2 M_s omega_0) (table 3.1)"),
    p("xi_e", 0.0337, Range::DAMPING, "electrical damping ratio c_e/(2 M_s R^2 omega_0) (table 3.1)"),
    p("xi_f", 0.0, Range::DAMPING, "generator friction damping ratio (as in eq. 4.10)"),
    p("xi_p", 0.0, Range::PIVOT_DAMPING, "pendulum pivot damping ratio (as in eq. 4.10)"),
    p("u", 0.14, Range::MASS_RATIO, "unsprung over sprung mass M_us/M_s (table 3.1)"),
    p("v", 4.4137, Range::FREQUENCY_RATIO, "tire over suspension frequency omega_t/omega_0 (table 3.1)"),
    p("d", 0.0806, Range::NOISE, "road noise intensity 2 pi G_r V/(omega_0 R^2) (eq. 3.5)"),
    p("v_c", 0.0, Range::CUTOFF, "road cutoff frequency omega_c/omega_0 (eq. 3.5, 3.6)"),
];

/// The exact test model (`model::langevin`): at its defaults the PDF is on the boundary
/// κ₂ = −κ₁/4, p″(0) = 0.
pub const LANGEVIN_CIRCLE: &[ParameterSpec] = &[
    p(
        "kappa_1",
        2.0,
        Range::LOG_DENSITY_COEFFICIENT,
        "cos(phi) coefficient of the stationary log-density, U = -D (kappa_1 cos phi + kappa_2 cos 2 phi)",
    ),
    p(
        "kappa_2",
        -0.5,
        Range::LOG_DENSITY_COEFFICIENT,
        "cos(2 phi) coefficient of the stationary log-density (boundary kappa_2 = -kappa_1/4)",
    ),
    p("gamma", 1.0, Range::FREQUENCY_RATIO, "velocity damping rate"),
    p("D", 1.0, Range::NOISE, "temperature: noise intensity 2 gamma D, stationary E[omega^2] = D"),
];

/// The parameter table of a model.
pub fn specs(kind: ModelKind) -> &'static [ParameterSpec] {
    match kind {
        ModelKind::Sdof => SDOF,
        ModelKind::SdofHarvester => SDOF_HARVESTER,
        ModelKind::QuarterCar => QUARTER_CAR,
        ModelKind::LangevinCircle => LANGEVIN_CIRCLE,
    }
}

/// Why a parameter set was refused. Each message names the key and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("unknown parameter `{key}` for model `{model}`; allowed: {allowed}")]
    Unknown { key: String, model: &'static str, allowed: String },
    #[error("`{key}` = {} is out of range: allowed {range} ({doc})", crate::io::number::significant(*.value, 10))]
    OutOfRange { key: String, value: f64, range: Range, doc: &'static str },
    #[error("`{key}`: {message}")]
    Invalid { key: String, message: String },
}

/// A complete, validated set of dimensionless parameter values for one model.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    kind: ModelKind,
    /// One value per parameter, in the model's table order ([`specs`]): a plan holds one set a
    /// grid point, so a flat vector (not a map) keeps 10^6 points in memory.
    values: Vec<f64>,
}

impl ParamSet {
    /// The model's defaults (the seed's base case).
    pub fn defaults(kind: ModelKind) -> ParamSet {
        let values = specs(kind).iter().map(|s| s.default).collect();
        ParamSet { kind, values }
    }

    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// Set one parameter, checking the name and the range.
    pub fn set(&mut self, key: &str, value: f64) -> Result<(), ParamError> {
        let spec = self.spec(key)?;
        if !spec.range.contains(value) {
            return Err(ParamError::OutOfRange { key: key.to_string(), value, range: spec.range, doc: spec.doc });
        }
        let i = self.position(key).expect("spec() found it");
        self.values[i] = value;
        Ok(())
    }

    /// The spec of a parameter of this model, or an error listing the allowed names.
    pub fn spec(&self, key: &str) -> Result<&'static ParameterSpec, ParamError> {
        specs(self.kind).iter().find(|s| s.name == key).ok_or_else(|| ParamError::Unknown {
            key: key.to_string(),
            model: self.kind.name(),
            allowed: specs(self.kind).iter().map(|s| s.name).collect::<Vec<_>>().join(", "),
        })
    }

    /// The value of a parameter; panics only on a name that is not in the model's table,
    /// which is a programming error caught by the unit tests.
    pub fn get(&self, key: &str) -> f64 {
        match self.position(key) {
            Some(i) => self.values[i],
            None => panic!("model `{}` has no parameter `{key}`", self.kind.name()),
        }
    }

    fn position(&self, key: &str) -> Option<usize> {
        specs(self.kind).iter().position(|s| s.name == key)
    }

    /// All (name, value) pairs in the model's table order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        specs(self.kind).iter().zip(&self.values).map(|(s, v)| (s.name, *v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_in_range_and_unique() {
        for kind in ModelKind::ALL {
            let set = ParamSet::defaults(kind);
            let mut names: Vec<_> = specs(kind).iter().map(|s| s.name).collect();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), specs(kind).len(), "{kind:?} has duplicate names");
            for (name, value) in set.iter() {
                assert!(set.spec(name).unwrap().range.contains(value), "{kind:?} {name}");
            }
        }
    }

    #[test]
    fn refuses_eta_at_one_and_negative_damping() {
        let mut set = ParamSet::defaults(ModelKind::QuarterCar);
        let err = set.set("eta", 1.0).unwrap_err().to_string();
        assert!(err.contains("`eta`") && err.contains("(0, 1)"), "{err}");
        let err = set.set("xi_e", -0.1).unwrap_err().to_string();
        assert!(err.contains("`xi_e`") && err.contains("[0, 10]"), "{err}");
        let err = set.set("zeta", 0.1).unwrap_err().to_string();
        assert!(err.contains("unknown parameter `zeta`") && err.contains("xi_e"), "{err}");
    }
}
