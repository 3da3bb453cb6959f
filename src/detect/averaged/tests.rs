//! Tests of the averaged reduction: the frozen-angle system against the locked benchmark and
//! the momentum identity, the Fokker–Planck solution's normalization, zero flux and a closed
//! form, and the verdict on committed Monte Carlo points with a clear class.

use super::fast::Reduction;
use super::fokker_planck::{CircleFpe, SlowProfile};
use super::slow::SlowCoefficients;
use super::*;
use crate::model::{ModelKind, PointConfig, Value};

fn quarter_car(pairs: &[(&str, f64)]) -> ParamSet {
    let mut params = ParamSet::defaults(ModelKind::QuarterCar);
    for &(k, v) in pairs {
        params.set(k, v).unwrap();
    }
    params
}

/// A point of the committed class-F map (`results/ch3-class-f-map`: table 3.3, eta = 0.97).
fn class_f_point(d: f64, xi_e: f64) -> ParamSet {
    let a = vec![
        ("table".to_string(), Value::Text("table-3.3".into())),
        ("eta".to_string(), Value::Number(0.97)),
        ("d".to_string(), Value::Number(d)),
        ("xi_e".to_string(), Value::Number(xi_e)),
    ];
    PointConfig::resolve(ModelKind::QuarterCar, &a).unwrap().params
}

/// The angle fluctuation ϕ = −(M12 θ' + M22 φ' + c12 θ)/c22 moves with the pendulum's velocity
/// and is not driven by the noise: ϕ' = φ' exactly, i.e. the linearized momentum is conserved
/// (row 2 of eq. 3.2 without its quadratic term).
#[test]
fn frozen_system_conserves_the_linear_momentum() {
    for phi in [0.0, 0.7, 2.5] {
        let r = Reduction::new(&quarter_car(&[("eta", 0.8), ("xi_p", 0.01), ("v_c", 0.05)])).unwrap();
        let f = r.frozen(phi);
        let row = f.angle_fluctuation.transpose() * &f.system.a;
        for j in 0..row.len() {
            let want = if j == f.phi_dot { 1.0 } else { 0.0 };
            assert!((row[j] - want).abs() < 1e-12, "phi {phi}: (c^T A)_{j} = {}", row[j]);
        }
        assert!(f.angle_fluctuation.dot(&f.system.b).abs() < 1e-15);
    }
}

/// With a very large pivot damping the pendulum cannot swing relative to the arm, so the
/// frozen system at Φ = 0 is the locked linear benchmark of ch. 3.3.2 / app. D.
#[test]
fn frozen_covariance_at_zero_tends_to_the_locked_benchmark() {
    let params = quarter_car(&[("eta", 0.9), ("xi_p", 1e5)]);
    let p = Reduction::new(&params).unwrap().frozen(0.0).system.stationary_covariance().unwrap();
    let bench = crate::linear::benchmark::quarter_car_locked(&params);
    let exact = bench.stationary_covariance().unwrap();
    // Benchmark states (θ, s, θ', ψ_us'); frozen (θ, s, θ', φ', ψ_us').
    for (i, j) in [(0, 0), (1, 1), (2, 2), (3, 4)] {
        let (a, b) = (p[(j, j)], exact[(i, i)]);
        assert!((a - b).abs() < 1e-4 * b.abs(), "state {i}: frozen {a} vs locked {b}");
    }
    assert!(p[(3, 3)] < 1e-8, "relative pendulum velocity {} should vanish", p[(3, 3)]);
}

/// The SDOF frozen system at ψ = 0 with the pendulum locked by pivot damping is app. C's
/// oscillator with the locked inertia (`linear::benchmark::sdof_harvester_locked`).
#[test]
fn sdof_frozen_covariance_tends_to_the_locked_benchmark() {
    let mut params = ParamSet::defaults(ModelKind::SdofHarvester);
    params.set("xi_p", 1e5).unwrap();
    let p = Reduction::new(&params).unwrap().frozen(0.0).system.stationary_covariance().unwrap();
    let exact = crate::linear::benchmark::sdof_harvester_locked(&params).mean_square("theta_dot").unwrap();
    assert!((p[(1, 1)] - exact).abs() < 1e-4 * exact, "{} vs {exact}", p[(1, 1)]);
}

fn flat_nodes(mean_g: f64, i: f64) -> Vec<SlowCoefficients> {
    let c =
        SlowCoefficients { mean_g, theta_dot_ms: 1.0, i_even: i, i_odd: i, angle_variance: 0.1, correlation_time: 1.0 };
    vec![c; 9]
}

/// Constant E[g] and I₁ = I₂ = I: B = 2k²I constant, A₀ = −k E[g] sin Φ, so the stationary
/// law is von Mises with concentration κ = E[g]/(k I): p(0)/p(π) = e^{2κ}. The cell scheme is
/// second order: the relative error of ln(p(0)/p(π)) is 1.0e-4, 2.5e-5, 6.3e-6 and 1.6e-6 on
/// 128, 256, 512 and 1024 cells (a quarter per halving), so on 512 cells it is bounded by 1e-5.
#[test]
fn stationary_density_is_von_mises_in_the_closed_form_limit() {
    let (k, g, i) = (1.5, 0.02, 0.01);
    let fpe = CircleFpe::new(&SlowProfile::new(k, &flat_nodes(g, i)), 512);
    let p = fpe.stationary();
    let total: f64 = p.iter().sum::<f64>() * fpe.width;
    assert!((total - 1.0).abs() < 1e-12, "integral {total}");
    let kappa = g / (k * i);
    let ratio = p[256] / p[0];
    assert!((ratio.ln() - 2.0 * kappa).abs() < 1e-5 * 2.0 * kappa, "ln ratio {} vs {}", ratio.ln(), 2.0 * kappa);
    let flux = fpe.fluxes(&p);
    let scale = p.iter().copied().fold(0.0, f64::max);
    assert!(
        flux.iter().all(|j| j.abs() < 1e-12 * scale),
        "stationary flux {:?}",
        flux.iter().fold(0.0f64, |a, b| a.max(b.abs()))
    );
}

/// The time-dependent solution conserves probability and, averaged over a window long against
/// the slow relaxation time, is the stationary density.
#[test]
fn time_average_tends_to_the_stationary_density() {
    let fpe = CircleFpe::new(&SlowProfile::new(1.5, &flat_nodes(0.02, 0.01)), 256);
    let s = fpe.stationary();
    let t = fpe.time_averaged(2000.0, 20000.0, 1.0);
    let total: f64 = t.iter().sum::<f64>() * fpe.width;
    assert!((total - 1.0).abs() < 1e-10);
    let worst = s.iter().zip(&t).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(worst < 2e-3 * s[128], "worst {worst} of p(0) {}", s[128]);
}

fn predict_default(params: &ParamSet) -> AveragedPrediction {
    let horizon = Horizon { burn_in: 100.0, t_end: 600.0, window: 0.4 };
    predict(params, &horizon, &AveragedSettings::default()).unwrap()
}

/// Committed Monte Carlo points of `results/ch3-class-f-map` with a clear class (curvature
/// beyond 20 SE): d = 0.02, xi_e = 0.15 monomodal with curvature −25.2 ± 0.2; d = 0.0305,
/// xi_e = 0.03 bimodal (+0.53 ± 0.02), both after 250 realizations of the sequential map. The reduction is asymptotic in d, so at these small d
/// the monomodal curvature must agree within 10 % and the class must agree, confidently.
///
/// The detector's own numbers are pinned besides: the curvatures −26.2484918234202 and
/// 0.263082964416178 and the peaks (0; ±1.18682389135614, the 68° point of the 2° peak grid),
/// as this test computes them. The computation is direct (quadrature, linear
/// solves, a fixed implicit Euler march), so 1e-9 relative is rounding plus margin. Against a
/// finer mesh of the same reduction (512 cells, 33 nodes, dt 0.25) the curvatures moved by
/// 2.0e-4 and 3.8e-4 relative, nearly all from the cells (second order, so the 256-cell value is
/// within ~1.3 × that of the converged one): they must stay within 1e-3.
#[test]
fn agrees_with_committed_monte_carlo_points() {
    let mono = predict_default(&class_f_point(0.02, 0.15));
    assert_eq!(mono.class, PdfClass::Monomodal);
    assert!(mono.confident, "{mono:?}");
    assert!((mono.curvature + 25.2).abs() < 2.5, "curvature {}", mono.curvature);
    assert_eq!(mono.peaks.len(), 1);
    assert!(mono.peaks[0].abs() < 0.05);
    let bi = predict_default(&class_f_point(0.030530, 0.03));
    assert_eq!(bi.class, PdfClass::Bimodal);
    assert!(bi.confident, "{bi:?}");
    assert!(bi.peaks.iter().all(|p| p.abs() > 0.5), "peaks {:?}", bi.peaks);
    let close = |a: f64, b: f64, rel: f64| (a - b).abs() <= rel * b.abs();
    assert!(close(mono.curvature, -26.2484918234202, 1e-9), "monomodal curvature {} moved", mono.curvature);
    assert!(close(bi.curvature, 0.263082964416178, 1e-9), "bimodal curvature {} moved", bi.curvature);
    assert!(mono.peaks[0].abs() < 1e-12, "{:?}", mono.peaks);
    assert_eq!(bi.peaks.len(), 2);
    assert!(
        bi.peaks.iter().zip([-1.18682389135614, 1.18682389135614]).all(|(p, q)| close(*p, q, 1e-12)),
        "{:?}",
        bi.peaks
    );
    let horizon = Horizon { burn_in: 100.0, t_end: 600.0, window: 0.4 };
    let fine = AveragedSettings { nodes: 33, cells: 512, dt: 0.25, ..AveragedSettings::default() };
    for (point, coarse) in [((0.02, 0.15), &mono), ((0.030530, 0.03), &bi)] {
        let f = predict(&class_f_point(point.0, point.1), &horizon, &fine).unwrap();
        assert!(
            close(coarse.curvature, f.curvature, 1e-3),
            "{point:?}: {} vs fine mesh {}",
            coarse.curvature,
            f.curvature
        );
    }
}

/// A point without pendulum damping has no slow angle Q/c22: a typed error, not a number.
#[test]
fn refuses_a_pendulum_without_damping() {
    let params = quarter_car(&[("xi_e", 0.0), ("xi_f", 0.0), ("xi_p", 0.0)]);
    assert!(matches!(Reduction::new(&params), Err(AveragedError::NoPendulumDamping { .. })));
}
