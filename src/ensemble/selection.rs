//! Candidate control functions for the full-scale quarter car (ch. 5), measured: a forward
//! selection over the candidates by the variance each subset leaves (docs/control-variates.md),
//! run with `cargo test --release --lib selection -- --ignored --nocapture`;
//! `IPVA_SELECTION_SET=quadratic` takes the products of two states as candidates,
//! `IPVA_SELECTION_REALIZATIONS` sets the realizations a point (1,024). The second measurement,
//! `local_controls_for_the_curvature`, tries controls localized at φ = 0 on the curvature at
//! the points next to the class change.

use nalgebra::DMatrix;

use super::{EnsembleRun, EnsembleSettings, Silent};
use crate::model::quarter_car::{CHANNELS, PHI, PHI_DOT, PSI_US_DOT, QuarterCar, THETA, THETA_DOT, TIRE_DEFLECTION};
use crate::model::{Channels, Controls, Deriv, ModelKind, PointConfig, Sde, Value};

/// The candidate sets (`Candidates<SET>`): products with the angle's sine and cosine, products
/// of two states, functions localized at φ = 0.
const TRIG: u8 = 0;
const QUADRATIC: u8 = 1;
const LOCAL: u8 = 2;

/// The candidates' names: the seven every set shares, then each set's own nine.
fn names(set: u8) -> Vec<&'static str> {
    let shared = ["θ", "s", "θ'", "φ'", "s cos", "ψus'", "sin"];
    let own: [&str; 9] = match set {
        QUADRATIC => ["s²", "s θ'", "s φ'", "s ψus'", "θ' φ'", "φ'²", "θ'²", "ψus' θ'", "φ' ψus'"],
        LOCAL => ["s B1", "φ' B1", "sin B1", "s B2", "φ' B2", "sin B2", "s B4", "φ' B4", "sin B4"],
        _ => ["cos", "θ cos", "θ' cos", "φ' cos", "ψus' cos", "θ sin", "θ' sin", "φ' sin", "s sin"],
    };
    shared.into_iter().chain(own).collect()
}

/// The curvature window w of the default settings (`EnsembleSettings::curvature_window`).
const WINDOW: f64 = 0.4;

/// The bump (1 − φ²/W²)² on |φ| < W, zero outside: a smooth weight localized at φ = 0.
fn bump(phi: f64, width: f64) -> f64 {
    let u = 1.0 - (phi / width).powi(2);
    if u > 0.0 { u * u } else { 0.0 }
}

/// The quarter car with 16 candidate controls (the first five are the model's own): the
/// states and their products with the angle's sine and cosine (`TRIG`), the best of those
/// and products of two states (`QUADRATIC`), or the shared seven and s, φ' and sin φ times
/// bumps B_k at φ = 0 of half-width k w, k = 1, 2, 4 (`LOCAL`). Why localized: the curvature's
/// statistic 1{|φ| < w}(φ² − w²/3) is local in φ, and so is the gradient ∂u/∂s of its Poisson
/// solution wherever the path's future occupation of the window depends on where it is now;
/// the model is symmetric under y → −y and the statistic even, so ∂u/∂s is odd: odd states
/// times even bumps.
struct Candidates<const SET: u8>(QuarterCar);

impl<const SET: u8> Sde<7> for Candidates<SET> {
    fn noise_intensity(&self) -> f64 {
        self.0.noise_intensity()
    }
    const NOISE_ROWS: [bool; 7] = QuarterCar::NOISE_ROWS;
    #[inline(always)]
    fn deriv(&self, y: &[f64; 7]) -> Deriv<7> {
        self.0.deriv(y)
    }
    fn angle(&self) -> Option<usize> {
        self.0.angle()
    }
    fn channels(&self) -> Vec<&'static str> {
        self.0.channels()
    }
    const OBSERVED: usize = QuarterCar::OBSERVED;
    #[inline(always)]
    fn observe(&self, y: &[f64; 7], d: &Deriv<7>, out: &mut Channels) {
        self.0.observe(y, d, out)
    }
    const CONTROLS: usize = 16;
    #[inline(always)]
    fn control(&self, y: &[f64; 7], d: &Deriv<7>, out: &mut Controls) {
        let (s, c) = (d.angle_sin, d.angle_cos);
        let v = [y[THETA], y[TIRE_DEFLECTION], y[THETA_DOT], y[PHI_DOT]];
        out[0] = v[0];
        out[1] = v[1];
        out[2] = v[2];
        out[3] = v[3];
        out[4] = v[1] * c;
        out[5] = y[PSI_US_DOT];
        out[6] = s;
        if SET == LOCAL {
            let (phi, shear) = (y[PHI], y[TIRE_DEFLECTION]);
            for (k, width) in [WINDOW, 2.0 * WINDOW, 4.0 * WINDOW].into_iter().enumerate() {
                let b = bump(phi, width);
                out[7 + 3 * k] = shear * b;
                out[8 + 3 * k] = v[3] * b;
                out[9 + 3 * k] = s * b;
            }
            return;
        }
        if SET == QUADRATIC {
            let u = y[PSI_US_DOT];
            out[7] = v[1] * v[1];
            out[8] = v[1] * v[2];
            out[9] = v[1] * v[3];
            out[10] = v[1] * u;
            out[11] = v[2] * v[3];
            out[12] = v[3] * v[3];
            out[13] = v[2] * v[2];
            out[14] = u * v[2];
            out[15] = v[3] * u;
            return;
        }
        out[7] = c;
        out[8] = v[0] * c;
        out[9] = v[2] * c;
        out[10] = v[3] * c;
        out[11] = y[PSI_US_DOT] * c;
        out[12] = v[0] * s;
        out[13] = v[2] * s;
        out[14] = v[3] * s;
        out[15] = v[1] * s;
    }
}

/// Centered channel values Y (n × channels) and controls Z (n × 17) of one point.
struct Sample {
    name: String,
    y: DMatrix<f64>,
    z: DMatrix<f64>,
}

impl Sample {
    /// The channels `wanted` of the full-scale model (and its curvature kernels) and all 17
    /// controls of `valid`, each centered.
    fn new(name: String, valid: &[super::Realization], wanted: &[&str]) -> Sample {
        let channels: Vec<&str> = CHANNELS.into_iter().chain(super::pdf::CurvatureKernel::CHANNELS).collect();
        let columns: Vec<usize> = wanted.iter().map(|w| channels.iter().position(|c| c == w).unwrap()).collect();
        let n = valid.len();
        let mut y = DMatrix::from_fn(n, columns.len(), |r, c| valid[r].means[columns[c]]);
        let mut z = DMatrix::from_fn(n, 17, |r, m| valid[r].controls[m]);
        for mut col in y.column_iter_mut().chain(z.column_iter_mut()) {
            let mean = col.mean();
            col.add_scalar_mut(-mean);
        }
        Sample { name, y, z }
    }

    /// Plain variance over the variance left by least squares on the controls `set`, per
    /// channel (in sample).
    fn reduction(&self, set: &[usize]) -> Vec<f64> {
        let n = self.y.nrows() as f64;
        let zs = DMatrix::from_fn(self.z.nrows(), set.len(), |r, j| self.z[(r, set[j])]);
        let szz = zs.transpose() * &zs;
        let szy = zs.transpose() * &self.y;
        let chol = szz.cholesky().expect("controls with spread");
        let beta = chol.solve(&szy);
        let residual = &self.y - zs * beta;
        (0..self.y.ncols())
            .map(|c| {
                let plain = self.y.column(c).norm_squared() / n;
                let left = residual.column(c).norm_squared() / n;
                plain / left
            })
            .collect()
    }
}

/// Forward selection from Z_q alone over the 16 candidates by `score` (higher is better),
/// printing each step; returns every control in the order chosen.
fn greedy(score: &dyn Fn(&[usize]) -> f64, names: &[&str]) -> Vec<usize> {
    let mut chosen = vec![16];
    let mut left: Vec<usize> = (0..16).collect();
    while !left.is_empty() {
        let (k, best) = left
            .iter()
            .enumerate()
            .map(|(k, &m)| {
                let mut set = chosen.clone();
                set.push(m);
                (k, score(&set))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        chosen.push(left.remove(k));
        let names: Vec<&str> = chosen[1..].iter().map(|&m| names[m]).collect();
        println!("greedy {:>2}: {best:8.2}  {}", chosen.len() - 1, names.join(", "));
    }
    chosen
}

/// The assignments of a ch. 5 full-scale point (sweeps/ch5-full-scale*.toml) at ξ and ξe.
pub(super) fn full_scale(xi: f64, xi_e: f64) -> Vec<(String, Value)> {
    let number = |k: &str, v: f64| (k.to_string(), Value::Number(v));
    let text = |k: &str, v: &str| (k.to_string(), Value::Text(v.into()));
    vec![
        text("table", "table-5.1"),
        text("road_class", "F"),
        number("V", 5.0),
        number("eta", 0.47),
        number("mu_r", 0.61),
        number("mu_g", 0.065),
        number("mu_p", 0.05),
        number("mu_gear", 0.015),
        number("alpha", 0.7),
        number("xi", xi),
        number("xi_e", xi_e),
    ]
}

/// Every valid realization of one point, in index order.
fn realize<M: Sde<7>>(model: &M, settings: &EnsembleSettings, key: u64) -> Vec<super::Realization> {
    let mut run = EnsembleRun::new(model, settings, 5, key).unwrap();
    run.extend_to(settings.realizations, &Silent).unwrap();
    run.results.iter().flat_map(|c| c.0.iter().flatten()).cloned().collect()
}

#[test]
#[ignore = "a measurement (minutes), not a check"]
fn full_scale_candidate_controls() {
    let quadratic = std::env::var("IPVA_SELECTION_SET").is_ok_and(|v| v == "quadratic");
    let names = names(if quadratic { QUADRATIC } else { TRIG });
    let realizations: u64 = std::env::var("IPVA_SELECTION_REALIZATIONS").map_or(1024, |v| v.parse().unwrap());
    let settings = EnsembleSettings { realizations, t_end: 1100.0, burn_in: 100.0, ..Default::default() };
    let wanted = ["generator_velocity_sq", "sprung_acceleration_sq", "tire_deflection_sq", "curvature_k2"];
    let points = [(0.25, 0.0), (0.25, 0.1), (0.25, 0.2), (0.25, 0.3), (0.25, 0.32), (0.25, 0.4), (0.25, 0.5)]
        .into_iter()
        .chain([(0.56, 0.02), (0.56, 0.2), (0.56, 0.4)]);
    let mut samples = Vec::new();
    for (xi, xi_e) in points {
        let config = PointConfig::resolve(ModelKind::QuarterCar, &full_scale(xi, xi_e)).unwrap();
        let valid = if quadratic {
            realize(&Candidates::<QUADRATIC>(QuarterCar::new(&config.params)), &settings, config.key())
        } else {
            realize(&Candidates::<TRIG>(QuarterCar::new(&config.params)), &settings, config.key())
        };
        samples.push(Sample::new(format!("xi {xi} xi_e {xi_e}"), &valid, &wanted));
    }
    // Score: geometric mean of the power's and the acceleration's reductions over the points.
    let score = |set: &[usize]| -> f64 {
        let logs: Vec<f64> = samples.iter().flat_map(|s| s.reduction(set)[..2].to_vec()).map(f64::ln).collect();
        (logs.iter().sum::<f64>() / logs.len() as f64).exp()
    };
    let report = |label: &str, set: &[usize]| {
        println!("{label}: score {:.1}", score(set));
        for s in &samples {
            let r = s.reduction(set);
            let cells: Vec<String> = r.iter().map(|v| format!("{v:8.1}")).collect();
            println!("  {:<18} {}", s.name, cells.join(" "));
        }
    };
    println!("channels: {wanted:?}; {realizations} realizations a point");
    report("Z_q alone", &[16]);
    report("today's five + Z_q", &[0, 1, 2, 3, 4, 16]);
    let chosen = greedy(&score, &names);
    report("all 16 + Z_q", &chosen);
    // The measured claims of docs/control-variates.md, as regression bounds: every candidate
    // together buys less than 15 % over the model's own five, and none moves the curvature.
    let (today, all) = (score(&[0, 1, 2, 3, 4, 16]), score(&chosen));
    assert!(all < 1.15 * today, "the 16 candidates score {all:.1} against today's {today:.1}");
    for s in &samples {
        let curvature = s.reduction(&chosen)[3];
        assert!(curvature < 1.2, "{}: the curvature's variance fell {curvature:.2}x", s.name);
    }
}

/// Controls localized at φ = 0 (the `LOCAL` set) on the curvature at the three points next to
/// the class change (ξ = 0.25, ξe = 0.30, 0.32, 0.34; ch5-full-scale's settings and seed, so
/// these are that study's first realizations): the in-sample variance ratio of the kernel's
/// curvature term for Z_q alone, the model's five, a greedy order over all 16; then the
/// cross-fitted estimator with all 17 (`controls::estimate`, what the class would use) against
/// the plain curvature: variance ratio, and z = (controlled − plain) / SD of their difference.
#[test]
#[ignore = "a measurement (minutes), not a check"]
fn local_controls_for_the_curvature() {
    let names = names(LOCAL);
    let realizations: u64 = std::env::var("IPVA_SELECTION_REALIZATIONS").map_or(4096, |v| v.parse().unwrap());
    let settings = EnsembleSettings { realizations, t_end: 1100.0, burn_in: 100.0, ..Default::default() };
    let kernel = super::pdf::CurvatureKernel::new(settings.curvature_window, settings.curvature_kernel);
    let curvature = |k2: f64| kernel.fit(0.0, k2).0;
    println!("{realizations} realizations a point; c, the fitted p = b0 + c (phi^2 - w^2/3)");
    for xi_e in [0.30, 0.32, 0.34] {
        let config = PointConfig::resolve(ModelKind::QuarterCar, &full_scale(0.25, xi_e)).unwrap();
        let model = Candidates::<LOCAL>(QuarterCar::new(&config.params));
        let mut run = EnsembleRun::new(&model, &settings, 5, config.key()).unwrap();
        run.extend_to(realizations, &Silent).unwrap();
        let valid: Vec<super::Realization> = run.results.iter().flat_map(|c| c.0.iter().flatten()).cloned().collect();
        let sample = Sample::new(format!("xi_e {xi_e}"), &valid, &["curvature_k2"]);
        let k2 = |set: &[usize]| sample.reduction(set)[0];
        println!("xi_e {xi_e}: in sample, Z_q {:.3}, the five + Z_q {:.3}", k2(&[16]), k2(&[0, 1, 2, 3, 4, 16]));
        let all = greedy(&k2, &names);
        let stats = run.stats();
        let (plain, plain_se) = stats.channel("curvature_k2");
        let (controlled, se) = stats.channel_controlled("curvature_k2");
        let z = (controlled - plain) / (plain_se * plain_se - se * se).abs().sqrt();
        println!(
            "xi_e {xi_e}: all {} in sample {:.3}; cross-fitted c {:.4e} +- {:.3e} against plain {:.4e} +- {:.3e}: \
             variance ratio {:.3}, z {z:+.2}",
            all.len(),
            k2(&all),
            curvature(controlled),
            curvature(se),
            curvature(plain),
            curvature(plain_se),
            (plain_se / se).powi(2)
        );
    }
}
