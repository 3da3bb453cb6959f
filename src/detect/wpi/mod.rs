//! The Wiener path integration (WPI) sign-of-curvature detector (ch. 3.2.2–3.2.3, fig. 3.2).
//!
//! The first-order WPI density of the quarter car at a terminal state y_f is
//! p ≈ C exp(−S), S the action of the most probable path (eq. 3.14). With y_f = rest and
//! φ_f → 0, the sign of ∂²p/∂φ_f² = p (S'² − S'') (eq. 3.24) says monomodal (< 0) or bimodal
//! (> 0); β = (∂p/∂φ_f)/(∂²p/∂φ_f²) (eq. 3.25) is the seed's convergence measure and
//! sgn(∂²p/∂φ_f²)·log10(1 + |1/β|) its plotted quantity (fig. 3.3a).
//!
//! - [`dynamics`]: the controlled quarter car (eq. 3.2–3.5) with exact (dual-number) derivatives;
//! - [`transcription`]: direct transcription, damped Newton on the sparse KKT system, and
//!   the terminal sensitivities S', S'';
//! - `settings`: the `[wpi]` keys (the variants below) and fig. 3.2's constants;
//! - `algorithm`: the boundary conditions, the seed's algorithm (fig. 3.2: a first solution
//!   from a backward integration with ξ_e = 0, continuation, horizon shortening by N when
//!   Newton fails or a state exceeds σ, the β_ub filter) and the public entry points
//!   [`evaluate`] (one resolved point), [`scan`] (a continuation line) and [`scan_sets`] (a
//!   line of resolved points);
//! - the detector over a sweep's grid (`ipva wpi SPEC`) is [`crate::evaluate::wpi`], run by the
//!   executor a line at a time; `crate::merge::wpi` writes `wpi_map.parquet` beside the Monte
//!   Carlo results and compares them.
//!
//! **Variants** (`[wpi]` keys, each named in `wpi_map.parquet`; `docs/wpi.md` says what each
//! computes and how it compares with Monte Carlo):
//! - `bc` ([`Boundary`]): `seed` (true states at τ_f, the τ = 0 costates fixed to the first
//!   backward solution's, fig. 3.2 l. 12), `rest` (both ends pinned), `stationary` (Gaussian
//!   start of the linearization at rest);
//! - `sensitivity` ([`SensitivityMethod`]): `bvp` differentiates the boundary-value problem's
//!   solution family, `seed` integrates the variational equations from τ_f (eq. 3.17–3.22);
//! - `terminal` ([`Terminal`]): `joint` (every state at rest, eq. 3.14) or `marginal` (only φ
//!   pinned: the first-order marginal density);
//! - `tau_f` or `horizon_s` (seconds, τ_f = ω₀ t) and `horizon_rule` ([`HorizonRule`]).
//!
//! **What it means**: at the rest terminal state the first-order exponent is degenerate along
//! φ — every rest state at any angle is an equilibrium of the noise-free system, and the
//! linearization at rest conserves a pendulum momentum — so the shape of the φ marginal is a
//! fluctuation (prefactor) effect. Pinned or Gaussian starts give S(φ_f) ≥ S(0) or S ≡ 0; only
//! the seed's fixed τ = 0 costate breaks the symmetry, and the sign it gives depends on the
//! horizon and the continuation history, not on the parameter point (`docs/wpi.md`).

mod algorithm;
pub mod dynamics;
mod options;
mod settings;
#[cfg(test)]
mod tests;
pub mod transcription;

pub use algorithm::{ScanPoint, WpiPoint, evaluate, scan, scan_sets};
pub use options::WpiOptions;
pub use settings::{Boundary, HorizonRule, PseudoStates, SensitivityMethod, Terminal, WpiSettings};

/// Why the detector produced no value.
/// The Monte Carlo class name a kept WPI sign stands for (eq. 3.24): +1 bimodal, −1 monomodal,
/// 0 (a flat density at φ_f = 0) rotation-flat.
pub fn class_of(sign: i8) -> &'static str {
    use crate::ensemble::pdf::PdfClass;
    match sign {
        1 => PdfClass::Bimodal.name(),
        -1 => PdfClass::Monomodal.name(),
        _ => PdfClass::RotationFlat.name(),
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WpiError {
    #[error("the KKT matrix could not be factored: {0}")]
    Singular(String),
    #[error("Newton did not converge in {iterations} iterations (residual {residual:.3e})")]
    NotConverged { iterations: usize, residual: f64 },
    #[error("the path became non-finite")]
    NonFinite,
    #[error("{0}")]
    Unsupported(String),
    #[error("WPI setting `{key}`: {message}")]
    Setting { key: String, message: String },
    #[error("the horizon shrank below {min} without a converged path")]
    HorizonExhausted { min: f64 },
    #[error(transparent)]
    Lyapunov(#[from] crate::linear::LyapunovError),
    #[error(transparent)]
    Param(#[from] crate::model::ParamError),
}
