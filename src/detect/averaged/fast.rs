//! The fast linear system at a frozen pendulum angle.
//!
//! Freeze the slow angle Φ in the mass matrix of eq. 3.2 (quarter car) or eq. 4.9–4.10 / 2.6–2.7
//! (SDOF) and drop the velocity-quadratic forces (they are O(d) where the linear forces are
//! O(√d)). What is left is a stable linear SDE dx = A(Φ) x dτ + b(Φ) dW in the states
//!
//! - quarter car: x = (θ, s, θ', φ', ψ_us') (and Ψ_r when v_c > 0), s = ψ_us − Ψ_r;
//! - SDOF: x = (θ, θ', ψ').
//!
//! The angle itself is not a state: in this linear system the pendulum momentum
//! Q = M12 θ' + M22 φ' + c12 θ + c22 φ (row 2 of eq. 3.2) is conserved, so the angle is
//! φ = Φ + ϕ with Φ = Q/c22 the slow part and ϕ = −(M12 θ' + M22 φ' + c12 θ)/c22 a fast,
//! stationary, zero-mean linear output of x (`angle_fluctuation`). At Φ = 0 the θ-subsystem
//! is the seed's linear benchmark with the pendulum free to swing about its rest position
//! (ch. 3.3.2 locks it instead; see the tests).

use nalgebra::{DMatrix, DVector};

use super::AveragedError;
use crate::linear::LinearSystem;
use crate::model::quarter_car::Coefficients;
use crate::model::sdof::Sdof;
use crate::model::{ModelKind, ParamSet};

/// The model-specific constants of the reduction, built once per point.
#[derive(Debug, Clone, PartialEq)]
pub enum Reduction {
    QuarterCar(Coefficients),
    Sdof(Sdof),
}

/// The frozen-angle linear system and the fast outputs the averaging needs.
#[derive(Debug, Clone, PartialEq)]
pub struct FastSystem {
    pub system: LinearSystem,
    /// ϕ = angle_fluctuation · x, the fast part of the pendulum angle.
    pub angle_fluctuation: DVector<f64>,
    /// Indices of θ' and of the pendulum's relative velocity φ' (ψ' in ch. 2) in x.
    pub theta_dot: usize,
    pub phi_dot: usize,
}

impl Reduction {
    pub fn new(params: &ParamSet) -> Result<Reduction, AveragedError> {
        let reduction = match params.kind() {
            ModelKind::QuarterCar => Reduction::QuarterCar(Coefficients::new(params)),
            ModelKind::Sdof | ModelKind::SdofHarvester => Reduction::Sdof(Sdof::new(params)),
            ModelKind::LangevinCircle => return Err(AveragedError::NotIpva { model: params.kind() }),
        };
        let c22 = reduction.pendulum_damping();
        if c22.is_nan() || c22 <= 0.0 {
            return Err(AveragedError::NoPendulumDamping { model: params.kind(), c22 });
        }
        if reduction.coupling() == 0.0 {
            return Err(AveragedError::NoCoupling { model: params.kind() });
        }
        Ok(reduction)
    }

    /// c22 = 2(ξ_e + ξ_f + ξ_p), the damping of the pendulum's relative motion.
    pub fn pendulum_damping(&self) -> f64 {
        match self {
            Reduction::QuarterCar(c) => c.c22,
            Reduction::Sdof(s) => s.c22,
        }
    }

    /// μ_r η, the coefficient of the momentum identity Q' = −μ_r η sin φ θ'(θ' + φ').
    pub fn coupling(&self) -> f64 {
        match self {
            Reduction::QuarterCar(c) => c.coupling,
            Reduction::Sdof(s) => s.coupling,
        }
    }

    /// The slow angle's gain k = μ_r η / c22: Φ' = −k sin φ θ'(θ' + φ').
    pub fn gain(&self) -> f64 {
        self.coupling() / self.pendulum_damping()
    }

    /// The linear system with the angle frozen at `phi`.
    pub fn frozen(&self, phi: f64) -> FastSystem {
        match self {
            Reduction::QuarterCar(c) => quarter_car(c, phi),
            Reduction::Sdof(s) => sdof(s, phi),
        }
    }
}

/// Eq. 3.2 with the angle frozen: row 3 gives ψ_us'' = (f3 − θ'')/(1 + u), leaving a 2×2
/// system in (θ'', φ''), exactly as `QuarterCar::accelerations` solves it.
fn quarter_car(c: &Coefficients, phi: f64) -> FastSystem {
    let cos = phi.cos();
    let m11 = c.m11_const + 2.0 * c.coupling * cos;
    let m12 = c.m12_const + c.coupling * cos;
    let n = if c.v_c > 0.0 { 6 } else { 5 };
    let (theta, s, theta_dot, phi_dot, psi_us_dot, road) = (0, 1, 2, 3, 4, 5);
    // The forces of eq. 3.2 as linear forms in x.
    let mut f1 = DVector::zeros(n);
    f1[theta] = -1.0;
    f1[theta_dot] = -c.c11;
    f1[phi_dot] = -c.c12;
    let mut f2 = DVector::zeros(n);
    f2[theta_dot] = -c.c12;
    f2[phi_dot] = -c.c22;
    let mut f3 = DVector::zeros(n);
    f3[s] = -c.tire;
    let a11 = m11 - c.inv_1pu;
    let r1 = &f1 - &f3 * c.inv_1pu;
    let inv = 1.0 / (a11 * c.m22 - m12 * m12);
    let theta_acc = (&r1 * c.m22 - &f2 * m12) * inv;
    let phi_acc = (&f2 * a11 - &r1 * m12) * inv;
    let psi_us_acc = (&f3 - &theta_acc) * c.inv_1pu;
    let mut a = DMatrix::zeros(n, n);
    a[(theta, theta_dot)] = 1.0;
    a[(s, psi_us_dot)] = 1.0;
    a.set_row(theta_dot, &theta_acc.transpose());
    a.set_row(phi_dot, &phi_acc.transpose());
    a.set_row(psi_us_dot, &psi_us_acc.transpose());
    let mut b = DVector::zeros(n);
    b[s] = -1.0;
    if n == 6 {
        a[(s, road)] = c.v_c;
        a[(road, road)] = -c.v_c;
        b[road] = 1.0;
    }
    let mut angle = DVector::zeros(n);
    angle[theta_dot] = -m12 / c.c22;
    angle[phi_dot] = -c.m22 / c.c22;
    angle[theta] = -c.c12 / c.c22;
    let system = LinearSystem { a, b, q: c.d, outputs: vec![] };
    FastSystem { system, angle_fluctuation: angle, theta_dot, phi_dot }
}

/// Eq. 4.9–4.10 (eq. 2.6–2.7 in ch. 2) with the angle frozen; the force W acts on the θ row.
fn sdof(m: &Sdof, psi: f64) -> FastSystem {
    use crate::model::Sde;
    let cos = psi.cos();
    let m11 = m.m11_const + 2.0 * m.coupling * cos;
    let m12 = m.m12_const + m.coupling * cos;
    let inv = 1.0 / (m11 * m.m22 - m12 * m12);
    let (theta, theta_dot, psi_dot) = (0, 1, 2);
    let f1 = DVector::from_column_slice(&[-1.0, -m.c11, -m.c12]);
    let f2 = DVector::from_column_slice(&[0.0, -m.c12, -m.c22]);
    let mut a = DMatrix::zeros(3, 3);
    a[(theta, theta_dot)] = 1.0;
    a.set_row(theta_dot, &((&f1 * m.m22 - &f2 * m12) * inv).transpose());
    a.set_row(psi_dot, &((&f2 * m11 - &f1 * m12) * inv).transpose());
    let b = DVector::from_column_slice(&[0.0, m.m22 * inv, -m12 * inv]);
    let angle = DVector::from_column_slice(&[-m.c12 / m.c22, -m12 / m.c22, -m.m22 / m.c22]);
    let system = LinearSystem { a, b, q: m.noise_intensity(), outputs: vec![] };
    FastSystem { system, angle_fluctuation: angle, theta_dot, phi_dot: psi_dot }
}
