//! The detector's settings: the variants of `docs/wpi.md` and fig. 3.2's constants, as the
//! algorithm reads them (a user gives them as [`super::options::WpiOptions`]).

use super::WpiError;
use super::transcription::NewtonSettings;

/// Which boundary conditions the most probable path satisfies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    /// True states at τ_f, pseudo-states at τ = 0 (fig. 3.2, line 12).
    Seed,
    /// Both ends pinned at rest.
    Rest,
    /// Gaussian stationary start of the linearization at rest.
    Stationary,
}

/// How S' and S'' (eq. 3.23–3.24) are computed from the converged path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensitivityMethod {
    /// Differentiate the boundary-value problem's solution family: the τ = 0 conditions are
    /// held while φ_f moves (one back-solve with the factored KKT matrix).
    Bvp,
    /// The seed's variational equations (eq. 3.17–3.22) as a terminal-value problem along the
    /// converged path: v(τ_f) = e_φ, ŵ(τ_f) = 0, so every other terminal state and the
    /// terminal costates are held while φ_f moves, and nothing is imposed at τ = 0.
    Seed,
}

/// Which density the terminal conditions describe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Terminal {
    /// Every state pinned at τ_f: the joint density at (rest, φ_f) (eq. 3.14).
    Joint,
    /// Only φ pinned at τ_f, the other states free (natural condition, zero terminal
    /// costate): the first-order marginal density of φ (Petromichelakis & Kougioumtzoglou,
    /// Proc. R. Soc. A 2020, free boundaries), which is what Monte Carlo measures.
    Marginal,
}

/// What happens when Newton fails during a continuation step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HorizonRule {
    /// ipva's: halve the parameter step first; shorten the horizon by N only when the step
    /// has fallen below 1/8 of the distance.
    Halving,
    /// Fig. 3.2 l. 19–21: shorten the horizon by N on every failure, keeping the step.
    Seed,
}

macro_rules! named {
    ($ty:ident { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];
            pub fn name(self) -> &'static str {
                match self { $($ty::$variant => $name),+ }
            }
            pub fn from_name(name: &str) -> Option<$ty> {
                Self::ALL.iter().copied().find(|v| v.name() == name)
            }
            /// The choice `value` names, or what was expected (`one of seed, rest`).
            pub fn parse(value: &str) -> Result<$ty, String> {
                Self::from_name(value).ok_or_else(|| {
                    format!("one of {}", Self::ALL.iter().map(|v| v.name()).collect::<Vec<_>>().join(", "))
                })
            }
        }
    };
}
named!(Boundary { Seed => "seed", Rest => "rest", Stationary => "stationary" });
named!(SensitivityMethod { Bvp => "bvp", Seed => "seed" });
named!(Terminal { Joint => "joint", Marginal => "marginal" });
named!(HorizonRule { Halving => "halving", Seed => "seed" });
named!(PseudoStates { Pontryagin => "pontryagin", Seed => "seed" });

/// Which pseudo-states `bc = "seed"` holds at τ = 0 (fig. 3.2 l. 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PseudoStates {
    /// ipva's Pontryagin costates p(0) (a linear initial cost).
    Pontryagin,
    /// The seed's (λ, λ') of eq. 3.12: the costate p(0) = −P(x(0); λ, λ') then moves with
    /// x(0) (through M(φ(0)), ∂F/∂z' and φ'(0); see
    /// [`super::dynamics::QuarterCarPath::costate_from_pseudo`]).
    Seed,
}

/// The algorithm's settings; the seed gives τ_f (fig. 3.3: "50 seconds"; `tau_f = 50` reads it
/// in the seed's dimensionless time, `horizon_s = 50` as physical seconds, τ_f ≈ 780), and
/// names N, σ, β_ub and the perturbed pseudo-state without values; those defaults are ipva's.
#[derive(Debug, Clone, PartialEq)]
pub struct WpiSettings {
    pub boundary: Boundary,
    /// τ_f, dimensionless.
    pub horizon: f64,
    /// τ_f given in physical seconds instead (`horizon_s`): τ_f = ω₀ t_f with ω₀ = √(k_s/M_s)
    /// of the point's physical table (eq. 3.1; table 3.2: ω₀ = 15.6 rad/s, so the seed's
    /// "50 seconds" is τ_f ≈ 780). Resolved per point by [`WpiSettings::for_table`].
    pub horizon_seconds: Option<f64>,
    pub sensitivity: SensitivityMethod,
    pub terminal: Terminal,
    pub horizon_rule: HorizonRule,
    pub pseudo_states: PseudoStates,
    /// Mesh step h = τ_f/N_intervals on the first solution (kept in intervals when shrinking).
    pub step: f64,
    /// N < 1: the horizon factor when Newton fails or a state exceeds σ (fig. 3.2 l. 20, 26).
    pub shrink: f64,
    /// σ: the largest |state| tolerated on a path before the next horizon is shortened.
    pub sigma: f64,
    /// β_ub: a value is kept only where |β| < β_ub (eq. 3.25, fig. 3.2 l. 29).
    pub beta_ub: f64,
    /// Which pseudo-state is non-zero at τ_f in the first backward integration: 0 is the
    /// costate of s set so that n(τ_f) = Ψ_r'(τ_f) = `perturbation` (the seed's literal
    /// Ψ_r' perturbation would give S' = S'' = 0; docs/wpi.md §7), i ≥ 1 the costate of path
    /// state i − 1 ([`super::dynamics::NAMES`]).
    pub perturbed: usize,
    /// Its value.
    pub perturbation: f64,
    /// Give up when the horizon shrinks below this.
    pub min_horizon: f64,
    /// |∂²p/∂φ_f²|/p below this counts as zero curvature (sign 0, "flat").
    pub flat_tolerance: f64,
    pub newton: NewtonSettings,
}

impl Default for WpiSettings {
    fn default() -> Self {
        WpiSettings {
            boundary: Boundary::Seed,
            horizon: 50.0,
            horizon_seconds: None,
            sensitivity: SensitivityMethod::Bvp,
            terminal: Terminal::Joint,
            horizon_rule: HorizonRule::Halving,
            pseudo_states: PseudoStates::Pontryagin,
            step: 0.05,
            shrink: 0.8,
            sigma: 100.0,
            beta_ub: 0.1,
            perturbed: 0,
            perturbation: 1e-3,
            min_horizon: 1.0,
            flat_tolerance: 1e-8,
            newton: NewtonSettings::default(),
        }
    }
}

/// The most mesh intervals (τ_f / step) a first solution may have. The transcription holds
/// about 25 kB an interval (measured: 260 MB peak at 10,000), so the limit is about 2.5 GB; the
/// seed's τ_f ≈ 780 at the default step 0.05 is 15,600 intervals.
pub const MAX_MESH_INTERVALS: f64 = 100_000.0;

impl WpiSettings {
    /// The mesh τ_f / step within [`MAX_MESH_INTERVALS`], checked before anything is allocated.
    fn check_mesh(&self) -> Result<(), WpiError> {
        let intervals = self.horizon / self.step;
        if intervals <= MAX_MESH_INTERVALS {
            return Ok(());
        }
        let key = if self.step != WpiSettings::default().step {
            "step"
        } else if self.horizon_seconds.is_some() {
            "horizon_s"
        } else {
            "tau_f"
        };
        Err(WpiError::Setting {
            key: key.into(),
            message: format!(
                "tau_f = {} with step = {} is a mesh of {} intervals; allowed: at most {MAX_MESH_INTERVALS:.0} (step >= tau_f / {MAX_MESH_INTERVALS:.0} = {})",
                crate::io::number::significant(self.horizon, 6),
                crate::io::number::significant(self.step, 6),
                crate::io::number::significant(intervals, 4),
                crate::io::number::significant(self.horizon / MAX_MESH_INTERVALS, 4),
            ),
        })
    }

    /// The combinations the detector cannot compute, refused before any point runs: a mesh
    /// of more than [`MAX_MESH_INTERVALS`] (for a horizon in seconds, [`Self::for_table`]
    /// checks it once the point's ω₀ is known); holding
    /// the seed's pseudo-states needs its boundary conditions; so does its terminal-value
    /// sensitivity (x(0) free: the flow backward from τ_f is then the whole path), which also
    /// needs every terminal state pinned (a free terminal state has no terminal value to hold).
    pub fn check(&self) -> Result<(), WpiError> {
        if self.horizon_seconds.is_none() {
            self.check_mesh()?;
        }
        if self.pseudo_states == PseudoStates::Seed && self.boundary != Boundary::Seed {
            return Err(WpiError::Setting {
                key: "pseudo_states".into(),
                message: format!(
                    "\"seed\" holds the seed's (lambda, lambda') at tau = 0 and needs bc = \"seed\", not \"{}\"",
                    self.boundary.name()
                ),
            });
        }
        if self.sensitivity == SensitivityMethod::Seed {
            if self.boundary != Boundary::Seed {
                return Err(WpiError::Setting {
                    key: "sensitivity".into(),
                    message: format!(
                        "\"seed\" (the terminal-value variational equations) needs bc = \"seed\", not \"{}\"",
                        self.boundary.name()
                    ),
                });
            }
            if self.terminal != Terminal::Joint {
                return Err(WpiError::Setting {
                    key: "sensitivity".into(),
                    message: "\"seed\" needs terminal = \"joint\": with free terminal states there is no terminal value to hold; use sensitivity = \"bvp\"".into(),
                });
            }
        }
        Ok(())
    }

    /// These settings at a point whose physical table has characteristic frequency
    /// `omega_0` (rad/s): `horizon_s` becomes τ_f = ω₀ t_f.
    pub fn for_table(&self, omega_0: Option<f64>) -> Result<WpiSettings, WpiError> {
        let mut s = self.clone();
        if let Some(seconds) = self.horizon_seconds {
            let omega_0 = omega_0.ok_or_else(|| WpiError::Setting {
                key: "horizon_s".into(),
                message: "needs a physical table (ω₀ = √(k_s/M_s)); give tau_f instead".into(),
            })?;
            s.horizon = seconds * omega_0;
        }
        s.check_mesh()?;
        Ok(s)
    }
}
