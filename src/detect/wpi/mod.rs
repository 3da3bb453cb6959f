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
//! - this module: the boundary conditions, the seed's algorithm (fig. 3.2: a first solution
//!   from a backward integration with ξ_e = 0, continuation, horizon shortening by N when
//!   Newton fails or a state exceeds σ, the β_ub filter) and the public entry points
//!   [`evaluate`] (one resolved point), [`scan`] (a continuation line) and [`scan_sets`] (a
//!   line of resolved points);
//! - the detector over a sweep's grid (`ipva wpi SPEC`) is [`crate::evaluate::wpi`], run by the
//!   executor a line at a time; `crate::merge::wpi` writes `wpi_map.parquet` beside the Monte
//!   Carlo results and compares them.
//!
//! **Boundary conditions** ([`Boundary`]) — DESIGN.md, WPI caution (b):
//! - `seed`: true states fixed at τ_f, pseudo-states (costates) fixed at τ = 0 to the values
//!   of the first backward integration (fig. 3.2, lines 6–12). The fixed costate is a linear
//!   initial cost cᵀx(0) that breaks the y → −y symmetry of eq. 3.2 (the symmetry is the
//!   reflection of the whole state, not of φ alone), which is where β ≠ 0 comes from.
//!   ipva holds the Pontryagin costates fixed; the seed holds (Ψ_r', λ, λ'), which differ
//!   from them by a state-dependent linear map (see [`dynamics`]).
//! - `rest`: x(0) = rest (both ends pinned): S ≥ 0 = S(φ_f = 0), so φ_f = 0 is always the
//!   density's maximum. Worse, the linearization at rest conserves the pendulum momentum
//!   Q = M12(0) θ' + M22 φ' + c12 θ + c22 φ (row 2 of eq. 3.2 has no stiffness and no road
//!   input), so no first-order path reaches (rest, φ_f ≠ 0): the KKT matrix of the rest path
//!   is singular and the detector returns [`WpiError::Singular`] rather than a number.
//! - `stationary`: x(0) free with the Gaussian stationary density of the linearization at rest
//!   (φ is cyclic there, so φ(0) is free). The rest path at any φ_f has S = 0, so S ≡ 0 along
//!   φ_f: the first-order density is flat and the sign is 0.
//!
//! **What this means** (measured against `ipva point`; numbers in the tests and the branch
//! report): at the rest terminal state the first-order WPI exponent is degenerate along φ —
//! every rest state at any angle is an attractor of the noise-free system — so the shape of
//! the φ marginal is a fluctuation (prefactor) effect that no first-order boundary condition
//! sees. The seed's BC gives a sign, but one that depends on the perturbed pseudo-state, the
//! horizon and the continuation history, and that does not follow Monte Carlo along eta.

mod algorithm;
pub mod dynamics;
#[cfg(test)]
mod tests;
pub mod transcription;

pub use algorithm::{Boundary, ScanPoint, WpiPoint, WpiSettings, evaluate, scan, scan_sets};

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
