//! Random streams: one per realization, a pure function of (spec seed, point key, index).
//!
//! Each realization gets its own Xoshiro256++ generator whose 256-bit state is four outputs of
//! SplitMix64 started at `splitmix64(splitmix64(splitmix64(seed) ^ key) ^ index)`. No stream
//! depends on the thread that runs it, on the chunk it sits in, or on the other points of the
//! grid, which is what makes every statistic bit-identical for any thread count, chunking,
//! sharding or restart (DESIGN.md invariant 1).
//!
//! With common random numbers ([`CommonNoise::Sweep`]) the point key is replaced by one fixed
//! key, so realization i draws the same increments at every point of the sweep: a stream is then
//! a pure function of (seed, index), and the invariant holds as before.

use rand_xoshiro::Xoshiro256PlusPlus;

use crate::integrate::noise::{self, Noise};

use crate::hash::{GOLDEN_GAMMA, splitmix64};
use rand_xoshiro::rand_core::SeedableRng;

/// Whether realization i's noise depends on the point (independent streams, the default) or
/// is the same at every point of the sweep (common random numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CommonNoise {
    /// Every point has its own streams: estimates at two points are independent.
    #[default]
    Off,
    /// Realization i has the same stream at every point of the sweep, so neighbouring points'
    /// estimates are positively correlated and their differences are far less noisy.
    Sweep,
}

/// The key that stands for the point in every stream of a common-noise sweep: a fixed value
/// (the SplitMix64 hash of the ASCII bytes of "common"), so that it depends on nothing else.
const COMMON_KEY: u64 = 0x636f_6d6d_6f6e;

impl CommonNoise {
    pub const ALL: [CommonNoise; 2] = [CommonNoise::Off, CommonNoise::Sweep];

    /// The name in a spec (`common_noise = "sweep"`) and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            CommonNoise::Off => "off",
            CommonNoise::Sweep => "sweep",
        }
    }

    pub fn from_name(name: &str) -> Option<CommonNoise> {
        CommonNoise::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The key the streams of a point with key `point_key` are drawn under.
    pub fn stream_key(self, point_key: u64) -> u64 {
        match self {
            CommonNoise::Off => point_key,
            CommonNoise::Sweep => splitmix64(COMMON_KEY),
        }
    }
}

/// The 64-bit origin of one realization's stream.
pub fn stream_origin(seed: u64, point_key: u64, realization: u64) -> u64 {
    splitmix64(splitmix64(splitmix64(seed) ^ point_key) ^ realization)
}

/// The generator of one realization.
pub fn realization_rng(seed: u64, point_key: u64, realization: u64) -> Xoshiro256PlusPlus {
    let mut state = stream_origin(seed, point_key, realization);
    let mut bytes = [0u8; 32];
    for word in bytes.chunks_exact_mut(8) {
        state = state.wrapping_add(GOLDEN_GAMMA);
        word.copy_from_slice(&splitmix64(state).to_le_bytes());
    }
    Xoshiro256PlusPlus::from_seed(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_distinct_and_repeatable() {
        let a = realization_rng(1, 2, 3).next_u64();
        assert_eq!(a, realization_rng(1, 2, 3).next_u64());
        assert_ne!(a, realization_rng(1, 2, 4).next_u64());
        assert_ne!(a, realization_rng(1, 3, 3).next_u64());
        assert_ne!(a, realization_rng(2, 2, 3).next_u64());
        // SplitMix64 reference value (seed 0 -> first output), from the published algorithm.
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn common_noise_gives_every_point_the_same_streams() {
        let (a, b) = (0x1234, 0x9876);
        assert_eq!(CommonNoise::Off.stream_key(a), a);
        assert_eq!(CommonNoise::Sweep.stream_key(a), CommonNoise::Sweep.stream_key(b));
        let draw = |key| realization_rng(5, CommonNoise::Sweep.stream_key(key), 7).next_u64();
        assert_eq!(draw(a), draw(b));
        assert_ne!(draw(a), realization_rng(5, CommonNoise::Off.stream_key(a), 7).next_u64());
        for c in CommonNoise::ALL {
            assert_eq!(CommonNoise::from_name(c.name()), Some(c));
        }
    }
}

/// Xoshiro256++ for L realizations at once, state in structure-of-arrays form so the
/// compiler steps all lanes with SIMD. Lane l produces exactly the sequence of
/// `realization_rng(seed, key, first + l)`.
#[derive(Debug, Clone)]
pub struct LaneRng<const L: usize> {
    s: [[u64; L]; 4],
    /// The rotations of xoshiro256++ (23 and 45 bits) as a pair of shift counts each, hidden
    /// from the optimizer: x86 has no 64-bit vector rotate below AVX-512, and LLVM, seeing a
    /// rotate by a constant, steps the lanes with scalar `rol` and moves every word between
    /// vector and integer registers. Two shifts and an or by counts it cannot see are the same
    /// bits and stay in vector registers: `ipva bench --scheme em --noise gaussian --dt 0.001
    /// --lanes 8 --simd avx2` rose to 1.15× the rate (3 runs of each, in turn).
    shifts: [u32; 4],
}

impl<const L: usize> LaneRng<L> {
    pub fn new(seed: u64, point_key: u64, first: u64) -> LaneRng<L> {
        let mut s = [[0u64; L]; 4];
        for l in 0..L {
            let mut state = stream_origin(seed, point_key, first + l as u64);
            for word in s.iter_mut() {
                state = state.wrapping_add(GOLDEN_GAMMA);
                word[l] = splitmix64(state);
            }
        }
        LaneRng { s, shifts: std::hint::black_box([23, 64 - 23, 45, 64 - 45]) }
    }

    /// The next 64-bit output of every lane.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)]
    pub fn next_u64s(&mut self) -> [u64; L] {
        let [s0, s1, s2, s3] = &mut self.s;
        let [left_out, right_out, left_s3, right_s3] = self.shifts;
        let mut out = [0u64; L];
        for l in 0..L {
            let sum = s0[l].wrapping_add(s3[l]);
            out[l] = ((sum << left_out) | (sum >> right_out)).wrapping_add(s0[l]);
            let t = s1[l] << 17;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            s3[l] = (s3[l] << left_s3) | (s3[l] >> right_s3);
        }
        out
    }
}

#[cfg(test)]
mod lane_tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn lanes_reproduce_the_scalar_streams() {
        let mut lanes = LaneRng::<4>::new(9, 77, 10);
        let mut scalar: Vec<_> = (10..14).map(|i| realization_rng(9, 77, i)).collect();
        for _ in 0..100 {
            let v = lanes.next_u64s();
            for (l, rng) in scalar.iter_mut().enumerate() {
                assert_eq!(v[l], rng.next_u64());
            }
        }
    }
}

/// The Wiener increments of L lanes, drawn `BATCH` steps ahead.
///
/// A draw does not depend on the state, but drawn inside the step it sits on the step's chain
/// of dependent instructions; drawn in a loop of its own, the draws of consecutive steps overlap
/// in the pipeline. Measured side by side (whole-process wall time of `ipva point` at 4,096
/// realizations, median of 7 pairs, against the step-by-step draws): the default Heun path with
/// three-point draws in 0.885× the time; Euler–Maruyama with Box–Muller pairs no measurable
/// change (1.01× against drawing each pair when its first step comes).
/// Each lane still takes its own stream's numbers in the same order, so the increments, and
/// everything after them, are the same bits as when they were drawn step by step.
#[derive(Debug, Clone)]
pub struct Increments<const L: usize> {
    noise: Noise,
    scale: f64,
    buffer: Box<[[f64; L]; BATCH]>,
    next: usize,
}

/// Steps drawn at a time: even, so that both halves of every Box–Muller pair land in one batch.
const BATCH: usize = 32;

impl<const L: usize> Increments<L> {
    /// Increments of standard deviation `scale` (= √(2D h) or √(d h)).
    pub fn new(noise: Noise, scale: f64) -> Increments<L> {
        Increments { noise, scale, buffer: Box::new([[0.0; L]; BATCH]), next: BATCH }
    }

    /// The increments of the next step, every lane.
    #[inline(always)]
    pub fn next(&mut self, rng: &mut LaneRng<L>) -> &[f64; L] {
        if self.next == BATCH {
            self.refill(rng);
            self.next = 0;
        }
        self.next += 1;
        &self.buffer[self.next - 1]
    }

    #[inline(always)]
    #[allow(clippy::needless_range_loop)]
    fn refill(&mut self, rng: &mut LaneRng<L>) {
        let scale = self.scale;
        match self.noise {
            Noise::ThreePoint => {
                for step in self.buffer.iter_mut() {
                    let bits = rng.next_u64s();
                    for l in 0..L {
                        step[l] = scale * noise::three_point(bits[l]);
                    }
                }
            }
            Noise::Gaussian => {
                for pair in self.buffer.chunks_exact_mut(2) {
                    let (a, b) = (rng.next_u64s(), rng.next_u64s());
                    for l in 0..L {
                        let (z1, z2) = noise::box_muller(a[l], b[l]);
                        pair[0][l] = scale * z1;
                        pair[1][l] = scale * z2;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod increment_tests {
    use super::*;

    /// The batch changes when a lane's numbers are drawn, never which numbers it gets: over
    /// several batches the increments equal those drawn step by step from the same streams
    /// (Box–Muller's two halves on consecutive steps, one three-point draw a step).
    #[test]
    fn batched_increments_equal_step_by_step_draws() {
        let scale = 0.3;
        for noise in [Noise::Gaussian, Noise::ThreePoint] {
            let mut batched_rng = LaneRng::<4>::new(5, 11, 40);
            let mut increments = Increments::<4>::new(noise, scale);
            let mut rng = LaneRng::<4>::new(5, 11, 40);
            let mut spare = [0.0; 4];
            for step in 0..3 * BATCH + 3 {
                let mut expected = [0.0; 4];
                match noise {
                    Noise::ThreePoint => {
                        let bits = rng.next_u64s();
                        for l in 0..4 {
                            expected[l] = scale * noise::three_point(bits[l]);
                        }
                    }
                    Noise::Gaussian if step % 2 == 0 => {
                        let (a, b) = (rng.next_u64s(), rng.next_u64s());
                        for l in 0..4 {
                            let (z1, z2) = noise::box_muller(a[l], b[l]);
                            expected[l] = scale * z1;
                            spare[l] = scale * z2;
                        }
                    }
                    Noise::Gaussian => expected = spare,
                }
                let got = increments.next(&mut batched_rng);
                assert_eq!(got.map(f64::to_bits), expected.map(f64::to_bits), "{noise}, step {step}");
            }
        }
    }
}
