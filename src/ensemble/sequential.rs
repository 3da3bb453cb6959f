//! Sequential (adaptive) ensembles, the whole stopping rule: when to look at a point's
//! statistics ([`Adaptive::looks`]), how strict each look must be ([`bonferroni_z`]), whether
//! the point stops there and why ([`Schedule::outcome`]), and how a shard's points stopped
//! ([`Tally`], for the log). The Monte Carlo evaluator (`crate::evaluate::monte_carlo`) grows
//! the ensemble to each look and asks [`Schedule::outcome`].
//!
//! A point runs its realizations in batches whose cumulative sizes double from `first`:
//! looks at n = first, 2·first, 4·first, … and finally at the cap (`realizations`). After each
//! look the point's stopping rule is checked; the run stops at the first look where it holds,
//! or at the cap.
//!
//! Reproducible to the bit: the looks depend only on (`first`, cap), realization i's stream only
//! on (seed, point, i), and the statistics at a look are reduced over realizations 0..n in index
//! order, so a point that stops at n has exactly the statistics of a fixed run of n, whatever
//! the threads, shards, chunks, lanes or restarts.
//!
//! Repeated looks inflate the false-decision rate: a fixed-N test at z calls the wrong sign of
//! the curvature with probability at most Φ(−z) (the worst case, a true curvature → 0). Over
//! K looks the probability of a wrong call at any of them is at most Σ_k Φ(−z_k) (the union
//! bound), so each look uses the Bonferroni threshold z_K with Φ(−z_K) = Φ(−z)/K, and the
//! sequential rule's wrong-class probability per cell is at most that of one fixed test at z.
//! For z = 3 and a cap of 64× the first batch (K = 7 looks), z_K = 3.55.
//!
//! Optional futility (`futility = p`): a point whose class cannot plausibly be decided by the
//! cap stops early as `futile` (undetermined, as a point at the cap would be). "Plausibly" is
//! the predictive probability, under a flat prior on the curvature, that the curvature's
//! z-score at the cap clears z_K ([`decision_chance`]); the point stops once that is below p,
//! and only where rotation-flat is already excluded. Futility never decides a class, so it
//! cannot raise the wrong-class rate; it trades cells that might still have been decided
//! (about p of the stopped ones) for the realizations the hopeless ones would spend.

use super::pdf::{self, ClassRule};
use super::point::PointResult;

/// `[ensemble] adaptive = { first, z, metric, rel_se }`: the sequential stopping rule.
#[derive(Debug, Clone, PartialEq)]
pub struct Adaptive {
    /// Realizations before the first look (the first batch).
    pub first: u64,
    /// Stop once the class is decided at this nominal significance (per fixed test);
    /// `None`: the metric rule alone.
    pub z: Option<f64>,
    /// Stop only once this metric's standard error is below `rel_se` of its value.
    pub metric: Option<MetricTarget>,
    /// Stop as futile once the chance of deciding the class by the cap is below this.
    pub futility: Option<f64>,
}

/// A metric that must be known to a relative standard error before a point stops.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricTarget {
    pub name: String,
    pub rel_se: f64,
}

/// Why a sequential point stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopReason {
    /// The PDF class was decided (and the metric target, if any, reached).
    ClassDecided,
    /// The metric target was reached (no class rule).
    SeReached,
    /// The cap was reached without the rule holding.
    Cap,
    /// The class could not plausibly be decided by the cap (`futility`).
    Futile,
}

impl StopReason {
    pub const ALL: [StopReason; 4] =
        [StopReason::ClassDecided, StopReason::SeReached, StopReason::Cap, StopReason::Futile];

    pub fn name(self) -> &'static str {
        match self {
            StopReason::ClassDecided => "class-decided",
            StopReason::SeReached => "se-reached",
            StopReason::Cap => "cap",
            StopReason::Futile => "futile",
        }
    }

    pub fn from_name(name: &str) -> Option<StopReason> {
        StopReason::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// How a sequential point ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub reason: StopReason,
    /// Looks taken (1 = stopped after the first batch).
    pub looks: u32,
    /// The cap (the spec's `realizations`).
    pub cap: u64,
    /// The per-look significance actually applied (see the module docs).
    pub z_threshold: f64,
}

impl Adaptive {
    /// The cumulative realization counts at which the rule is checked: first·2^k below the
    /// cap, then the cap. With spectra every look but the cap is rounded up to a whole group
    /// of realizations, so no spectral group is split between two batches.
    pub fn looks(&self, cap: u64, group: Option<u64>) -> Vec<u64> {
        let round = |n: u64| group.map_or(n, |g| n.div_ceil(g) * g);
        let mut looks = Vec::new();
        let mut n = self.first;
        while round(n) < cap {
            looks.push(round(n));
            n = n.saturating_mul(2);
        }
        looks.push(cap);
        looks.dedup();
        looks
    }

    /// The significance each look uses, so that K looks together call a wrong class no more
    /// often than one fixed test at `z` (Bonferroni; see the module docs).
    pub fn z_threshold(&self, looks: usize) -> Option<f64> {
        self.z.map(|z| bonferroni_z(z, looks))
    }

    /// The looks of a point with this cap, and the class rule each applies.
    pub fn schedule(&self, cap: u64, group: Option<u64>) -> Schedule<'_> {
        let looks = self.looks(cap, group);
        let significance = self.z_threshold(looks.len()).unwrap_or(ClassRule::default().significance);
        Schedule { adaptive: self, rule: ClassRule { significance, ..ClassRule::default() }, looks, cap }
    }
}

/// One sequential point's looks and the rule checked at each.
pub struct Schedule<'a> {
    adaptive: &'a Adaptive,
    /// The class rule at every look, its significance the per-look threshold.
    pub rule: ClassRule,
    /// Cumulative realizations at each look, the last the cap.
    pub looks: Vec<u64>,
    cap: u64,
}

impl Schedule<'_> {
    /// How the point ends at look `k` (its statistics `r` after `looks[k]` realizations), or
    /// `None` if it goes on: stopped where the rule holds or the point is futile, else at the
    /// last look as `cap`.
    pub fn outcome(&self, k: usize, r: &PointResult, has_angle: bool) -> Option<Outcome> {
        let reason =
            self.stop_reason(r, has_angle).or_else(|| self.futile(r, self.looks[k]).then_some(StopReason::Futile));
        if reason.is_none() && k + 1 < self.looks.len() {
            return None;
        }
        Some(Outcome {
            reason: reason.unwrap_or(StopReason::Cap),
            looks: k as u32 + 1,
            cap: self.cap,
            z_threshold: self.rule.significance,
        })
    }

    /// Whether the point may stop after this look, and why.
    fn stop_reason(&self, r: &PointResult, has_angle: bool) -> Option<StopReason> {
        let adaptive = self.adaptive;
        let metric_ok = adaptive.metric.as_ref().is_none_or(|target| {
            r.metric(&target.name).is_some_and(|m| m.value != 0.0 && (m.se / m.value.abs()) < target.rel_se)
        });
        if !metric_ok {
            return None;
        }
        match adaptive.z {
            Some(_) if has_angle => {
                pdf::decided(&r.curvature, &r.stats, &self.rule).then_some(StopReason::ClassDecided)
            }
            Some(_) if adaptive.metric.is_none() => Some(StopReason::ClassDecided),
            _ => Some(StopReason::SeReached),
        }
    }

    /// Whether a point whose class is not decided after `n` realizations should stop as
    /// futile: rotation-flat excluded, and the predictive chance of the curvature clearing the
    /// per-look threshold by the cap below `futility` (see the module docs).
    fn futile(&self, r: &PointResult, n: u64) -> bool {
        let Some(level) = self.adaptive.futility else { return false };
        let (c, se) = (r.curvature.second_derivative, r.curvature.second_derivative_se);
        n < self.cap
            && c.is_finite()
            && se.is_finite()
            && se > 0.0
            && pdf::flat_excluded(&r.stats, &self.rule)
            && decision_chance(c / se, n, self.cap, self.rule.significance) < level
    }
}

/// How the sequential points of one shard run stopped, for the log.
#[derive(Default)]
pub struct Tally {
    points: u64,
    used: u64,
    cap: u64,
    by_reason: [u64; StopReason::ALL.len()],
}

impl Tally {
    /// Count one point that used `used` realizations.
    pub fn add(&mut self, used: u64, outcome: &Outcome) {
        self.points += 1;
        self.used += used;
        self.cap += outcome.cap;
        let i = StopReason::ALL.iter().position(|r| *r == outcome.reason).unwrap_or(0);
        self.by_reason[i] += 1;
    }

    /// `sequential: 12 class-decided, 3 cap; 41250 of 240000 realizations at the cap (17.2 %)`;
    /// `None` where no point was sequential.
    pub fn line(&self) -> Option<String> {
        if self.points == 0 {
            return None;
        }
        let reasons: Vec<String> = StopReason::ALL
            .iter()
            .zip(self.by_reason)
            .filter(|(_, n)| *n > 0)
            .map(|(r, n)| format!("{n} {}", r.name()))
            .collect();
        Some(format!(
            "sequential: {}; {} of {} realizations at the cap ({:.1} %)",
            reasons.join(", "),
            self.used,
            self.cap,
            100.0 * self.used as f64 / self.cap as f64
        ))
    }
}

/// The predictive probability that a curvature at `z_now` standard errors after `n`
/// realizations is beyond `threshold` standard errors (either sign) at `cap` realizations:
/// with a flat prior on the curvature, Z_cap ~ N(z_now √(cap/n), cap/n − 1).
pub fn decision_chance(z_now: f64, n: u64, cap: u64, threshold: f64) -> f64 {
    if n >= cap {
        return if z_now.abs() > threshold { 1.0 } else { 0.0 };
    }
    let ratio = cap as f64 / n as f64;
    let (mean, sd) = (z_now.abs() * ratio.sqrt(), (ratio - 1.0).sqrt());
    upper_tail((threshold - mean) / sd) + upper_tail((threshold + mean) / sd)
}

/// The expected number of realizations at which a point stops, given that it did not stop at
/// the first look (`looks[0]` realizations) with its curvature at `z_now` standard errors: the
/// later looks simulated under the same predictive law as [`decision_chance`] (a flat prior on
/// the curvature, so the effect per realization is δ ~ N(z_now/√n₁, 1/n₁), and the z-score's
/// numerator a random walk with drift δ). A path stops at the first look where |z| reaches
/// `threshold`, or where `futility` gives it up, else at the cap (the last look). `paths`
/// paths from a fixed stream, so the figure is reproducible. `ipva plan` projects a sweep's
/// expected cost with it; the run itself never uses it.
pub fn expected_stop(z_now: f64, looks: &[u64], threshold: f64, futility: Option<f64>, paths: u32) -> f64 {
    let (first, cap) = (looks[0] as f64, looks[looks.len() - 1]);
    if looks.len() == 1 {
        return first;
    }
    let mut counter = 0u64;
    let mut normal = || {
        counter += 2;
        let (a, b) = (crate::hash::splitmix64(counter), crate::hash::splitmix64(counter + 1));
        crate::integrate::noise::box_muller(a, b).0
    };
    let mut total = 0.0;
    for _ in 0..paths {
        let delta = (z_now + normal()) / first.sqrt();
        let (mut sum, mut before) = (z_now * first.sqrt(), first);
        let mut stop = cap as f64;
        for &n in &looks[1..] {
            let at = n as f64;
            sum += delta * (at - before) + (at - before).sqrt() * normal();
            before = at;
            let z = sum / at.sqrt();
            let given_up = futility.is_some_and(|level| n < cap && decision_chance(z, n, cap, threshold) < level);
            if z.abs() >= threshold || given_up {
                stop = at;
                break;
            }
        }
        total += stop;
    }
    total / f64::from(paths)
}

/// z_K with Φ(−z_K) = Φ(−z)/K.
pub fn bonferroni_z(z: f64, looks: usize) -> f64 {
    if looks <= 1 {
        return z;
    }
    let target = upper_tail(z) / looks as f64;
    // Φ(−x) decreases in x: bisect on [z, z + 10].
    let (mut lo, mut hi) = (z, z + 10.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if upper_tail(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The standard normal upper tail Φ(−z) = erfc(z/√2)/2, relative error below 1.2e-7
/// (the Chebyshev fit of Numerical Recipes, 3rd ed., §6.2.2).
pub fn upper_tail(z: f64) -> f64 {
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.26551223
        + t * (1.00002368
            + t * (0.37409196
                + t * (0.09678418
                    + t * (-0.18628806
                        + t * (0.27886807
                            + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn looks_double_from_the_first_batch_and_end_at_the_cap() {
        let a = Adaptive { first: 250, z: Some(3.0), metric: None, futility: None };
        assert_eq!(a.looks(16_000, None), vec![250, 500, 1000, 2000, 4000, 8000, 16_000]);
        assert_eq!(a.looks(3000, None), vec![250, 500, 1000, 2000, 3000]);
        assert_eq!(a.looks(250, None), vec![250]);
        // Spectral groups of 64: 250 -> 256, 500 -> 512, ...; the cap itself is kept.
        assert_eq!(a.looks(2100, Some(64)), vec![256, 512, 1024, 2048, 2100]);
        assert_eq!(a.looks(2048, Some(64)), vec![256, 512, 1024, 2048]);
    }

    /// The projected stopping point: a curvature far beyond the threshold stops at the next
    /// look; one at zero without futility mostly runs to the cap, and with futility stops far
    /// earlier; a stronger signal never stops later on average.
    #[test]
    fn expected_stop_follows_the_strength_of_the_signal() {
        let looks = [250, 500, 1000, 2000, 4000, 8000, 16_000];
        assert_eq!(expected_stop(30.0, &looks, 3.55, None, 400), 500.0);
        // Under the flat prior a z of 0 after 250 still leaves room for a curvature the later
        // looks resolve, but it takes several doublings; futility gives up the slowest paths.
        let undecided = expected_stop(0.0, &looks, 3.55, None, 2000);
        let given_up = expected_stop(0.0, &looks, 3.55, Some(0.2), 2000);
        let clear = expected_stop(3.0, &looks, 3.55, None, 2000);
        assert!(undecided > 2.0 * clear && given_up < undecided, "{undecided} {given_up} {clear}");
        let mut before = f64::INFINITY;
        for z in [0.5, 1.0, 1.5, 2.0, 2.5, 3.0] {
            let n = expected_stop(z, &looks, 3.55, Some(0.2), 2000);
            assert!((500.0..=16_000.0).contains(&n) && n <= before * 1.05, "z {z}: {n} after {before}");
            before = n;
        }
        assert_eq!(expected_stop(1.0, &looks, 3.55, None, 100), expected_stop(1.0, &looks, 3.55, None, 100));
        assert_eq!(expected_stop(1.0, &[250], 3.55, None, 100), 250.0);
    }

    /// Φ(−z) against tabulated values; the Bonferroni threshold inverts it.
    #[test]
    fn normal_tail_and_bonferroni_threshold() {
        for (z, tail) in [(0.0, 0.5), (1.0, 0.158_655_253_9), (3.0, 1.349_898_031_6e-3), (4.0, 3.167_124_183_3e-5)] {
            assert!((upper_tail(z) - tail).abs() < 2e-7 * tail.max(1e-3), "{z}: {}", upper_tail(z));
        }
        assert!((upper_tail(-1.0) - (1.0 - 0.158_655_253_9)).abs() < 1e-7);
        let z7 = bonferroni_z(3.0, 7);
        assert!((upper_tail(z7) * 7.0 - upper_tail(3.0)).abs() < 1e-9, "{z7}");
        assert!((z7 - 3.55).abs() < 0.01, "{z7}");
        assert_eq!(bonferroni_z(3.0, 1), 3.0);
    }

    /// The predictive chance against a direct evaluation: at n = 4000 of 24000 a z of 0.9
    /// projects to 0.9·√6 = 2.20 with spread √5 = 2.24, so clearing 3.55 has chance
    /// Φ(−0.60) + Φ(−2.57) ≈ 0.279; a z near 0 at half the cap is hopeless.
    #[test]
    fn decision_chance_is_the_predictive_probability() {
        let p = decision_chance(0.9, 4000, 24_000, 3.55);
        let direct =
            upper_tail((3.55 - 0.9 * 6f64.sqrt()) / 5f64.sqrt()) + upper_tail((3.55 + 0.9 * 6f64.sqrt()) / 5f64.sqrt());
        assert!((p - direct).abs() < 1e-12 && (p - 0.279).abs() < 0.005, "{p}");
        assert!(decision_chance(0.1, 8000, 16_000, 3.55) < 0.01);
        // z = 3 at half the cap projects to 4.24 with spread 1: Φ(0.69) = 0.755.
        assert!((decision_chance(3.0, 8000, 16_000, 3.55) - 0.755).abs() < 0.005);
        assert_eq!(decision_chance(-4.0, 100, 100, 3.55), 1.0);
        // Symmetric in the sign of the curvature.
        assert_eq!(decision_chance(-1.3, 2000, 16_000, 3.55), decision_chance(1.3, 2000, 16_000, 3.55));
    }
}
