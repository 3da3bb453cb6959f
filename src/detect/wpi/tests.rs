//! Tests of the transcription on systems with known answers, and of the detector's BCs.

use super::dynamics::{ControlledSystem, Oscillator, PHI, QuarterCarPath};
use super::transcription::{Initial, NewtonSettings, Problem};
use super::{Boundary, WpiSettings, evaluate};
use crate::model::{ModelKind, ParamSet};

fn quarter_car(eta: f64) -> ParamSet {
    let mut p = ParamSet::defaults(ModelKind::QuarterCar);
    p.set("eta", eta).unwrap();
    p
}

/// The KKT matrix must be the exact Jacobian of the residual: compare K·v with a central
/// difference of the residual along v at a non-trivial point (quarter car, all couplings on).
#[test]
fn kkt_matrix_is_the_exact_jacobian_of_the_euler_lagrange_residual() {
    let system = QuarterCarPath::new(&quarter_car(0.9));
    for initial in [
        Initial::Fixed([0.1, -0.2, 0.0, 0.3, 0.0, 0.1]),
        Initial::Linear([0.01, 0.02, -0.03, 0.0, 0.01, 0.0]),
        Initial::Pseudo([0.02, -0.01, 0.03, 0.01, 0.0, -0.02]),
    ] {
        let p = Problem {
            system: &system,
            horizon: 2.0,
            intervals: 8,
            initial,
            terminal: [0.0, 0.4, 0.0, 0.0, 0.0, 0.0],
            free_terminal: [false; 6],
        };
        let n = p.unknowns();
        let z: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 0.77).sin()).collect();
        let v: Vec<f64> = (0..n).map(|i| ((i as f64) * 1.31).cos()).collect();
        let kv = p.jacobian_times(&z, &v);
        let eps = 1e-6;
        let shifted = |s: f64| {
            let zz: Vec<f64> = z.iter().zip(&v).map(|(a, b)| a + s * b).collect();
            p.residual(&zz)
        };
        let (rp, rm) = (shifted(eps), shifted(-eps));
        for i in 0..n {
            let fd = (rp[i] - rm[i]) / (2.0 * eps);
            assert!((fd - kv[i]).abs() < 1e-6 * (1.0 + fd.abs()), "row {i}: {fd} vs {}", kv[i]);
        }
    }
}

/// Exact finite-horizon answer for the oscillator from rest: S = ½ x_fᵀ G(T)⁻¹ x_f with the
/// controllability Gramian G' = A G + G Aᵀ + d b bᵀ, G(0) = 0 (fine RK4).
fn oscillator_exact_action(o: &Oscillator, horizon: f64, xf: [f64; 2]) -> f64 {
    let a = [[0.0, 1.0], [-1.0, -2.0 * o.zeta]];
    let rhs = |g: &[[f64; 2]; 2]| -> [[f64; 2]; 2] {
        std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let ag: f64 = (0..2).map(|k| a[i][k] * g[k][j]).sum();
                let ga: f64 = (0..2).map(|k| g[i][k] * a[j][k]).sum();
                ag + ga + if i == 1 && j == 1 { o.d } else { 0.0 }
            })
        })
    };
    let steps = 20000;
    let h = horizon / steps as f64;
    let mut g = [[0.0; 2]; 2];
    let add = |g: &[[f64; 2]; 2], s: f64, k: &[[f64; 2]; 2]| -> [[f64; 2]; 2] {
        std::array::from_fn(|i| std::array::from_fn(|j| g[i][j] + s * k[i][j]))
    };
    for _ in 0..steps {
        let k1 = rhs(&g);
        let k2 = rhs(&add(&g, 0.5 * h, &k1));
        let k3 = rhs(&add(&g, 0.5 * h, &k2));
        let k4 = rhs(&add(&g, h, &k3));
        g = std::array::from_fn(|i| {
            std::array::from_fn(|j| g[i][j] + h / 6.0 * (k1[i][j] + 2.0 * k2[i][j] + 2.0 * k3[i][j] + k4[i][j]))
        });
    }
    let det = g[0][0] * g[1][1] - g[0][1] * g[1][0];
    let inv = [[g[1][1] / det, -g[0][1] / det], [-g[1][0] / det, g[0][0] / det]];
    0.5 * (0..2).map(|i| (0..2).map(|j| xf[i] * inv[i][j] * xf[j]).sum::<f64>()).sum::<f64>()
}

/// Linear Gaussian oscillator, both ends pinned: the action converges to the exact
/// finite-horizon value at second order, and for a long horizon equals ½ yᵀP⁻¹y with the
/// Lyapunov covariance P = d/(4ζ) I.
#[test]
fn oscillator_action_converges_at_second_order_to_the_gaussian_exponent() {
    let o = Oscillator { zeta: 0.2, d: 0.3 };
    let xf = [0.7, -0.4];
    let horizon = 40.0;
    let exact = oscillator_exact_action(&o, horizon, xf);
    let stationary = 0.5 * (4.0 * o.zeta / o.d) * (xf[0] * xf[0] + xf[1] * xf[1]);
    assert!((exact - stationary).abs() < 1e-5 * stationary, "{exact} vs {stationary}");
    let mut errors = Vec::new();
    for intervals in [150, 300, 600] {
        let p = Problem {
            system: &o,
            horizon,
            intervals,
            initial: Initial::Fixed([0.0; 2]),
            terminal: xf,
            free_terminal: [false; 2],
        };
        let path = p.solve(Vec::new(), &NewtonSettings::default()).unwrap();
        assert!(path.iterations <= 2, "linear problem: one Newton step");
        errors.push((p.action(&path.z) - exact).abs());
    }
    let order = (errors[0] / errors[1]).log2();
    let order2 = (errors[1] / errors[2]).log2();
    assert!(order > 1.8 && order2 > 1.8, "orders {order} {order2}, errors {errors:?}");
    // The errors are 4.4e-8, 1.0e-8 and 2.6e-9 (3.0e-9 relative) on 150, 300 and 600
    // intervals: second order, so 600 intervals are within 1e-8.
    assert!(errors[2] < 1e-8 * exact, "{errors:?} of {exact}");
}

/// A Gaussian stationary start makes S(x_f) = ½ x_fᵀ P⁻¹ x_f at any horizon (the stationary
/// density propagates to itself), and the terminal multiplier is its gradient. The
/// transcription reproduces this quadratic exactly (S and S' are off by 3e-14 and S'' by
/// 6.6e-9 relative on 400 intervals), so what is left is the Newton residual (1e-10) and
/// rounding: 1e-10 for S and S', 1e-7 for S''.
#[test]
fn stationary_start_reproduces_the_stationary_density_at_any_horizon() {
    let o = Oscillator { zeta: 0.15, d: 0.2 };
    let w = 4.0 * o.zeta / o.d;
    let xf = [0.5, 0.3];
    let p = Problem {
        system: &o,
        horizon: 5.0,
        intervals: 400,
        initial: Initial::Quadratic([[w, 0.0], [0.0, w]]),
        terminal: xf,
        free_terminal: [false; 2],
    };
    let path = p.solve(Vec::new(), &NewtonSettings::default()).unwrap();
    let sens = p.sensitivity(&path, 0, true).unwrap();
    let exact = 0.5 * w * (xf[0] * xf[0] + xf[1] * xf[1]);
    assert!((sens.s - exact).abs() < 1e-10 * exact, "{} vs {exact}", sens.s);
    assert!((sens.ds - w * xf[0]).abs() < 1e-10 * w, "{} vs {}", sens.ds, w * xf[0]);
    assert!((sens.multiplier - sens.ds).abs() < 1e-8);
    assert!((sens.d2s - w).abs() < 1e-7 * w, "{} vs {w}", sens.d2s);
}

/// S' and S'' of the action alone (eq. 3.23–3.24, from the path sensitivities) and of the
/// whole objective (S' = −ν, the terminal multiplier) against finite differences in the
/// terminal angle, on the seed's nonlinear quarter-car path (eta = 0.9).
#[test]
fn terminal_sensitivities_match_finite_differences_of_the_action() {
    let params = quarter_car(0.9);
    let settings = WpiSettings { horizon: 10.0, ..WpiSettings::default() };
    let (z, c, horizon, intervals) = super::algorithm::seed_path(&params, &settings).unwrap();
    let system = QuarterCarPath::new(&params);
    let solve = |phi_f: f64, with_cost: bool| {
        let p = Problem {
            system: &system,
            horizon,
            intervals,
            initial: Initial::Linear(c),
            terminal: [0.0, phi_f, 0.0, 0.0, 0.0, 0.0],
            free_terminal: [false; 6],
        };
        let path = p.solve(z.clone(), &NewtonSettings::default()).unwrap();
        p.sensitivity(&path, PHI, with_cost).unwrap()
    };
    for with_cost in [false, true] {
        let s0 = solve(0.0, with_cost);
        let delta = 1e-3;
        let (sp, sm) = (solve(delta, with_cost), solve(-delta, with_cost));
        let fd1 = (sp.s - sm.s) / (2.0 * delta);
        let fd2 = (sp.s + sm.s - 2.0 * s0.s) / (delta * delta);
        let scale = fd1.abs() + fd2.abs() * delta;
        assert!((s0.ds - fd1).abs() < 1e-4 * scale, "S' {} vs {fd1}", s0.ds);
        assert!((s0.d2s - fd2).abs() < 1e-3 * fd2.abs().max(1e-6), "S'' {} vs {fd2}", s0.d2s);
        if with_cost {
            assert!((s0.multiplier - s0.ds).abs() < 1e-6 * s0.ds.abs().max(1e-9));
        }
    }
}

/// The linearization at rest conserves the pendulum momentum
/// Q = M12(0) θ' + M22 φ' + c12 θ + c22 φ (row 2 of eq. 3.2 has no stiffness and no road
/// input): wᵀJ = 0 and wᵀb = 0. So from rest no first-order path reaches (rest, φ_f ≠ 0), and
/// the KKT matrix of the rest path is singular: the pinned BC has no curvature at φ_f = 0 in
/// this formulation, and the detector says so instead of returning a number. With the
/// stationary start φ(0) is free, the path to (rest, φ_f) is rest at φ_f, and S ≡ 0: flat.
#[test]
fn rest_path_is_singular_because_the_linear_pendulum_momentum_is_conserved() {
    let params = quarter_car(0.9);
    let system = QuarterCarPath::new(&params);
    let (_, j) = system.drift_jacobian(&[0.0; 6]);
    let g = |k: &str| params.get(k);
    let (eta, mu_r, mu_g) = (g("eta"), g("mu_r"), g("mu_g"));
    let m12 = eta * mu_r * (eta + 1.0) - mu_g;
    let m22 = eta * eta * mu_r + mu_g;
    let c12 = -2.0 * g("xi_e");
    let c22 = 2.0 * g("xi_e");
    let w = [c12, c22, 0.0, m12, m22, 0.0];
    for col in 0..6 {
        let wj: f64 = w.iter().zip(&j).map(|(w, row)| w * row[col]).sum();
        assert!(wj.abs() < 1e-12, "column {col}: {wj}");
    }
    assert_eq!((0..6).map(|r| w[r] * system.gain()[r]).sum::<f64>(), 0.0);
    let rest = WpiSettings { boundary: Boundary::Rest, horizon: 10.0, ..WpiSettings::default() };
    let r = evaluate(&params, &rest);
    assert!(matches!(r, Err(super::WpiError::Singular(_))), "{r:?}");
    for eta in [0.5, 0.9] {
        let stationary = WpiSettings { boundary: Boundary::Stationary, ..rest.clone() };
        let s = evaluate(&quarter_car(eta), &stationary).unwrap();
        assert_eq!(s.sign, 0, "eta {eta}: {s:?}");
        assert!(s.action.abs() < 1e-12 && s.ds.abs() < 1e-9 && s.d2s.abs() < 1e-8);
    }
}

/// The seed's procedure converges from its backward integration and gives a finite β. Its
/// numbers are pinned as this test computes them (there is no reference to
/// hold them to; see `seed_boundary_answer_depends_on_the_continuation_history`): the horizon
/// shortened to 6.5536 on 400 intervals, p''/p = 0.00204926787613341 and β = −1.10793676468571,
/// to 1e-6 relative (the Newton residual tolerance is 1e-10 against an action of 1.1e-3).
#[test]
fn seed_procedure_converges() {
    let settings = WpiSettings { horizon: 20.0, ..WpiSettings::default() };
    let r = evaluate(&quarter_car(0.9), &settings).unwrap();
    assert!(r.beta.is_finite() && r.sign != 0, "{r:?}");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs();
    assert_eq!((r.sign, r.intervals), (1, 400), "{r:?}");
    assert!(
        close(r.horizon, 6.5536) && close(r.curvature, 0.00204926787613341) && close(r.beta, -1.10793676468571),
        "{r:?}"
    );
    let _ = r.max_state;
    let _: &dyn ControlledSystem<6> = &QuarterCarPath::new(&quarter_car(0.9));
}

/// Compared with Monte Carlo (`ipva point`, 2000 realizations, Heun dt 0.02: eta = 0.5
/// monomodal, d²p/dφ² = −0.35 ± 0.02; eta = 0.9 bimodal, +0.17 ± 0.015), the seed's boundary
/// conditions at τ_f = 10 call both points monomodal when each is solved from its own first
/// solution, and eta = 0.9 bimodal when it is reached by continuation from eta = 0.5: the
/// answer depends on the continuation history (through the fixed τ = 0 costate and the
/// shortened horizon), so it is not a property of the parameter point. Pinned here as
/// measured, so that a change in the solver that alters it is noticed, with the curvatures
/// p''/p (−0.00790591213182162, −0.0659728379544093, +0.0134673840205150, as this test
/// computes them) to 1e-6 relative (the Newton residual tolerance 1e-10 against actions of
/// 3e-3 to 4e-3).
#[test]
fn seed_boundary_answer_depends_on_the_continuation_history() {
    let settings = WpiSettings { horizon: 10.0, ..WpiSettings::default() };
    let at = |eta: f64| evaluate(&quarter_car(eta), &settings).unwrap();
    let (low, high) = (at(0.5), at(0.9));
    assert_eq!((low.sign, high.sign), (-1, -1), "{low:?} {high:?}");
    let line = super::scan(&quarter_car(0.5), "eta", &[0.5, 0.6, 0.7, 0.8, 0.9], &settings).unwrap();
    let continued = line.last().unwrap().result.as_ref().unwrap();
    assert_eq!(continued.sign, 1, "{continued:?}");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs();
    for (r, want) in [(&low, -0.00790591213182162), (&high, -0.0659728379544093), (continued, 0.0134673840205150)] {
        assert!(close(r.curvature, want), "p''/p {} moved from {want}: {r:?}", r.curvature);
    }
}

/// A grid line of resolved parameter sets is the same continuation as a scan in the one
/// parameter that differs, point for point; with two parameters differing between
/// neighbours each is continued in turn and the line still converges.
#[test]
fn scan_over_parameter_sets_is_the_scan_in_the_parameter_that_differs() {
    let settings = WpiSettings { horizon: 10.0, ..WpiSettings::default() };
    let values = [0.5, 0.7, 0.9];
    let line = super::scan(&quarter_car(0.5), "eta", &values, &settings).unwrap();
    let sets: Vec<ParamSet> = values.iter().map(|&e| quarter_car(e)).collect();
    let grid = super::scan_sets(&sets, &settings).unwrap();
    for (a, b) in line.iter().zip(&grid) {
        let (a, b) = (a.result.as_ref().unwrap(), b.as_ref().unwrap());
        assert_eq!(
            (a.sign, a.curvature.to_bits(), a.horizon.to_bits()),
            (b.sign, b.curvature.to_bits(), b.horizon.to_bits())
        );
    }
    let mut two = sets.clone();
    for (i, p) in two.iter_mut().enumerate() {
        p.set("xi_e", 0.03 + 0.005 * i as f64).unwrap();
    }
    let both = super::scan_sets(&two, &settings).unwrap();
    assert!(both.iter().all(|r| r.as_ref().is_ok_and(|p| p.curvature.is_finite())), "{both:?}");
}

/// The seed's converged path at eta = 0.9 on a short horizon: the system, the unknowns, the
/// linear initial cost, the horizon and the intervals.
fn seed_fixture(horizon: f64, step: f64) -> (QuarterCarPath, Vec<f64>, [f64; 6], f64, usize) {
    let params = quarter_car(0.9);
    let settings = WpiSettings { horizon, step, ..WpiSettings::default() };
    let (z, c, horizon, intervals) = super::algorithm::seed_path(&params, &settings).unwrap();
    (QuarterCarPath::new(&params), z, c, horizon, intervals)
}

/// The seed's problem on that path: the costate held at τ = 0, every state pinned at rest.
fn joint_problem(
    system: &QuarterCarPath,
    c: [f64; 6],
    horizon: f64,
    intervals: usize,
) -> Problem<'_, QuarterCarPath, 6> {
    Problem { system, horizon, intervals, initial: Initial::Linear(c), terminal: [0.0; 6], free_terminal: [false; 6] }
}

/// The seed's sensitivities (eq. 3.17–3.22, `sensitivity = "seed"`) are derivatives of the
/// terminal-value flow: integrate the Pontryagin system x' = f − d b bᵀp, p' = −Jᵀp backward
/// from x(τ_f) = δ e_φ with the converged path's terminal costate held (p(τ_f) = ν), by RK4 on
/// a mesh 8 times finer than the transcription's, take S(δ) = ∫ n²/(2d) (n = −d bᵀp), and
/// difference in δ. Both are second-order discretizations of one flow (h = 0.005 against
/// 0.000625 over τ_f ≈ 2), so they agree to O(h²) relative; the boundary-value sensitivity
/// of the same path (τ = 0 costates held instead) is a different number, and the test checks
/// that it is told apart.
#[test]
fn seed_sensitivity_is_the_derivative_of_the_terminal_value_flow() {
    let (system, z, c, horizon, intervals) = seed_fixture(2.0, 0.005);
    let problem = joint_problem(&system, c, horizon, intervals);
    let path = super::transcription::Transcribed { z: z.clone(), iterations: 0, residual: 0.0 };
    let seed = problem.terminal_value_sensitivity(&path, PHI).unwrap();
    let bvp = problem.sensitivity(&path, PHI, false).unwrap();
    let p_f = problem.terminal_multiplier(&z);
    let (d, b) = (system.intensity(), system.gain());
    let flow_action = |delta: f64| -> f64 {
        let lagrangian = |q: &[f64; 12]| {
            let n = -d * (0..6).map(|i| b[i] * q[6 + i]).sum::<f64>();
            n * n / (2.0 * d)
        };
        let steps = 8 * intervals;
        let h = -horizon / steps as f64;
        let mut q = [0.0; 12];
        q[PHI] = delta;
        q[6..].copy_from_slice(&p_f);
        // Simpson's rule over the RK4 nodes (steps is even).
        let mut integral = lagrangian(&q);
        for k in 1..=steps {
            q = super::dynamics::rk4_step(&q, h, |q| super::dynamics::pontryagin_rhs(&system, q));
            let weight = if k == steps {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            integral += weight * lagrangian(&q);
        }
        integral * horizon / steps as f64 / 3.0
    };
    let delta = 1e-3;
    let (s0, sp, sm) = (flow_action(0.0), flow_action(delta), flow_action(-delta));
    let fd1 = (sp - sm) / (2.0 * delta);
    let fd2 = (sp + sm - 2.0 * s0) / (delta * delta);
    eprintln!(
        "S {} vs {s0}; S' {} vs {fd1} (bvp {}); S'' {} vs {fd2} (bvp {})",
        seed.s, seed.ds, bvp.ds, seed.d2s, bvp.d2s
    );
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * b.abs();
    assert!(close(seed.s, s0, 1e-4), "S {} vs the flow's {s0}", seed.s);
    assert!(close(seed.ds, fd1, 1e-3), "S' {} vs {fd1}", seed.ds);
    assert!(close(seed.d2s, fd2, 1e-3), "S'' {} vs {fd2}", seed.d2s);
    assert!(!close(bvp.d2s, fd2, 1e-2), "the BVP sensitivity {} should differ from the flow's {fd2}", bvp.d2s);
}

/// `horizon_s` is physical time: τ_f = ω₀ t with ω₀ = √(k_s/M_s) of the point's table
/// (eq. 3.1; table 3.2: √(90963/374) = 15.5955 rad/s, so the seed's "50 seconds" is τ_f = 779.8);
/// without a table it is refused, and `tau_f` stays as given.
#[test]
fn horizon_in_seconds_is_omega_0_times_t() {
    let table = crate::model::physical::TABLE_3_2;
    let omega_0 = (90963.0f64 / 374.0).sqrt();
    assert!((table.omega_0() - omega_0).abs() < 1e-12);
    let s = super::WpiOptions { horizon_s: Some(50.0), ..Default::default() }.apply(WpiSettings::default()).unwrap();
    let at = s.for_table(Some(table.omega_0())).unwrap();
    assert!((at.horizon - 50.0 * omega_0).abs() < 1e-9 && (at.horizon - 779.77).abs() < 0.01, "{}", at.horizon);
    assert!(matches!(s.for_table(None), Err(super::WpiError::Setting { .. })));
    let plain = WpiSettings::default().for_table(Some(omega_0)).unwrap();
    assert_eq!(plain.horizon, 50.0);
    // A dimensionless tau_f given after it (`ipva wpi SPEC --tau-f` over the spec's horizon_s)
    // replaces the horizon in seconds.
    let s = super::WpiOptions { tau_f: Some(12.0), ..Default::default() }.apply(s).unwrap();
    assert_eq!(s.horizon_seconds, None);
    assert_eq!(s.for_table(Some(omega_0)).unwrap().horizon, 12.0);
}

/// The marginal variant (only φ pinned at τ_f): from a pinned rest start the exponent has its
/// minimum S = 0 at φ_f = 0 whatever the parameters (the rest path itself), so it can only say
/// monomodal; from the Gaussian stationary start the rest path at φ_f costs nothing, so S ≡ 0
/// and the sign is 0 (flat); and with the seed's linear initial cost the problem has no
/// minimum (a free start and a free end make cᵀx(0) unbounded), so Newton fails.
#[test]
fn marginal_variant_is_degenerate_along_phi() {
    use super::Terminal;
    let base = WpiSettings { horizon: 10.0, terminal: Terminal::Marginal, ..WpiSettings::default() };
    for eta in [0.5, 0.9] {
        let rest = evaluate(&quarter_car(eta), &WpiSettings { boundary: Boundary::Rest, ..base.clone() }).unwrap();
        assert!(rest.action.abs() < 1e-12 && rest.ds.abs() < 1e-9, "{rest:?}");
        assert!(rest.d2s > 0.0 && rest.sign == -1, "eta {eta}: {rest:?}");
        let flat =
            evaluate(&quarter_car(eta), &WpiSettings { boundary: Boundary::Stationary, ..base.clone() }).unwrap();
        assert_eq!(flat.sign, 0, "eta {eta}: {flat:?}");
        assert!(flat.action.abs() < 1e-12 && flat.d2s.abs() < 1e-8, "{flat:?}");
    }
    assert!(evaluate(&quarter_car(0.9), &base).is_err(), "seed BC with free terminal states has no minimum");
}

/// The map from the seed's pseudo-states (λ, λ') to ipva's costate
/// (`QuarterCarPath::costate_from_pseudo`) is the Ostrogradsky relation of eq. 3.12, so along
/// any converged path the λ' it recovers from the position costates must be the time derivative
/// of the λ it recovers from the velocity costates. Checked on the seed's path at eta = 0.9
/// (τ_f = 4, h = 0.01) with central differences of λ between interval midpoints: O(h²), and
/// at 1e-3 of max|λ'| (a wrong sign or a missing term in the map is an O(1) error). Also: the
/// inverse map recovers the pseudo-states, and holding them (`pseudo_states = "seed"`) solves
/// the first solution (ξ_e = 0) to the same path as holding the costate (they agree at its
/// x(0)), and a different one once the continuation moves x(0).
#[test]
fn seed_pseudo_states_are_the_ostrogradsky_momenta_along_the_path() {
    let (system, z, c, horizon, intervals) = seed_fixture(4.0, 0.01);
    let problem = joint_problem(&system, c, horizon, intervals);
    let params = quarter_car(0.9);
    let settings = WpiSettings { horizon: 4.0, step: 0.01, ..WpiSettings::default() };
    let h = problem.step();
    let pseudo: Vec<[f64; 6]> = (0..intervals)
        .map(|k| {
            let (a, b) = (problem.state(&z, k), problem.state(&z, k + 1));
            let mid: [f64; 6] = std::array::from_fn(|i| 0.5 * (a[i] + b[i]));
            let mi = problem.mu_index(k);
            let mu: [f64; 6] = std::array::from_fn(|i| z[mi + i]);
            let p = system.pseudo_from_costate(&mid, &mu).unwrap();
            let back = system.costate_from_pseudo(&mid, &p);
            assert!(back.iter().zip(&mu).all(|(x, y)| (x - y).abs() < 1e-12 * (1.0 + y.abs())));
            p
        })
        .collect();
    let scale = pseudo.iter().flat_map(|p| p[3..].iter()).fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0);
    let mut worst = 0.0f64;
    for k in 1..intervals - 1 {
        for j in 0..3 {
            let derivative = (pseudo[k + 1][j] - pseudo[k - 1][j]) / (2.0 * h);
            worst = worst.max((derivative - pseudo[k][3 + j]).abs());
        }
    }
    assert!(worst < 1e-3 * scale, "lambda' from the costates vs d lambda/dtau: {worst:e} of {scale:e}");
    let held = WpiSettings { pseudo_states: super::PseudoStates::Seed, ..settings.clone() };
    let mut first = params.clone();
    first.set("xi_e", 0.0).unwrap();
    let (a, b) = (evaluate(&first, &settings).unwrap(), evaluate(&first, &held).unwrap());
    assert!((a.action - b.action).abs() < 1e-9 * a.action.abs(), "{a:?} {b:?}");
    // Continued to xi_e = 0.0337, x(0) moves and the two choices are different problems
    // (at this commit S = 2.89e-4 holding the costate, 3.82e-4 holding (λ, λ')).
    let (a, b) = (evaluate(&params, &settings).unwrap(), evaluate(&params, &held).unwrap());
    assert!((a.action - b.action).abs() > 0.1 * a.action.abs(), "{a:?} {b:?}");
}
