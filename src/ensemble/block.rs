//! One block of L realizations stepped together in structure-of-arrays lanes.
//!
//! Lane l of a block is realization `first + l`: its random stream, its arithmetic and so its
//! result are the same whatever L is, so the lane width (like the thread count and the chunk
//! size) changes only the speed.

use std::f64::consts::PI;

use super::controls::ControlSums;
use super::pdf::CurvatureKernel;
use super::spectrum::{self, GroupSum, MAX_SIGNALS, Welch};
use super::stream::{Increments, LaneRng};
use super::{EnsembleSettings, Realization};
use crate::integrate::{self, gather};
use crate::model::{MAX_CHANNELS, Sde};

/// What a block needs to know besides the model.
pub(super) struct BlockJob<'a> {
    pub settings: &'a EnsembleSettings,
    pub kernel: Option<&'a CurvatureKernel>,
    /// The buffer slot of every channel, in channel order.
    pub slots: Vec<usize>,
    pub seed: u64,
    pub point_key: u64,
    /// The Welch plan, where spectra are asked for.
    pub spectrum: Option<&'a spectrum::WelchPlan>,
    /// Asked every 4096 steps whether to stop.
    pub progress: &'a dyn super::Progress,
}

/// Run realizations `first .. first + count` (count <= L). Valid lanes' angle counts are added
/// to `histogram`; one entry per realization is pushed to `out` (None: went non-finite).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lanes and states are indexed together throughout
pub(super) fn realize_block<const N: usize, const L: usize, M: Sde<N>>(
    model: &M,
    job: &BlockJob,
    first: u64,
    count: usize,
    histogram: &mut [u64],
    out: &mut Vec<Option<Realization>>,
    groups: &mut Vec<GroupSum>,
) {
    let settings = job.settings;
    let mut rng = LaneRng::<L>::new(job.seed, job.point_key, first);
    let (steps, burn) = settings.steps();
    let every = settings.observe_every();
    let h = settings.dt;
    let increment_sd = (model.noise_intensity() * h).sqrt();
    let mut increments = Increments::<L>::new(settings.noise, increment_sd);
    let mut controls = ControlSums::<L>::new(increment_sd);
    let angle = model.angle();
    let bins = histogram.len();
    let bin_scale = bins as f64 / (2.0 * PI);

    let initial = model.initial_state();
    let mut y: [[f64; L]; N] = std::array::from_fn(|i| [initial[i]; L]);
    let mut sums = [[0.0f64; L]; MAX_CHANNELS];
    let mut lane_histogram = vec![[0u64; L]; bins];
    // Whole turns, counted in a float (exact to 2^53) so that the unwrapped angle is lane
    // arithmetic: an i64 → f64 conversion is not a vector instruction on AVX2.
    let mut turns = [0.0f64; L];
    let mut finite = [true; L];
    let (mut start, mut lowest, mut highest) = ([0.0; L], [f64::INFINITY; L], [f64::NEG_INFINITY; L]);
    let unwrapped = |y: f64, turns: f64| y + 2.0 * PI * turns;
    let mut welch = job.spectrum.map(Welch::<L>::new);

    // The observed steps burn, burn + every, ...: counted, not found by a division per step.
    let mut next_observation = burn;
    for n in 0..steps {
        let d0 = integrate::deriv_lanes(model, &y);
        // The increments and the controls next to the drift they use; nothing else draws from
        // the stream, so where in the step they are drawn changes no bits.
        let dw = increments.next(&mut rng);
        if n >= burn {
            controls.add(model, &y, &d0, dw);
        }
        if n == next_observation {
            next_observation += every;
            observe_lanes(model, job.kernel, &y, &d0, &mut sums);
            if let Some(a) = angle {
                // The bin of every lane first (arithmetic across lanes; f64 → i32 is a vector
                // instruction on AVX2, f64 → usize is not), then the scattered counts.
                let mut bin = [0i32; L];
                for l in 0..L {
                    bin[l] = ((y[a][l] + PI) * bin_scale) as i32;
                }
                for l in 0..L {
                    lane_histogram[(bin[l].max(0) as usize).min(bins - 1)][l] += 1;
                }
                for l in 0..L {
                    let u = unwrapped(y[a][l], turns[l]);
                    if n == burn {
                        start[l] = u;
                    }
                    lowest[l] = lowest[l].min(u);
                    highest[l] = highest[l].max(u);
                }
            }
        }
        if let (Some(plan), Some(w)) = (job.spectrum, welch.as_mut())
            && n >= burn
            && (n - burn) % plan.every == 0
        {
            let mut sample = [[0.0f64; L]; MAX_SIGNALS];
            for l in 0..L {
                let mut s = [0.0f64; MAX_SIGNALS];
                model.signal(&gather(&y, l), &d0.lane(l), &mut s);
                for (k, v) in s.iter().enumerate() {
                    sample[k][l] = *v;
                }
            }
            w.push(plan, &sample);
        }
        integrate::step(settings.scheme, model, &mut y, &d0, h, dw);
        if let Some(a) = angle {
            for l in 0..L {
                finite[l] &= integrate::wrap_angle(&mut y[a][l], &mut turns[l]);
            }
        }
        if n % 4096 == 0 {
            // A stop request (SIGTERM) is honoured within a realization, not only between
            // chunks: the block returns with nothing pushed, and the short chunk is discarded.
            // Unless a stop comes, this changes nothing.
            if job.progress.cancelled() {
                return;
            }
            // Abandon a block early once every lane has blown up.
            if (0..count).all(|l| !finite[l] || (0..N).any(|i| !y[i][l].is_finite())) {
                break;
            }
        }
    }

    let observed = settings.samples() as f64;
    let observed_time = (steps - burn) as f64 * h;
    for l in 0..count {
        let means: Vec<f64> = job.slots.iter().map(|&c| sums[c][l] / observed).collect();
        let controls = controls.lane::<N, M>(l, observed_time);
        let ok =
            finite[l] && means.iter().chain(&controls).all(|m| m.is_finite()) && (0..N).all(|i| y[i][l].is_finite());
        if !ok {
            out.push(None);
            continue;
        }
        for (h, lane) in histogram.iter_mut().zip(&lane_histogram) {
            *h += lane[l];
        }
        if let Some(lane) = welch.as_ref().and_then(|w| w.lane(l)) {
            GroupSum::add(groups, first + l as u64, &lane);
        }
        let net = angle.map_or(0.0, |a| (unwrapped(y[a][l], turns[l]) - start[l]) / (2.0 * PI));
        out.push(Some(Realization {
            means,
            controls,
            full_turn: angle.is_some() && highest[l] - lowest[l] >= 2.0 * PI,
            turn_rate: net.abs() / observed_time,
        }));
    }
}

/// Add one observation of every lane to the channel sums: the model's channels and, where the
/// model has an angle, the curvature kernel's. Each lane's sample is computed by the scalar
/// `observe` (so every lane gets exactly the scalar result) and written to structure-of-arrays
/// form, then summed in a separate loop: the shape `deriv_lanes` has, which the compiler turns
/// into SIMD across lanes. Summing inside the per-lane loop (as before) kept it scalar.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn observe_lanes<const N: usize, const L: usize, M: Sde<N>>(
    model: &M,
    kernel: Option<&CurvatureKernel>,
    y: &[[f64; L]; N],
    d: &integrate::LaneDeriv<N, L>,
    sums: &mut [[f64; L]; MAX_CHANNELS],
) {
    let mut samples = [[0.0f64; L]; MAX_CHANNELS];
    for l in 0..L {
        let mut sample = [0.0f64; MAX_CHANNELS];
        model.observe(&gather(y, l), &d.lane(l), &mut sample);
        for c in 0..M::OBSERVED {
            samples[c][l] = sample[c];
        }
    }
    // The kernel in a loop of its own: inside the loop above, its branch and the angle's
    // runtime index kept the whole loop scalar.
    if let Some((a, k)) = model.angle().zip(kernel) {
        let terms = k.lane_terms(&y[a], &d.angle_cos);
        for (slot, term) in CurvatureKernel::SLOTS.iter().zip(terms) {
            samples[*slot] = term;
        }
    }
    // The model's slots and the kernel's, each a fixed trip count; a slot neither writes holds
    // +0 in `samples` and `sums` alike, so leaving it out changes no bits. Lanes outer, as in
    // `integrate::step`: with the slots outer, 16 AVX-512 lanes were summed by gathers and
    // scatters.
    let observed = M::OBSERVED.min(CurvatureKernel::SLOTS[0]);
    for l in 0..L {
        for c in 0..observed {
            sums[c][l] += samples[c][l];
        }
        for c in CurvatureKernel::SLOTS {
            sums[c][l] += samples[c][l];
        }
    }
}
