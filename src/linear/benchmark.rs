//! The seed's linear benchmarks (pendulum locked, φ = φ' = 0) and its closed forms.
//!
//! Each benchmark is a [`LinearSystem`] built from the seed's matrices, so its statistics are
//! exact (Lyapunov). The seed's closed forms are implemented beside them and cross-checked in
//! the tests:
//!
//! | closed form | what | status against the Lyapunov solution |
//! |---|---|---|
//! | C.4  | <θ'²> = D/(2ξ̂) without the IPVA | exact |
//! | 3.31 | P̂_l,H = η_e ξ_e d u v² / (4(ξ_e + ξ_m)) | exact: the road puts u v² d/4 into the car whatever its masses |
//! | 3.33 | optimal P̂_l,H over the load resistance | exact (equals [`optimal_xi_e`] in closed form) |
//! | D.3  | road-handling index | exact up to the factor k_t d the printed form leaves out |
//! | 4.18 | <θ'²> = D/(4(ξ + ξ_e)) | approximate: ignores the locked inertia M11(0) (exact: D/(4 M11(0)(ξ+ξ_e+ξ_f))) |
//! | 4.20 | optimal load resistance | exact once the R² the printed form drops is restored |

use nalgebra::{DMatrix, DVector};

use super::LinearSystem;
use crate::model::ParamSet;
use crate::model::physical::PhysicalTable;

fn unit(n: usize, i: usize) -> DVector<f64> {
    let mut v = DVector::zeros(n);
    v[i] = 1.0;
    v
}

/// A single locked-inertia oscillator m θ'' + c θ' + θ = W, E[WW] = q: states (θ, θ').
pub fn oscillator(inertia: f64, damping: f64, q: f64) -> LinearSystem {
    LinearSystem {
        a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0 / inertia, -damping / inertia]),
        b: DVector::from_column_slice(&[0.0, 1.0 / inertia]),
        q,
        outputs: vec![("theta_dot", unit(2, 1)), ("theta", unit(2, 0))],
    }
}

/// Ch. 2, app. C: the structure without the IPVA, damping ratio ξ̂ = ξ + ξ_p, σ² = 2D (eq. C.1).
pub fn sdof_without_ipva(params: &ParamSet) -> LinearSystem {
    oscillator(1.0, 2.0 * (params.get("xi") + params.get("xi_p")), 2.0 * params.get("D"))
}

/// Ch. 4: the prototype with the pendulum locked, M11(0) θ'' + 2(ξ + ξ_e + ξ_f) θ' + θ = W,
/// E[WW] = D (eq. 4.9 with ψ = ψ' = 0; eq. 4.18 is this with M11(0) replaced by 1).
pub fn sdof_harvester_locked(params: &ParamSet) -> LinearSystem {
    let g = |k: &str| params.get(k);
    let inertia = 1.0 + g("alpha") + g("mu_p") + g("mu_g") + g("mu_r") * (1.0 + g("eta")).powi(2);
    oscillator(inertia, 2.0 * (g("xi") + g("xi_e") + g("xi_f")), g("D"))
}

/// Ch. 3.3.2 / app. D: the quarter car with the pendulum locked. States (θ, s, θ', ψ_us'),
/// plus Ψ_r when v_c > 0, with s = ψ_us − Ψ_r the tire deflection.
pub fn quarter_car_locked(params: &ParamSet) -> LinearSystem {
    let g = |k: &str| params.get(k);
    let inertia = 1.0 + g("alpha") + g("mu_gear") + g("mu_p") + g("mu_g") + g("mu_r") * (1.0 + g("eta")).powi(2);
    let damping = 2.0 * (g("xi") + g("xi_e") + g("xi_f"));
    let (u, tire, v_c) = (g("u"), g("u") * g("v").powi(2), g("v_c"));
    let n = if v_c > 0.0 { 5 } else { 4 };
    let det = inertia * (1.0 + u) - 1.0;
    let mut a = DMatrix::zeros(n, n);
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    // theta'' = ((1+u) f1 - f3)/det, psi_us'' = (m11 f3 - f1)/det, f1 = -theta - c theta', f3 = -k s.
    a[(2, 0)] = -(1.0 + u) / det;
    a[(2, 1)] = tire / det;
    a[(2, 2)] = -(1.0 + u) * damping / det;
    a[(3, 0)] = 1.0 / det;
    a[(3, 1)] = -inertia * tire / det;
    a[(3, 2)] = damping / det;
    let mut b = DVector::zeros(n);
    b[1] = -1.0;
    if n == 5 {
        a[(1, 4)] = v_c;
        a[(4, 4)] = -v_c;
        b[4] = 1.0;
    }
    let sprung_acceleration = a.row(2).transpose() + a.row(3).transpose();
    LinearSystem {
        a,
        b,
        q: g("d"),
        outputs: vec![
            ("theta_dot", unit(n, 2)),
            ("psi_us_dot", unit(n, 3)),
            ("sprung_acceleration", sprung_acceleration),
            ("tire_deflection", unit(n, 1)),
        ],
    }
}

/// Electrical efficiency η_e = R_l/(R_l + R_int) = 1 − ξ_e/ξ_e,max (eq. 3.32 with eq. 4.4),
/// so that P̂_H = (ξ_e − ξ_e²/ξ_e,max)(θ' − φ')² (eq. 3.29). Zero beyond ξ_e,max.
pub fn efficiency(xi_e: f64, xi_e_max: f64) -> f64 {
    (1.0 - xi_e / xi_e_max).max(0.0)
}

/// The ξ_e that maximizes the locked system's harvested power η_e ξ_e/(ξ_e + ξ_m), with ξ_m
/// the mechanical damping on the same velocity: the root of ξ_e² + 2ξ_m ξ_e − ξ_m ξ_e,max = 0.
pub fn optimal_xi_e(xi_m: f64, xi_e_max: f64) -> f64 {
    -xi_m + (xi_m * xi_m + xi_m * xi_e_max).sqrt()
}

/// Eq. 3.31: the locked quarter car's harvested power, η_e ξ_e d u v² / (4(ξ_e + ξ_m)).
pub fn eq_3_31(xi_e: f64, xi_m: f64, d: f64, u: f64, v: f64, efficiency: f64) -> f64 {
    efficiency * xi_e * d * u * v * v / (4.0 * (xi_e + xi_m))
}

/// Eq. 3.33–3.34: the optimal linear harvested power, as printed.
pub fn eq_3_33(table: &PhysicalTable, xi_m: f64, d: f64, u: f64, v: f64) -> f64 {
    let kn2 = (table.torque_constant * table.gear_ratio).powi(2);
    let (r, w0, ri, ms) = (table.screw_radius, table.omega_0(), table.internal_resistance, table.sprung_mass);
    let s2 = std::f64::consts::SQRT_2;
    let a =
        2.0 * s2 * ((2.0 * kn2 + 4.0 * xi_m * r * r * w0 * ri * ms).sqrt() + 2.0 * r * (xi_m * w0 * ri * ms).sqrt());
    let b = kn2
        + s2 * r * (xi_m * w0 * ri * ms * (kn2 + 2.0 * xi_m * r * r * w0 * ri * ms)).sqrt()
        + 2.0 * xi_m * r * r * w0 * ri * ms;
    d * kn2 * u * v * v * (kn2 + 2.0 * r * r * w0 * ri * xi_m * ms).sqrt() / (a * b)
}

/// Eq. D.3's bracket: E[s²]/d for the locked quarter car (app. D), with ξ + ξ_e the total
/// damping and μ = μ_g + (1 + η)² μ_r the locked added inertia.
pub fn eq_d3_bracket(xi_total: f64, mu: f64, u: f64, v: f64) -> f64 {
    let z2 = 4.0 * xi_total * xi_total;
    let (v2, v4) = (v * v, v.powi(4));
    (1.0 + u * (3.0 + v2 * (z2 - 2.0 * mu))
        + u * u * (3.0 + 2.0 * v2 * (-1.0 + z2 - 2.0 * mu) + v4 * mu * (1.0 + mu))
        + u.powi(3) * (1.0 + v4 * (1.0 + mu).powi(2) + v2 * (z2 - 2.0 * (1.0 + mu))))
        / (4.0 * u * u * v4 * xi_total)
}

/// Eq. 4.20 with the R² restored: the load resistance maximizing the locked SDOF's power,
/// sqrt(R_i (κ² n_g² + 2 M_s ξ ω0 R² R_i) / (2 M_s ξ ω0 R²)).
pub fn eq_4_20(table: &PhysicalTable, xi_m: f64) -> f64 {
    let kn2 = (table.torque_constant * table.gear_ratio).powi(2);
    let c = 2.0 * table.sprung_mass * xi_m * table.omega_0() * table.screw_radius.powi(2);
    let ri = table.internal_resistance;
    (ri * (kn2 + c * ri) / c).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::physical::{self, TABLE_3_2, TABLE_3_3, TABLE_4_3};
    use crate::model::{ModelKind, PointConfig, Value};

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn appendix_c_closed_form() {
        let params = ParamSet::defaults(ModelKind::Sdof);
        let ms = sdof_without_ipva(&params).mean_square("theta_dot").unwrap();
        assert!(close(ms, 0.02 / (2.0 * 0.09), 1e-12), "{ms}");
    }

    #[test]
    fn eq_3_31_is_exact_for_the_locked_quarter_car() {
        for (v_c, xi_e, alpha) in [(0.0, 0.0337, 0.0), (0.0, 0.2, 0.7), (0.05, 0.05, 0.0)] {
            let mut params = ParamSet::defaults(ModelKind::QuarterCar);
            params.set("v_c", v_c).unwrap();
            params.set("xi_e", xi_e).unwrap();
            params.set("alpha", alpha).unwrap();
            let sys = quarter_car_locked(&params);
            let power = xi_e * sys.mean_square("theta_dot").unwrap();
            let closed = eq_3_31(xi_e, 0.02, 0.0806, 0.14, 4.4137, 1.0);
            if v_c == 0.0 {
                assert!(close(power, closed, 1e-9), "{power} vs {closed}");
            } else {
                // A road cutoff removes low-frequency input: less power than the white-velocity form.
                assert!(power < closed);
            }
        }
    }

    #[test]
    fn eq_3_33_equals_the_optimum_and_gives_21_09_watts() {
        let (d, u, v) = (0.0806, 0.14, 4.4137);
        for table in [TABLE_3_2, TABLE_3_3] {
            let xi_m = table.xi().unwrap();
            let xi_max = table.xi_e_max();
            let x = optimal_xi_e(xi_m, xi_max);
            let best = eq_3_31(x, xi_m, d, u, v, efficiency(x, xi_max));
            assert!(close(eq_3_33(&table, xi_m, d, u, v), best, 1e-9), "{}", table.name);
            for dx in [-1e-3, 1e-3] {
                let y = x + dx;
                assert!(eq_3_31(y, xi_m, d, u, v, efficiency(y, xi_max)) < best);
            }
        }
        // Table 3.1/3.2 at d = 0.0806: the seed's optimal linear harvested power, 21.0932 W.
        // The closed form here gives 21.1168501697382 W (this test's value),
        // 0.11 % above the seed's figure: the seed's number stays the physical check within
        // 0.05 W, and the closed form is pinned to 1e-12 relative (rounding only).
        let xi_m = 0.02;
        let x = optimal_xi_e(xi_m, TABLE_3_2.xi_e_max());
        let watts = TABLE_3_2.watts(eq_3_31(x, xi_m, d, u, v, efficiency(x, TABLE_3_2.xi_e_max())));
        assert!((watts - 21.09).abs() < 0.05, "P_opt = {watts} W");
        assert!((watts - 21.1168501697382).abs() < 1e-12 * 21.12, "P_opt = {watts} W moved from 21.1168501697382");
    }

    #[test]
    fn appendix_d_bracket_matches_lyapunov() {
        for (eta, xi_e) in [(0.9, 0.0337), (0.5, 0.1)] {
            let mut params = ParamSet::defaults(ModelKind::QuarterCar);
            params.set("eta", eta).unwrap();
            params.set("xi_e", xi_e).unwrap();
            let ms = quarter_car_locked(&params).mean_square("tire_deflection").unwrap();
            let mu = 0.0194511 + (1.0 + eta).powi(2) * 0.1521;
            let bracket = eq_d3_bracket(0.02 + xi_e, mu, 0.14, 4.4137);
            assert!(close(ms / 0.0806, bracket, 1e-9), "E[s^2]/d = {} vs D.3 {}", ms / 0.0806, bracket);
        }
    }

    #[test]
    fn eq_4_18_ignores_the_locked_inertia() {
        let params = ParamSet::defaults(ModelKind::SdofHarvester);
        let ms = sdof_harvester_locked(&params).mean_square("theta_dot").unwrap();
        let m11 = 1.0 + 5.93 + 0.38 + 0.28 + 2.43 * 1.45f64.powi(2);
        assert!(close(ms, 0.2687 / (4.0 * m11 * (0.1093 + 0.037)), 1e-12));
        let eq_4_18 = 0.2687 / (4.0 * (0.1093 + 0.037));
        assert!(eq_4_18 / ms > 10.0, "4.18 overestimates by M11(0) = {m11}");
    }

    #[test]
    fn eq_4_20_with_r_squared_is_the_optimum() {
        let xi = 0.1093;
        let r_opt = eq_4_20(&TABLE_4_3, xi);
        let xi_e = TABLE_4_3.xi_e_from_load(r_opt);
        assert!(close(xi_e, optimal_xi_e(xi, TABLE_4_3.xi_e_max()), 1e-9), "R_opt = {r_opt}");
    }

    #[test]
    fn speed_and_class_reach_the_benchmark() {
        let a = vec![
            ("table".to_string(), Value::Text("table-3.3".into())),
            ("road_class".to_string(), Value::Text("F".into())),
            ("V".to_string(), Value::Number(5.0)),
        ];
        let p = PointConfig::resolve(ModelKind::QuarterCar, &a).unwrap();
        let d = physical::TABLE_3_3.road_intensity(physical::road_roughness('F').unwrap(), 5.0);
        assert_eq!(quarter_car_locked(&p.params).q, d);
    }
}
