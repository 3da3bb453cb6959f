//! Random streams: one per realization, a pure function of (spec seed, point key, index).
//!
//! Each realization gets its own Xoshiro256++ generator whose 256-bit state is four outputs of
//! SplitMix64 started at `splitmix64(splitmix64(splitmix64(seed) ^ key) ^ index)`. No stream
//! depends on the thread that runs it, on the chunk it sits in, or on the other points of the
//! grid, which is what makes every statistic bit-identical for any thread count, chunking,
//! sharding or restart (DESIGN.md invariant 1).

use rand_xoshiro::Xoshiro256PlusPlus;

use crate::hash::{GOLDEN_GAMMA, splitmix64};
use rand_xoshiro::rand_core::SeedableRng;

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
}

/// Xoshiro256++ for L realizations at once, state in structure-of-arrays form so the
/// compiler steps all lanes with SIMD. Lane l produces exactly the sequence of
/// `realization_rng(seed, key, first + l)`.
#[derive(Debug, Clone)]
pub struct LaneRng<const L: usize> {
    s: [[u64; L]; 4],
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
        LaneRng { s }
    }

    /// The next 64-bit output of every lane.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)]
    pub fn next_u64s(&mut self) -> [u64; L] {
        let [s0, s1, s2, s3] = &mut self.s;
        let mut out = [0u64; L];
        for l in 0..L {
            out[l] = s0[l].wrapping_add(s3[l]).rotate_left(23).wrapping_add(s0[l]);
            let t = s1[l] << 17;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            s3[l] = s3[l].rotate_left(45);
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
