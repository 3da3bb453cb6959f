//! Candidate control functions for the full-scale quarter car (ch. 5), measured: a forward
//! selection over the candidates by the variance each subset leaves (docs/control-variates.md),
//! run with `cargo test --release --lib selection -- --ignored --nocapture`;
//! `IPVA_SELECTION_SET=quadratic` takes the products of two states as candidates,
//! `IPVA_SELECTION_REALIZATIONS` sets the realizations a point (1,024).

use nalgebra::DMatrix;

use super::{EnsembleRun, EnsembleSettings, Silent};
use crate::model::quarter_car::{PHI_DOT, PSI_US_DOT, QuarterCar, THETA, THETA_DOT, TIRE_DEFLECTION};
use crate::model::{Channels, Controls, Deriv, ModelKind, PointConfig, Sde, Value};

/// The candidates' names: the seven both sets share, then either set's own nine.
fn names(quadratic: bool) -> Vec<&'static str> {
    let shared = ["θ", "s", "θ'", "φ'", "s cos", "ψus'", "sin"];
    let own: [&str; 9] = if quadratic {
        ["s²", "s θ'", "s φ'", "s ψus'", "θ' φ'", "φ'²", "θ'²", "ψus' θ'", "φ' ψus'"]
    } else {
        ["cos", "θ cos", "θ' cos", "φ' cos", "ψus' cos", "θ sin", "θ' sin", "φ' sin", "s sin"]
    };
    shared.into_iter().chain(own).collect()
}

/// The quarter car with 16 candidate controls (the first five are the model's own): the
/// states and their products with the angle's sine and cosine, or (`Q`) the best of those
/// and products of two states.
struct Candidates<const Q: bool>(QuarterCar);

impl<const Q: bool> Sde<7> for Candidates<Q> {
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
        if Q {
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
    let names = names(quadratic);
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
            realize(&Candidates::<true>(QuarterCar::new(&config.params)), &settings, config.key())
        } else {
            realize(&Candidates::<false>(QuarterCar::new(&config.params)), &settings, config.key())
        };
        let channels = QuarterCar::new(&config.params).channels();
        let channels: Vec<&str> = channels.into_iter().chain(super::pdf::CurvatureKernel::CHANNELS).collect();
        let columns: Vec<usize> = wanted.iter().map(|w| channels.iter().position(|c| c == w).unwrap()).collect();
        let n = valid.len();
        let mut y = DMatrix::from_fn(n, columns.len(), |r, c| valid[r].means[columns[c]]);
        let mut z = DMatrix::from_fn(n, 17, |r, m| valid[r].controls[m]);
        for mut col in y.column_iter_mut().chain(z.column_iter_mut()) {
            let mean = col.mean();
            col.add_scalar_mut(-mean);
        }
        samples.push(Sample { name: format!("xi {xi} xi_e {xi_e}"), y, z });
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
