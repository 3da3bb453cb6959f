//! A branchless sin/cos that the compiler can vectorize across lanes.
//!
//! Every model evaluates sin φ and cos φ of the pendulum angle at every stage. The platform
//! libm call is opaque to the vectorizer and differs between platforms; this one is plain
//! arithmetic (fdlibm's kernels on [−π/4, π/4] after a Cody–Waite reduction by π/2), so the
//! same bits come out of the scalar path and of every SIMD width, on every machine.
//!
//! The polynomials run as fused multiply-adds (`f64::mul_add`). A fused multiply-add is one
//! correctly rounded operation in IEEE 754, so it has one result whether it is a vector
//! instruction (AVX2 + FMA, AVX-512, NEON) or, on a CPU without one, the exact software
//! routine: the bits stay the same everywhere, and only the portable path pays.

#![allow(clippy::excessive_precision)] // the published fdlibm/musl constants, digit for digit

/// π/2 split in two parts for an exact reduction (fdlibm `pio2_1`, `pio2_1t`).
const PIO2_HI: f64 = 1.570_796_326_734_125_614_17;
const PIO2_LO: f64 = 6.077_100_506_506_192_249_32e-11;
/// 1.5 · 2^52: adding and subtracting it rounds to the nearest integer, branch-free.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// (sin x, cos x) for |x| up to a few hundred (the angle is kept in [−π, π) and a stage may
/// step a little outside). Absolute error below 2e-16 there.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let shifted = x.mul_add(std::f64::consts::FRAC_2_PI, ROUNDER);
    let k = shifted - ROUNDER;
    // The low mantissa bits of `shifted` are k itself (two's complement mod 2^51): the
    // quadrant without a float-to-integer conversion, which AVX2 lacks.
    let q = shifted.to_bits() & 3;
    // k · PIO2_HI is exact (PIO2_HI has 33 significant bits), so the first fused step rounds
    // as the unfused one did; the second keeps k · PIO2_LO unrounded.
    let r = (-k).mul_add(PIO2_LO, (-k).mul_add(PIO2_HI, x));
    let z = r * r;
    let ps = z.mul_add(z.mul_add(z.mul_add(z.mul_add(z.mul_add(S6, S5), S4), S3), S2), S1);
    let s = (r * z).mul_add(ps, r);
    let pc = z.mul_add(z.mul_add(z.mul_add(z.mul_add(z.mul_add(C6, C5), C4), C3), C2), C1);
    let c = (z * z).mul_add(pc, (-0.5f64).mul_add(z, 1.0));
    let (sin, cos) = if q & 1 == 0 { (s, c) } else { (c, s) };
    let sin = if q & 2 == 0 { sin } else { -sin };
    let cos = if (q + 1) & 2 == 0 { cos } else { -cos };
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_libm() {
        let mut worst: f64 = 0.0;
        for i in -200_000..=200_000 {
            let x = i as f64 * 1e-4 + 0.123_456_789e-5;
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 4e-16, "worst error {worst}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
    }
}
