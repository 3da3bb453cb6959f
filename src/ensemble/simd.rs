//! The instruction sets that step the lanes, and the lane width each runs by default. Every
//! choice gives the same bits; the measurements behind the defaults are in docs/kernel.md.

/// Which instructions step the lanes. All give bit-identical results: the kernels use no
/// platform libm, only IEEE-exact elementwise arithmetic and fused multiply-adds, which are
/// correctly rounded too (`model::trig`). The vector paths run the fused multiply-adds as
/// instructions; on x86-64 the portable path calls the exact software routine for each, so it
/// is far slower than the vector paths (it is the fallback for CPUs without AVX2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Simd {
    /// The widest the CPU has: AVX-512, else AVX2, else portable.
    Auto,
    /// Baseline x86-64 (SSE2) or whatever the target's default is.
    Portable,
    /// AVX2 with FMA, else portable.
    Avx2,
    /// AVX-512F, else AVX2, else portable.
    Avx512,
}

impl Simd {
    pub fn name(self) -> &'static str {
        match self {
            Simd::Auto => "auto",
            Simd::Portable => "portable",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }

    pub fn from_name(name: &str) -> Option<Simd> {
        [Simd::Auto, Simd::Portable, Simd::Avx2, Simd::Avx512].into_iter().find(|s| s.name() == name)
    }

    /// What `self` means on this CPU: `auto` the widest it has (AVX-512's 16 lanes step the
    /// default path faster than AVX2's 8); AVX-512 asked for on a node without it, AVX2.
    pub fn resolve(self) -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            let avx512 = std::arch::is_x86_feature_detected!("avx512f");
            // The kernels' fused multiply-adds run as instructions on both vector paths.
            let avx2 = std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
            match self {
                Simd::Auto | Simd::Avx512 if avx512 => Simd::Avx512,
                Simd::Auto | Simd::Avx512 if avx2 => Simd::Avx2,
                Simd::Auto | Simd::Avx512 => Simd::Portable,
                Simd::Avx2 if !avx2 => Simd::Portable,
                other => other,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Simd::Portable
        }
    }
}

/// The lane width on an instruction set: two of its registers per state variable (4 lanes
/// portable, 8 on AVX2, 16 on AVX-512). One register per state leaves the step a single chain
/// of dependent operations (the sine's Horner polynomial, the 2 × 2 solve's division), whose
/// latency then sets the pace; two let the core interleave two chains; four spill the state.
pub fn default_lanes(simd: Simd) -> usize {
    match simd.resolve() {
        Simd::Avx512 => 16,
        Simd::Avx2 => 8,
        _ => 4,
    }
}
