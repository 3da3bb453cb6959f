//! Martingale control variates: what each realization accumulates, and the cross-fitted
//! estimator that uses them.
//!
//! For a function u of the state, Itô's formula splits u(X_T) − u(X_0) into ∫ Lu dτ and the
//! martingale ∫ ∇uᵀ b dW. Where u solves the Poisson equation Lu = −(f − f̄) of a statistic f,
//! the time average (1/T) ∫ f dτ equals f̄ + (1/T) ∫ ∇uᵀ b dW − (u(X_T) − u(X_0))/T: subtracting
//! the martingale leaves the stationary mean and the window's end terms, whose variance falls
//! as 1/T² instead of 1/T (Henderson & Glynn, Math. Oper. Res. 27, 2002). For a linear SDE with
//! a quadratic statistic, u is quadratic (its matrix solves a Lyapunov equation), so ∇uᵀ b is a
//! combination of the states; for the seed's nonlinear models the model offers a few control
//! functions g_m (`Sde::control`: states, the angle's sine and cosine, products) and the
//! combination is fitted.
//!
//! Each realization accumulates, over the observed window and at every step k of it,
//!
//! ```text
//! Z_m = (1/T) Σ_k g_m(y_k) ΔW_k        (m < Sde::CONTROLS),
//! Z_q = (1/T) Σ_k (ΔW_k² − q h),
//! ```
//!
//! with y_k the state the step starts from and ΔW_k the increment that step uses (Heun's
//! predictor and corrector both use it). Every Z has mean exactly zero whatever the scheme:
//! ΔW_k is independent of y_k and has mean 0 and variance q h. Z_q holds the discrete Itô
//! formula's second-order term ½ bᵀ∇²u b (ΔW² − q h), which a continuous-time martingale lacks.
//!
//! **The estimator.** For each channel, with Y_r the realization's time average,
//! Ŷ = (1/n) Σ_r (Y_r − β_{k(r)}ᵀ Z_r), where the realizations fall into [`FOLDS`] fixed folds by
//! index (k(r) = r mod FOLDS) and β_k is the least-squares coefficient of Y on Z fitted on the
//! other folds (cross-fitting). Since β_k is independent of the Z_r it multiplies and E Z_r = 0,
//! E Ŷ = E Y exactly: fitting on the same realizations would bias Ŷ by O(1/n). The standard
//! error is that of the residuals Y_r − β_{k(r)}ᵀ Z_r. The folds depend on the realization
//! index only, so the estimate is the same bits for any threads, chunks, lanes, shards or
//! sequential looks.

use nalgebra::{DMatrix, DVector};

use super::Realization;
use crate::integrate::{LaneDeriv, gather};
use crate::model::{MAX_CONTROLS, Sde};

/// The fixed folds of the cross-fitting: realization r is in fold r mod FOLDS.
pub const FOLDS: u64 = 8;

/// The sums Σ_k g_m(y_k) ΔW_k and Σ_k (ΔW_k² − q h) of L lanes.
pub(super) struct ControlSums<const L: usize> {
    sums: [[f64; L]; MAX_CONTROLS],
    quadratic: [f64; L],
    /// q h, the increments' variance.
    variance: f64,
}

impl<const L: usize> ControlSums<L> {
    pub(super) fn new(increment_sd: f64) -> Self {
        ControlSums { sums: [[0.0; L]; MAX_CONTROLS], quadratic: [0.0; L], variance: increment_sd * increment_sd }
    }

    /// Add one step: `y` the state it starts from, `d = deriv(y)`, `dw` its increments. The
    /// model's factors f_m per lane first, into structure-of-arrays form, then the sums with
    /// lanes outer and controls inner (the shape `integrate::step` has, which the compiler
    /// turns into one vector operation per control). Each sum is f_m times b_i ΔW (the gain of
    /// `Sde::CONTROL_GAINS`, or ΔW alone) in a fused multiply-add, one rounding on every
    /// instruction set (see `model::trig`); the product b_i ΔW is computed once per row and
    /// lane for every control of that row.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)]
    pub(super) fn add<const N: usize, M: Sde<N>>(
        &mut self,
        model: &M,
        y: &[[f64; L]; N],
        d: &LaneDeriv<N, L>,
        dw: &[f64; L],
    ) {
        let mut g = [[0.0f64; L]; MAX_CONTROLS];
        for l in 0..L {
            let mut sample = [0.0f64; MAX_CONTROLS];
            model.control(&gather(y, l), &d.lane(l), &mut sample);
            for c in 0..M::CONTROLS {
                g[c][l] = sample[c];
            }
        }
        for l in 0..L {
            // b_i ΔW once per row, whichever controls share it (a model whose controls take
            // no gain leaves these unused, and the compiler drops them).
            let noise: [f64; N] = std::array::from_fn(|i| d.gain[i][l] * dw[l]);
            for c in 0..M::CONTROLS {
                let w = M::CONTROL_GAINS[c].map_or(dw[l], |row| noise[row]);
                self.sums[c][l] = g[c][l].mul_add(w, self.sums[c][l]);
            }
            self.quadratic[l] += dw[l].mul_add(dw[l], -self.variance);
        }
    }

    /// Lane `l`'s controls Z (the model's, then Z_q), each sum divided by the window `time`.
    pub(super) fn lane<const N: usize, M: Sde<N>>(&self, l: usize, time: f64) -> Vec<f64> {
        let mut z: Vec<f64> = (0..M::CONTROLS).map(|c| self.sums[c][l] / time).collect();
        z.push(self.quadratic[l] / time);
        z
    }
}

/// The controlled mean and SE of every channel, and how many controls entered them.
#[derive(Debug, Clone, PartialEq)]
pub struct Controlled {
    pub mean: Vec<f64>,
    pub se: Vec<f64>,
    /// Controls with a nonzero spread that the fit used; 0 where the ensemble is too small
    /// for the fit ([`min_realizations`]) or no control varies (noise-free), and the values
    /// are then the plain ones.
    pub used: usize,
}

/// The fewest valid realizations the controlled estimator is fitted on for `controls`
/// controls: each fold's complement must hold four per coefficient (and the intercept).
pub fn min_realizations(controls: usize) -> u64 {
    (4 * (controls as u64 + 1)).div_ceil(FOLDS - 1) * FOLDS
}

/// The cross-fitted estimator over valid realizations `(index, realization)` in index order,
/// for `channels` channels; `plain` is the plain (mean, SE) of every channel, returned as it
/// is where the controls cannot be fitted.
pub(super) fn estimate(valid: &[(u64, &Realization)], channels: usize, plain: (&[f64], &[f64])) -> Controlled {
    let fallback = || Controlled { mean: plain.0.to_vec(), se: plain.1.to_vec(), used: 0 };
    let Some((_, first)) = valid.first() else { return fallback() };
    let p = first.controls.len();
    let n = valid.len();
    if p == 0 || (n as u64) < min_realizations(p) {
        return fallback();
    }
    // Deviations from the ensemble's means, summed per fold in index order.
    let mean = |f: &dyn Fn(&Realization) -> &[f64], len: usize| -> Vec<f64> {
        let mut m = vec![0.0; len];
        for (_, r) in valid {
            m.iter_mut().zip(f(r)).for_each(|(a, b)| *a += b);
        }
        m.iter().map(|s| s / n as f64).collect()
    };
    let (mz, my) = (mean(&|r| &r.controls, p), mean(&|r| &r.means[..channels], channels));
    let mut folds: Vec<FoldSums> = (0..FOLDS).map(|_| FoldSums::new(p, channels)).collect();
    for (index, r) in valid {
        let dz = DVector::from_iterator(p, r.controls.iter().zip(&mz).map(|(z, m)| z - m));
        let dy = DVector::from_iterator(channels, r.means[..channels].iter().zip(&my).map(|(y, m)| y - m));
        folds[(index % FOLDS) as usize].add(&dz, &dy);
    }
    let total = folds.iter().fold(FoldSums::new(p, channels), |mut t, f| {
        t.merge(f, 1.0);
        t
    });
    let mut betas = Vec::with_capacity(FOLDS as usize);
    let mut used = 0;
    for fold in &folds {
        let mut rest = total.clone();
        rest.merge(fold, -1.0);
        let (beta, kept) = rest.coefficients();
        used = used.max(kept);
        betas.push(beta);
    }
    if used == 0 {
        return fallback();
    }
    // The residuals Y_r − β_{k(r)}ᵀ Z_r, with the raw Z (of known mean zero), then their mean
    // and SE as for a plain channel.
    let residuals: Vec<Vec<f64>> = valid
        .iter()
        .map(|(index, r)| {
            let beta = &betas[(index % FOLDS) as usize];
            (0..channels).map(|c| r.means[c] - (0..p).map(|m| beta[(m, c)] * r.controls[m]).sum::<f64>()).collect()
        })
        .collect();
    let (mut out_mean, mut out_se) = (Vec::with_capacity(channels), Vec::with_capacity(channels));
    for c in 0..channels {
        let (m, s) = super::mean_se(residuals.iter().map(|e| e[c]));
        out_mean.push(m);
        out_se.push(s);
    }
    Controlled { mean: out_mean, se: out_se, used }
}

/// Sums of one fold (or of several) about the ensemble means: count, Σ dz, Σ dy, Σ dz dzᵀ,
/// Σ dz dyᵀ.
#[derive(Clone)]
struct FoldSums {
    n: f64,
    z: DVector<f64>,
    y: DVector<f64>,
    zz: DMatrix<f64>,
    zy: DMatrix<f64>,
}

impl FoldSums {
    fn new(p: usize, channels: usize) -> FoldSums {
        FoldSums {
            n: 0.0,
            z: DVector::zeros(p),
            y: DVector::zeros(channels),
            zz: DMatrix::zeros(p, p),
            zy: DMatrix::zeros(p, channels),
        }
    }

    fn add(&mut self, dz: &DVector<f64>, dy: &DVector<f64>) {
        self.n += 1.0;
        self.z += dz;
        self.y += dy;
        self.zz += dz * dz.transpose();
        self.zy += dz * dy.transpose();
    }

    fn merge(&mut self, other: &FoldSums, sign: f64) {
        self.n += sign * other.n;
        self.z += &other.z * sign;
        self.y += &other.y * sign;
        self.zz += &other.zz * sign;
        self.zy += &other.zy * sign;
    }

    /// The least-squares coefficients β (controls × channels) of the channels on the controls
    /// over these realizations, and how many controls entered. The covariance is scaled to
    /// unit diagonal and given a ridge of 1e-10 (rounding level) before its Cholesky solve;
    /// a control without spread (no noise, or a function the model leaves constant) gets β = 0.
    fn coefficients(&self) -> (DMatrix<f64>, usize) {
        let (p, channels) = (self.zz.nrows(), self.zy.ncols());
        let mut beta = DMatrix::zeros(p, channels);
        let szz = &self.zz - &self.z * self.z.transpose() / self.n;
        let szy = &self.zy - &self.z * self.y.transpose() / self.n;
        let scale: Vec<f64> = (0..p).map(|m| szz[(m, m)].max(0.0).sqrt()).collect();
        let largest = scale.iter().copied().fold(0.0, f64::max);
        let kept: Vec<usize> = (0..p).filter(|&m| scale[m].is_finite() && scale[m] > 1e-12 * largest).collect();
        if kept.is_empty() || largest == 0.0 {
            return (beta, 0);
        }
        let k = kept.len();
        let mut corr = DMatrix::from_fn(k, k, |i, j| szz[(kept[i], kept[j])] / (scale[kept[i]] * scale[kept[j]]));
        for i in 0..k {
            corr[(i, i)] += 1e-10;
        }
        let rhs = DMatrix::from_fn(k, channels, |i, c| szy[(kept[i], c)] / scale[kept[i]]);
        let Some(chol) = corr.cholesky() else { return (beta, 0) };
        let solution = chol.solve(&rhs);
        for (i, &m) in kept.iter().enumerate() {
            for c in 0..channels {
                let b = solution[(i, c)] / scale[m];
                beta[(m, c)] = if b.is_finite() { b } else { 0.0 };
            }
        }
        (beta, k)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};

    use super::*;
    use crate::ensemble::{EnsembleRun, EnsembleSettings, Silent};
    use crate::integrate::Scheme;
    use crate::integrate::noise::Noise;
    use crate::linear::LinearSystem;
    use crate::model::quarter_car::QuarterCar;
    use crate::model::sdof::Sdof;
    use crate::model::{ModelKind, ParamSet, PointConfig, Value};

    /// On a linear SDE observed every step, the controls span the discrete martingale of each
    /// output's quadratic Poisson solution: what is left is the window's end terms
    /// (u(X_T) − u(X_0))/T, whose variance falls as 1/T² against the plain estimate's 1/T.
    /// For an oscillator with ω = 10, ζ = 0.5 (correlation time ~0.1) over T = 4000 that is a
    /// variance ratio of order 10⁵, so the SE must fall at least 100-fold, and the controlled
    /// mean must equal the exact stationary mean square of the discretized process (the
    /// discrete Lyapunov equation, the one this chain converges to; the continuous one differs
    /// by Heun's O(h²)) within 3 of its SEs, for both schemes and both increment laws.
    #[test]
    fn linear_sde_controlled_se_is_a_hundred_times_below_the_plain() {
        let (omega, zeta) = (10.0, 0.5);
        let system = LinearSystem {
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -omega * omega, -2.0 * zeta * omega]),
            b: DVector::from_column_slice(&[0.0, 1.0]),
            q: 0.5,
            outputs: vec![
                ("x", DVector::from_column_slice(&[1.0, 0.0])),
                ("v", DVector::from_column_slice(&[0.0, 1.0])),
            ],
        };
        let sde = system.as_sde::<2>().unwrap();
        for (scheme, noise) in [(Scheme::Heun, Noise::ThreePoint), (Scheme::EulerMaruyama, Noise::Gaussian)] {
            let settings = EnsembleSettings {
                realizations: 160,
                t_end: 4010.0,
                burn_in: 10.0,
                dt: 0.01,
                scheme,
                noise,
                sample_interval: 0.0,
                ..Default::default()
            };
            let stats = crate::ensemble::run(&sde, &settings, 3, 0x11ea, &Silent).unwrap();
            let discrete = system.output_mean_squares(&system.discrete_stationary_covariance(scheme, settings.dt));
            for (name, exact) in discrete {
                let (plain, plain_se) = stats.channel(name);
                let (controlled, se) = stats.channel_controlled(name);
                assert_eq!(stats.controlled.used, 3, "{scheme}: both states and the quadratic variation");
                assert!(se * 100.0 < plain_se, "{scheme} {name}: controlled SE {se:e} against plain {plain_se:e}");
                assert!((controlled - exact).abs() < 3.0 * se, "{scheme} {name}: {controlled} ± {se:e} vs {exact}");
                assert!((plain - exact).abs() < 3.0 * plain_se, "{scheme} {name}: plain {plain} ± {plain_se:e}");
            }
        }
    }

    /// Every control has mean zero, whatever the scheme, because it pairs ΔW_k with the state
    /// the step starts from: each model's controls (the quadratic variation's too) are within
    /// 4 SE of zero over 2,000 realizations. Pairing ΔW_k with the state after the step would
    /// give E[x_{k+1} ΔW_k] = E[b(x_k)] q h ≠ 0 in every noise row, tens of SEs here. With 6
    /// controls × 4 runs, a false failure has probability about 24 × 6e-5 < 0.2 % (the seeds
    /// are fixed, so the outcome is too).
    #[test]
    fn every_control_has_mean_zero() {
        fn means<const N: usize, M: Sde<N>>(model: &M, scheme: Scheme) -> Vec<(f64, f64)> {
            let settings =
                EnsembleSettings { realizations: 2000, t_end: 200.0, burn_in: 20.0, scheme, ..Default::default() };
            let mut run = EnsembleRun::new(model, &settings, 9, 0xc0de).unwrap();
            run.extend_to(settings.realizations, &Silent).unwrap();
            let z: Vec<&Vec<f64>> =
                run.results.iter().flat_map(|c| c.0.iter().flatten()).map(|r| &r.controls).collect();
            (0..z[0].len()).map(|m| crate::ensemble::mean_se(z.iter().map(|z| z[m]))).collect()
        }
        let mut qc = ParamSet::defaults(ModelKind::QuarterCar);
        qc.set("eta", 0.9).unwrap();
        let mut sdof = ParamSet::defaults(ModelKind::Sdof);
        sdof.set("eta", 0.7).unwrap();
        let runs = [
            ("quarter car, heun", means(&QuarterCar::new(&qc), Scheme::Heun)),
            ("quarter car, em", means(&QuarterCar::new(&qc), Scheme::EulerMaruyama)),
            ("sdof, heun", means(&Sdof::new(&sdof), Scheme::Heun)),
            ("sdof-harvester, heun", means(&Sdof::new(&ParamSet::defaults(ModelKind::SdofHarvester)), Scheme::Heun)),
        ];
        for (name, controls) in runs {
            assert_eq!(controls.len(), 6, "{name}");
            for (m, (mean, se)) in controls.into_iter().enumerate() {
                assert!(se > 0.0 && mean.abs() < 4.0 * se, "{name}, control {m}: mean {mean:e} ± {se:e}");
            }
        }
    }

    /// No bias: at points of the committed studies (small ensembles of their own settings),
    /// every metric's controlled estimate agrees with the plain one within 3 combined SEs,
    /// and its SE is not above the plain one by more than the fit's noise.
    #[test]
    fn controlled_and_plain_agree_at_points_of_the_studies() {
        let number = |k: &str, v: f64| (k.to_string(), Value::Number(v));
        let text = |k: &str, v: &str| (k.to_string(), Value::Text(v.into()));
        let ch3 = |eta: f64| {
            vec![
                text("table", "table-3.2"),
                text("road_class", "C"),
                number("V", 31.3),
                number("mu_r", 0.1521),
                number("mu_g", 0.0194511),
                number("xi", 0.02),
                number("xi_e", 0.0337),
                number("eta", eta),
            ]
        };
        let ch5 = crate::ensemble::selection::full_scale(0.25, 0.2);
        let smoke = vec![number("eta", 0.97), text("table", "table-3.3"), number("d", 0.5), number("xi_e", 0.03)];
        let ch2 =
            vec![number("mu_r", 0.3), number("xi", 0.02), number("xi_p", 0.07), number("D", 0.02), number("eta", 0.65)];
        let ch4 = vec![
            text("table", "table-4.3"),
            number("eta", 0.45),
            number("mu_r", 2.43),
            number("mu_p", 0.38),
            number("mu_g", 0.28),
            number("alpha", 5.93),
            number("xi", 0.1093),
            number("D", 0.2687),
            number("xi_e", 0.036),
        ];
        let cases = [
            ("ch3-eta 0.5", ModelKind::QuarterCar, ch3(0.5), 600.0, 100.0),
            ("ch3-eta 0.9", ModelKind::QuarterCar, ch3(0.9), 600.0, 100.0),
            ("ch5-full-scale 0.2", ModelKind::QuarterCar, ch5, 1100.0, 100.0),
            ("smoke", ModelKind::QuarterCar, smoke, 400.0, 100.0),
            ("ch2-sdof-eta 0.65", ModelKind::Sdof, ch2, 1300.0, 300.0),
            ("ch4-prototype", ModelKind::SdofHarvester, ch4, 1600.0, 100.0),
        ];
        for (name, kind, assignments, t_end, burn_in) in cases {
            let point = PointConfig::resolve(kind, &assignments).unwrap();
            let settings = EnsembleSettings { realizations: 256, t_end, burn_in, ..Default::default() };
            let r = crate::evaluate::monte_carlo::evaluate(&point, &settings, 17, &Silent).unwrap();
            assert!(r.stats.controlled.used > 0, "{name}");
            for m in r.metrics.iter().filter(|m| m.plain.1 > 0.0) {
                let (plain, plain_se) = m.plain;
                let combined = m.se.hypot(plain_se);
                assert!(
                    (m.value - plain).abs() < 3.0 * combined,
                    "{name} {}: {} ± {} vs plain {plain} ± {plain_se}",
                    m.name,
                    m.value,
                    m.se
                );
                assert!(m.se < 1.2 * plain_se, "{name} {}: controlled SE {} above the plain {plain_se}", m.name, m.se);
            }
        }
    }
}
