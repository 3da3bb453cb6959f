//! One integrator step of each model, in nanoseconds per realization-step.
//!
//! `cargo bench --bench step` — a plain harness (no extra crate): each case steps a block of
//! lanes for a fixed number of steps, repeated, and reports the best of the repeats.

use std::hint::black_box;
use std::time::Instant;

use ipva::integrate::{self, Scheme};
use ipva::model::quarter_car::QuarterCar;
use ipva::model::sdof::Sdof;
use ipva::model::{ModelKind, ParamSet, Sde};

fn time_steps<const N: usize, const L: usize, M: Sde<N>>(model: &M, scheme: Scheme) -> f64 {
    let steps = 200_000 / L;
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut y = [[0.01f64; L]; N];
        let dw = [0.003f64; L];
        let t = Instant::now();
        for _ in 0..steps {
            let d0 = integrate::deriv_lanes(model, &y);
            integrate::step(scheme, model, &mut y, &d0, 0.02, black_box(&dw));
        }
        black_box(&y);
        best = best.min(t.elapsed().as_secs_f64() * 1e9 / (steps * L) as f64);
    }
    best
}

fn main() {
    let qc = QuarterCar::new(&ParamSet::defaults(ModelKind::QuarterCar));
    let sdof = Sdof::new(&ParamSet::defaults(ModelKind::Sdof));
    println!("{:<14} {:<6} {:>6} {:>12}", "model", "scheme", "lanes", "ns/step");
    for scheme in Scheme::ALL {
        for (name, l1, l8) in [
            ("quarter-car", time_steps::<7, 1, _>(&qc, scheme), time_steps::<7, 8, _>(&qc, scheme)),
            ("sdof", time_steps::<4, 1, _>(&sdof, scheme), time_steps::<4, 8, _>(&sdof, scheme)),
        ] {
            println!("{name:<14} {:<6} {:>6} {l1:>12.2}", scheme.name(), 1);
            println!("{name:<14} {:<6} {:>6} {l8:>12.2}", scheme.name(), 8);
        }
    }
}
