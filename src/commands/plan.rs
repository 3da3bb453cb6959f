//! `ipva plan SPEC`: the grid, the shards, the estimated realization-steps and the wall
//! time on this machine, from calibration runs of the first point ([`sweep_rate`]).

use std::time::Instant;

use anyhow::Result;

use crate::cli::PlanArgs;
use crate::ensemble::pdf::{self, ClassRule};
use crate::ensemble::{EnsembleSettings, Silent, sequential};
use crate::evaluate::monte_carlo;
use crate::sweep_spec::{Plan, Scope};

pub fn run(args: PlanArgs) -> Result<()> {
    // Every point checked, none kept (a 10^6-point plan holds its keys only): the few points
    // the estimates run are resolved on demand. A staged sweep's stages come from every point.
    let (source, spec) = crate::sweep_spec::SweepSpec::read(&args.spec)?;
    let scope = if spec.prune.is_some() { Scope::Whole } else { Scope::Checked };
    let plan = Plan::resolve_in(source, spec, scope)?;
    super::set_threads(args.threads)?;
    let s = &plan.settings;
    let (steps, burn) = s.steps();
    println!("sweep {}: model {}, seed {}, spec hash {}", plan.name, plan.kind, plan.seed, plan.hash_hex());
    println!("output: {}", plan.out_dir.display());
    for (key, value) in &plan.fixed {
        println!("fixed: {key} = {value}");
    }
    for axis in &plan.axes {
        let values: Vec<String> = axis.values.iter().map(|v| v.to_string()).collect();
        let derived = match &axis.fraction_of {
            Some(crate::grid::Reference::XiEMax) => " (fractions of xi_e_max)".to_string(),
            Some(crate::grid::Reference::Table { name, by, .. }) => {
                format!(" (fractions of reference {name}({by}))")
            }
            None => String::new(),
        };
        println!("axis {}{derived}: {} values: {}", axis.key, values.len(), values.join(", "));
    }
    println!(
        "ensemble: {} realizations x {} steps ({} after burn-in), t_end {}, burn_in {}, dt {}, scheme {}",
        s.realizations,
        steps,
        steps - burn,
        s.t_end,
        s.burn_in,
        s.dt,
        s.scheme
    );
    if let crate::sweep_spec::Evaluation::Moments { param, reference } = plan.method.evaluation {
        return moments_plan(&plan, param, reference);
    }
    if plan.method.evaluation == crate::sweep_spec::Evaluation::Averaged {
        return averaged_plan(&plan);
    }
    if let Some(c) = plan.method.limit_curves {
        println!("limit curves (eq. 2.17, moment method) in the ({}, {}) plane, written by the merge", c.x, c.y);
    }
    let per_point = s.realizations as f64 * steps as f64;
    let total = per_point * plan.point_count() as f64;
    let rate = sweep_rate(&plan)?;
    println!("points: {}, shards: {}, total {total:.3e} realization-steps", plan.point_count(), plan.shards.len());
    for (id, range) in plan.shard_ids().into_iter().zip(&plan.shards) {
        let work = per_point * range.len() as f64;
        println!(
            "  shard {id}: points {}..={} ({} points), {work:.3e} realization-steps, est. {}",
            range.start,
            range.end - 1,
            range.len(),
            duration(work / rate)
        );
    }
    println!(
        "calibrated on this machine: {rate:.3e} realization-steps/s with {} threads (point 0 run at two lengths, for its cost per step and per realization)",
        rayon::current_num_threads()
    );
    println!("estimated wall time: {} for all shards on this machine", duration(total / rate));
    if let Some(adaptive) = &s.adaptive {
        adaptive_plan(&plan, adaptive, rate)?;
    }
    if let Some(prune) = &plan.prune {
        pruned_plan(&plan, prune, per_point / rate);
    }
    Ok(())
}

/// A pruned sweep: the figures above are for every cell by Monte Carlo. For a screen, the
/// detector is run on every point (it costs milliseconds a point) to say exactly which cells
/// Monte Carlo will compute.
fn pruned_plan(plan: &Plan, prune: &crate::sweep_spec::prune::Prune, seconds_per_point: f64) {
    use crate::prune::screen::ScreenReason;
    use crate::sweep_spec::prune::Prune;
    let n = plan.points.len();
    match prune {
        Prune::McRefine(lattice) => {
            let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
            let coarse = lattice.coarse(&plan.lengths(), &coords).len();
            println!(
                "pruned (mc-refine, stride {}, band {}): coarse stage {coarse} of {n} points ({:.0} %, est. {}); the refine stage's size follows from the coarse classes; the figures above are the worst case",
                lattice.stride,
                lattice.band,
                100.0 * coarse as f64 / n as f64,
                duration(seconds_per_point * coarse as f64)
            );
        }
        Prune::Screen(screen) => {
            use crate::detect::averaged::{self, AveragedSettings, Horizon};
            let started = Instant::now();
            let _ = averaged::predict(
                &plan.points[0].config.params,
                &Horizon::of(&plan.settings),
                &AveragedSettings::default(),
            );
            let screen_secs = started.elapsed().as_secs_f64() * n as f64 / rayon::current_num_threads() as f64;
            // The preview is the whole screen stage, without files: skip it where that is long.
            if screen_secs > 120.0 {
                println!(
                    "pruned (screen, audit {}, band {}): the screen stage (the averaged detector on {n} points) takes about {} here; Monte Carlo then runs on the cells it is not confident about, near its predicted changes and on the audit (known once the screen ran: ipva status DIR); the figures above are the worst case",
                    screen.audit,
                    screen.band,
                    duration(screen_secs)
                );
                return;
            }
            let started = Instant::now();
            let chosen = crate::prune::screen::preview(plan, screen);
            let count = |r: ScreenReason| chosen.iter().filter(|(_, x)| *x == r).count();
            println!(
                "pruned (screen, audit {}, band {}): the averaged detector on all {n} points took {:.1} s here; Monte Carlo then on {} of them ({:.0} %: {} not confident, {} near a predicted class change, {} audit), est. {} at most (every one at the cap); {} cells take the detector's class",
                screen.audit,
                screen.band,
                started.elapsed().as_secs_f64(),
                chosen.len(),
                100.0 * chosen.len() as f64 / n as f64,
                count(ScreenReason::Unconfident),
                count(ScreenReason::ClassChange),
                count(ScreenReason::Audit),
                duration(seconds_per_point * chosen.len() as f64),
                n - chosen.len()
            );
        }
        Prune::Boundary(b) => {
            let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
            let lattice = crate::sweep_spec::prune::Lattice { stride: b.stride, band: 0 };
            let coarse = lattice.coarse(&plan.lengths(), &coords).len();
            let first = coarse as u64 * b.start;
            println!(
                "pruned (boundary, band {} cells, stride {}, audit {}): coarse stage {coarse} of {n} points at cap {} ({:.0} %): at most {first} realizations, est. {} at most; then refine and locate stages, chosen from the rows, and the audit, all of them together bounded by the budget: {} realizations ({:.1} % of every cell at the cap, {})",
                b.band,
                b.stride,
                b.audit,
                b.start,
                100.0 * coarse as f64 / n as f64,
                duration(seconds_per_point * coarse as f64 * b.start as f64 / b.cap as f64),
                b.budget,
                100.0 * b.budget as f64 / (n as f64 * b.cap as f64),
                duration(seconds_per_point * b.budget as f64 / b.cap as f64)
            );
            if let Some(start) = b.detector {
                println!(
                    "start = \"averaged\": a detector stage first, the averaged detector on all {n} points (no realizations); the coarse stage then adds the spacing-{} lattice cells of every stride box over which its predicted class changes (known once it ran: ipva status DIR), at the same cap; Monte Carlo decides every class",
                    start.spacing
                );
            }
        }
        Prune::ThreeStages => println!(
            "staged (test-three-stages, a test of the staged driver): every one of the {n} points, one of them twice with twice the realizations"
        ),
    }
}

/// A sequential sweep: the figures above are the worst case (every point at the cap). The
/// expected cost comes from a pilot: the first batch (the first look's realizations) of as many
/// points, spread evenly over the grid, as fit in [`PILOT_SECONDS`] (every point of the study
/// maps), each run with the sweep's rule. A point the rule stops there (decided, or given up by
/// futility) costs the first batch; for the others the later looks are simulated from their
/// curvature's z-score ([`sequential::expected_stop`]). The mean over the pilot, times the
/// points, is the expected cost. A map's cost sits in its few cells near the class boundary,
/// so a pilot of only some points says little (hence the standard error printed then).
fn adaptive_plan(plan: &Plan, adaptive: &sequential::Adaptive, rate: f64) -> Result<()> {
    let s = &plan.settings;
    let looks = adaptive.looks(s.realizations, s.spectrum.map(|_| crate::ensemble::spectrum::GROUP));
    let threshold = adaptive.z_threshold(looks.len());
    let rule = match threshold {
        Some(z) => format!("class decided at {z:.3} SE per look (nominal z = {:.2})", adaptive.z.unwrap_or(z)),
        None => "metric rule only".to_string(),
    };
    let metric =
        adaptive.metric.as_ref().map_or(String::new(), |m| format!(", {} to {} relative SE", m.name, m.rel_se));
    let shown: Vec<String> = looks.iter().map(|n| n.to_string()).collect();
    println!("sequential: looks at {} realizations; {rule}{metric}", shown.join(", "));
    println!("  worst case (every point at the cap): as estimated above");
    let Some(z_k) = threshold else {
        println!("  expected: not projected for a metric rule alone (its SE falls as 1/sqrt(n) from the first look)");
        return Ok(());
    };
    // The first look alone, at the sweep's per-look threshold (a run of one look would
    // otherwise apply the nominal z); futility is applied below, against the real cap.
    let first = EnsembleSettings {
        realizations: looks[0],
        adaptive: Some(sequential::Adaptive { futility: None, z: Some(z_k), ..adaptive.clone() }),
        ..s.clone()
    };
    let class_rule = ClassRule { significance: z_k, ..ClassRule::default() };
    let (steps, _) = s.steps();
    let seconds_each = looks[0] as f64 * steps as f64 / rate;
    let count = ((PILOT_SECONDS / seconds_each) as usize).clamp(1, plan.point_count());
    let pilot = spread_points(plan.point_count(), count);
    let mut projected = Vec::with_capacity(pilot.len());
    let started = Instant::now();
    for &i in &pilot {
        let r = monte_carlo::evaluate(&plan.point(i)?.config, &first, plan.seed, &Silent)
            .map_err(|e| anyhow::anyhow!("first batch of point {i}: {e}"))?;
        let decided = r.sequential.is_some_and(|o| o.reason != sequential::StopReason::Cap);
        let z1 = r.curvature.second_derivative / r.curvature.second_derivative_se;
        // Futility needs rotation-flat excluded; taken as the first look has it.
        let futility = adaptive.futility.filter(|_| pdf::flat_excluded(&r.stats, &class_rule));
        let given_up =
            futility.is_some_and(|level| sequential::decision_chance(z1, looks[0], s.realizations, z_k) < level);
        let mut n = if decided || given_up || !z1.is_finite() {
            looks[0] as f64
        } else {
            sequential::expected_stop(z1, &looks, z_k, futility, PILOT_PATHS)
        };
        // A metric target as well: its relative SE falls as 1/sqrt(n) (the later of the two).
        if let Some(target) = &adaptive.metric
            && let Some(m) = r.metric(&target.name)
        {
            let needed = looks[0] as f64 * (m.se / m.value.abs() / target.rel_se).powi(2);
            n = n.max(needed.min(s.realizations as f64));
        }
        projected.push(n);
    }
    // The pilot ran whole realizations of the sweep's path on many points, which times the
    // path far better than the short calibration runs above (docs/kernel.md).
    let pilot_rate = pilot.len() as f64 * looks[0] as f64 * steps as f64 / started.elapsed().as_secs_f64();
    let k = projected.len() as f64;
    let mean = projected.iter().sum::<f64>() / k;
    let total = mean * steps as f64 * plan.point_count() as f64;
    let sampled = if pilot.len() < plan.point_count() {
        // The standard error of the mean over a sample of the grid (finite population).
        let var = projected.iter().map(|n| (n - mean).powi(2)).sum::<f64>() / (k - 1.0).max(1.0);
        let se = (var / k * (1.0 - k / plan.point_count() as f64)).sqrt() * steps as f64 * plan.point_count() as f64;
        format!(" (± {} from sampling {} of {} points)", duration(se / pilot_rate), pilot.len(), plan.point_count())
    } else {
        String::new()
    };
    println!(
        "  expected, from the first batch of {} of {} points and their later looks projected: {mean:.0} realizations per point on average, {total:.3e} realization-steps, {}{sampled} at the pilot's {pilot_rate:.3e} realization-steps/s",
        pilot.len(),
        plan.point_count(),
        duration(total / pilot_rate)
    );
    Ok(())
}

/// The longest a sequential plan's pilot runs (first batches), estimated from the calibration.
const PILOT_SECONDS: f64 = 20.0;

/// Simulated paths per pilot point ([`sequential::expected_stop`]).
const PILOT_PATHS: u32 = 4000;

/// `count` point indices spread evenly over `0..n`, both ends included.
fn spread_points(n: usize, count: usize) -> Vec<usize> {
    let k = count.min(n);
    if k <= 1 {
        return vec![0; k];
    }
    (0..k).map(|j| (j * (n - 1) + (k - 1) / 2) / (k - 1)).collect()
}

/// A moment-method sweep: no Monte Carlo. Its points' cost varies over the grid (the
/// continuation from the reference is longer for some), so the estimate is the median cost of
/// points spread evenly over the grid, as many as [`MOMENT_PILOT_POINTS`] or as fit in
/// [`MOMENT_PILOT_SECONDS`], after one untimed run that pays the process's first-use costs
/// (point 0 alone can be far from the median: docs/kernel.md).
fn moments_plan(plan: &Plan, param: &str, reference: f64) -> Result<()> {
    println!(
        "method: moments (Gaussian closure, eq. 2.13), each point continued in {param} from {param} = {reference}"
    );
    if let Some(c) = plan.method.limit_curves {
        println!("limit curves (eq. 2.17) in the ({}, {}) plane, written by the merge", c.x, c.y);
    }
    let predict = |index: usize| {
        crate::detect::moments::predict(&plan.point(index)?.config.params, param, reference)
            .map(|_| ())
            .map_err(|e| anyhow::anyhow!("point {index}: {e}"))
    };
    predict(0)?;
    let started = Instant::now();
    let mut seconds = Vec::new();
    for index in spread_points(plan.point_count(), MOMENT_PILOT_POINTS) {
        let point_started = Instant::now();
        predict(index)?;
        seconds.push(point_started.elapsed().as_secs_f64());
        if started.elapsed().as_secs_f64() > MOMENT_PILOT_SECONDS {
            break;
        }
    }
    seconds.sort_by(f64::total_cmp);
    let median = seconds[seconds.len() / 2];
    println!("points: {}, shards: {}", plan.point_count(), plan.shards.len());
    println!(
        "{} points spread over the grid took {median:.3} s each (median); estimated wall time: {}",
        seconds.len(),
        duration(median * plan.point_count() as f64)
    );
    Ok(())
}

/// The most points a moment-method plan times, and the seconds it spends on them at most.
const MOMENT_PILOT_POINTS: usize = 32;
const MOMENT_PILOT_SECONDS: f64 = 2.0;

/// An averaged-dynamics sweep: no Monte Carlo; the estimate is the first point's cost.
fn averaged_plan(plan: &Plan) -> Result<()> {
    use crate::detect::averaged::{self, AveragedSettings, Horizon};
    println!("method: averaged pendulum dynamics (1-D Fokker-Planck of the slow angle, docs/averaged.md)");
    let started = Instant::now();
    averaged::predict(&plan.point(0)?.config.params, &Horizon::of(&plan.settings), &AveragedSettings::default())
        .map_err(|e| anyhow::anyhow!("point 0: {e}"))?;
    let secs = started.elapsed().as_secs_f64();
    println!("points: {}, shards: {}", plan.point_count(), plan.shards.len());
    println!("point 0 took {secs:.3} s; estimated wall time: {}", duration(secs * plan.point_count() as f64));
    Ok(())
}

fn duration(secs: f64) -> String {
    if secs < 120.0 {
        format!("{secs:.1} s")
    } else if secs < 7200.0 {
        format!("{:.1} min", secs / 60.0)
    } else {
        format!("{:.1} h", secs / 3600.0)
    }
}

/// Realization-steps per second of the sweep path: the first point, run briefly with the
/// sweep's model, scheme, noise, step, lanes, instruction set, observation interval,
/// histogram, spectra and burn-in fraction (results discarded). `ipva plan` estimates from it
/// and `ipva bench SPEC` prints it as the `sweep` row.
///
/// A realization costs a fixed part (its streams, its block's buffers, its reduction) and a
/// part per step; a short run alone would charge the fixed part to every step and overestimate
/// long runs (docs/kernel.md). So the same realizations are timed at a short length
/// and at twice it, the difference gives the cost per step, and the rate is that of a
/// realization of the sweep's full length. Each run is doubled in realizations until it lasts a
/// third of a second, so that start-up costs do not dominate.
pub(super) fn sweep_rate(plan: &Plan) -> Result<f64> {
    let s = &plan.settings;
    let all = (s.t_end / s.dt).round() as u64;
    // At least one whole spectral segment after the burn-in, or the PSD has nothing to average.
    let segment = s.spectrum.as_ref().map_or(0, |sp| (sp.segment as f64 * sp.interval / s.dt).ceil() as u64 + 1);
    let burn_fraction = s.burn_in / s.t_end;
    let observed_needed = (segment as f64 / (1.0 - burn_fraction)).ceil() as u64;
    let short = all.min(4000).max(observed_needed.min(all));
    let (realizations, short_secs) = timed_run(plan, short, None)?;
    let long = (2 * short).min(all);
    if long == short {
        return Ok(realizations as f64 * short as f64 / short_secs);
    }
    let (_, long_secs) = timed_run(plan, long, Some(realizations))?;
    // Seconds per realization-step, and per realization; noise can make the fixed part come
    // out negative, which is then taken as none.
    let per_step = ((long_secs - short_secs) / (realizations as f64 * (long - short) as f64)).max(1e-15);
    let fixed = (short_secs / realizations as f64 - per_step * short as f64).max(0.0);
    Ok(all as f64 / (fixed + per_step * all as f64))
}

/// The sweep's ensemble shortened for a calibration run of `realizations`, fixed: a sequential
/// one could stop after its first look and leave the rest unrun, and the rate, counted for all
/// of them, would come out up to cap/first times too high.
fn calibration_settings(s: &EnsembleSettings, realizations: u64, burn_in: f64, t_end: f64) -> EnsembleSettings {
    EnsembleSettings { realizations, burn_in, t_end, adaptive: None, ..s.clone() }
}

/// A calibration run of point 0 over `steps` steps (the sweep's burn-in fraction) with
/// `realizations`, or with as many as make it last a third of a second: the realizations and
/// the seconds.
fn timed_run(plan: &Plan, steps: u64, realizations: Option<u64>) -> Result<(u64, f64)> {
    let s = &plan.settings;
    let t_end = steps as f64 * s.dt;
    let burn_in = ((t_end * s.burn_in / s.t_end / s.dt).floor() * s.dt).min(t_end - s.dt);
    let mut n = realizations.unwrap_or((4 * rayon::current_num_threads() * s.chunk).max(32) as u64);
    let point = plan.point(0)?;
    loop {
        let settings = calibration_settings(s, n, burn_in, t_end);
        let started = Instant::now();
        monte_carlo::evaluate(&point.config, &settings, plan.seed, &Silent)
            .map_err(|e| anyhow::anyhow!("calibration run: {e}"))?;
        let secs = started.elapsed().as_secs_f64().max(1e-6);
        if realizations.is_some() || secs >= 0.33 || n >= s.realizations {
            return Ok((n, secs));
        }
        n = (n * 2).min(s.realizations);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ensemble::sequential::Adaptive;
    use crate::model::{ModelKind, PointConfig};

    /// A sequential sweep's calibration runs every realization it counts: at a lenient z = 0.5
    /// the stopping rule alone would end the run after its first look (32 of 256).
    #[test]
    fn calibration_runs_every_realization_it_counts() {
        let point = PointConfig::resolve(ModelKind::QuarterCar, &[]).unwrap();
        let adaptive = Adaptive { first: 32, z: Some(0.5), metric: None, futility: None };
        let sweep = EnsembleSettings { realizations: 2048, adaptive: Some(adaptive), ..Default::default() };
        let sequential = EnsembleSettings { realizations: 256, t_end: 20.0, burn_in: 5.0, ..sweep.clone() };
        let stopped = monte_carlo::evaluate(&point, &sequential, 1, &Silent).unwrap();
        assert!(stopped.stats.realizations < 256, "the rule should stop early here: {}", stopped.stats.realizations);
        let calibration =
            monte_carlo::evaluate(&point, &calibration_settings(&sweep, 256, 5.0, 20.0), 1, &Silent).unwrap();
        assert_eq!(calibration.stats.realizations, 256);
        assert!(calibration.sequential.is_none());
    }
}
