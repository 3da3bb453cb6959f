//! The fixed hashes behind every key: FNV-1a for point keys, spec hashes and column checksums,
//! SplitMix64 for mixing them and for the random streams' origins ([`crate::ensemble::stream`]).
//! Both are fixed and documented, so keys and streams never change with a Rust release.

/// SplitMix64's increment, the golden ratio times 2^64.
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 finalizer of Steele, Lea and Flood (2014), applied to `x + γ`.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(GOLDEN_GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a, 64 bit: a fixed, documented hash (std's hashers may change between releases).
#[derive(Debug, Clone)]
pub struct Fnv(u64);

/// FNV-1a's 64-bit prime.
const FNV_PRIME: u64 = 0x0100_0000_01b3;

/// The byte [`Fnv::write`] hashes after every write, so that ("ab", "c") and ("a", "bc")
/// differ: a write of `b` is FNV-1a over `b` followed by this byte.
pub const FNV_SEPARATOR: u8 = 0xff;

impl Fnv {
    pub fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    pub fn write(&mut self, bytes: &[u8]) {
        self.write_raw(bytes);
        self.write_raw(&[FNV_SEPARATOR]);
    }
    /// FNV-1a over `bytes` without the separator ([`Fnv::write`] is this and the separator).
    pub fn write_raw(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(FNV_PRIME);
        }
    }
    pub fn finish(&self) -> u64 {
        self.0
    }

    /// This hash continued by [`Fnv::write_raw`] over each of the streams that `bytes` holds
    /// end to end (each `len` bytes): their states, in order. Eight streams go in lockstep,
    /// so that their multiplications overlap (one chain waits on each product).
    pub fn continued_over(&self, bytes: &[u8], len: usize) -> Vec<Fnv> {
        const LANES: usize = 8;
        let mut out = Vec::with_capacity(bytes.len() / len.max(1));
        for group in bytes.chunks(LANES * len.max(1)) {
            let streams = group.len() / len.max(1);
            let mut h = [self.0; LANES];
            for i in 0..len {
                for (lane, h) in h.iter_mut().enumerate().take(streams) {
                    *h = (*h ^ u64::from(group[lane * len + i])).wrapping_mul(FNV_PRIME);
                }
            }
            out.extend(h[..streams].iter().map(|&s| Fnv(s)));
        }
        out
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Fnv::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_continued_in_lockstep_hash_as_one_by_one() {
        let mut start = Fnv::new();
        start.write(b"prefix");
        // 11 streams of 5 bytes: one group of eight and a partial one.
        let bytes: Vec<u8> = (0..55u8).map(|b| b.wrapping_mul(37)).collect();
        let states = start.continued_over(&bytes, 5);
        assert_eq!(states.len(), 11);
        for (stream, state) in bytes.chunks(5).zip(&states) {
            let mut h = start.clone();
            h.write_raw(stream);
            assert_eq!(state.finish(), h.finish());
        }
        let mut written = Fnv::new();
        written.write(b"ab");
        let mut raw = Fnv::new();
        raw.write_raw(&[b'a', b'b', FNV_SEPARATOR]);
        assert_eq!(written.finish(), raw.finish());
    }
}
