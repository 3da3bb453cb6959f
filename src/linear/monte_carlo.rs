//! Monte Carlo of every linear benchmark against its exact Lyapunov solution.
//!
//! These tests run the real ensemble runner and integrators on the seed's locked-pendulum
//! systems and require agreement within 3 standard errors with an SE below 1 % — for the mean
//! squares, P̂ = ξ_e <θ'²>, the RMS sprung-mass acceleration and the road-handling index.

use super::LinearSystem;
use crate::ensemble::{self, EnsembleSettings, Silent};
use crate::integrate::Scheme;

/// Run `system` as an SDE of dimension N and compare every output's mean square.
/// Returns (name, exact, mc, se) for the caller's derived checks.
pub fn check<const N: usize>(system: &LinearSystem, scheme: Scheme, dt: f64) -> Vec<(&'static str, f64, f64, f64)> {
    let sde = system.as_sde::<N>().expect("dimension");
    let settings =
        EnsembleSettings { realizations: 1600, t_end: 800.0, burn_in: 100.0, dt, scheme, ..Default::default() };
    let stats = ensemble::run(&sde, &settings, 7, 0x11ea, &Silent).unwrap();
    assert_eq!(stats.non_finite, 0);
    let exact = system.mean_squares().unwrap();
    exact
        .into_iter()
        .map(|(name, exact)| {
            let (mc, se) = stats.channel(name);
            assert!(se / exact < 0.01, "{name}: SE {se} is not below 1 % of {exact}");
            assert!((mc - exact).abs() < 3.0 * se, "{name}: MC {mc} +- {se} vs exact {exact}");
            (name, exact, mc, se)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::noise::Noise;
    use crate::linear::benchmark;
    use crate::model::physical::TABLE_3_2;
    use crate::model::{ModelKind, ParamSet};

    #[test]
    fn quarter_car_benchmark_monte_carlo_matches_lyapunov() {
        let mut params = ParamSet::defaults(ModelKind::QuarterCar);
        params.set("xi_e", benchmark::optimal_xi_e(0.02, TABLE_3_2.xi_e_max())).unwrap();
        let rows = check::<4>(&benchmark::quarter_car_locked(&params), Scheme::Heun, 0.02);
        // Derived statistics: P_hat = xi_e <theta'^2> scales the SE with the mean; an RMS has
        // half the relative SE (delta method); the RHI is a constant times the RMS deflection.
        for (name, exact, mc, se) in rows {
            let (rms, rms_exact, rms_se) = (mc.sqrt(), exact.sqrt(), se / (2.0 * mc.sqrt()));
            assert!((rms - rms_exact).abs() < 3.0 * rms_se, "RMS {name}");
            if name == "tire_deflection" {
                let rhi = TABLE_3_2.road_handling_index(1.0).unwrap();
                assert!((rhi * rms - rhi * rms_exact).abs() < 3.0 * rhi * rms_se);
            }
        }
    }

    #[test]
    fn quarter_car_with_road_cutoff_matches_lyapunov() {
        let mut params = ParamSet::defaults(ModelKind::QuarterCar);
        params.set("v_c", 0.1).unwrap();
        check::<5>(&benchmark::quarter_car_locked(&params), Scheme::Heun, 0.02);
    }

    #[test]
    fn sdof_benchmarks_monte_carlo_match_lyapunov() {
        check::<2>(&benchmark::sdof_without_ipva(&ParamSet::defaults(ModelKind::Sdof)), Scheme::Heun, 0.02);
        check::<2>(
            &benchmark::sdof_harvester_locked(&ParamSet::defaults(ModelKind::SdofHarvester)),
            Scheme::Heun,
            0.02,
        );
    }

    /// Each scheme's Monte Carlo equals the exact stationary law of its own discretization
    /// (a discrete Lyapunov equation), and Euler–Maruyama's O(h) bias against the continuous
    /// law is the one that equation predicts — while Heun's O(h²) bias stays below the SE.
    #[test]
    fn schemes_match_their_exact_discrete_stationary_law() {
        let system = benchmark::sdof_without_ipva(&ParamSet::defaults(ModelKind::Sdof));
        let exact = system.mean_square("theta_dot").unwrap();
        for (scheme, h, noise) in [
            (Scheme::EulerMaruyama, 0.01, Noise::Gaussian),
            (Scheme::Heun, 0.05, Noise::Gaussian),
            (Scheme::Heun, 0.05, Noise::ThreePoint),
        ] {
            let sde = system.as_sde::<2>().unwrap();
            let settings = EnsembleSettings {
                realizations: 1200,
                t_end: 800.0,
                burn_in: 100.0,
                dt: h,
                scheme,
                noise,
                ..Default::default()
            };
            let stats = ensemble::run(&sde, &settings, 3, 0x5eed, &Silent).unwrap();
            let (mc, se) = stats.channel("theta_dot");
            let discrete = system.output_mean_squares(&system.discrete_stationary_covariance(scheme, h))[0].1;
            assert!((mc - discrete).abs() < 3.0 * se, "{scheme} {noise}: MC {mc} +- {se} vs discrete exact {discrete}");
            let bias = discrete / exact - 1.0;
            match scheme {
                Scheme::EulerMaruyama => {
                    assert!(bias > 10.0 * se / exact, "EM bias {bias} should be visible")
                }
                Scheme::Heun => assert!(bias.abs() < se / exact, "Heun bias {bias} should be below the SE"),
            }
        }
    }
}
