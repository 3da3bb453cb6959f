//! Wiener increments: standard normal variates, or three-point variables of matching moments.
//!
//! Both are pure arithmetic on the lanes' 64-bit outputs, so they vectorize and give the same
//! bits at every lane width.
//!
//! - `gaussian`: Box–Muller, r = √(−2 ln u₁), (r cos 2πu₂, r sin 2πu₂), both halves used.
//! - `three-point`: ξ = ±√3 with probability 1/6 each, 0 with 2/3. Its moments up to the fifth
//!   equal the normal's, which is all a weak-order-2 scheme needs (Kloeden & Platen, ch. 14.2);
//!   Euler–Maruyama (weak order 1) would accept even ±1 coin flips. It costs one draw instead of
//!   a logarithm, a square root and a sine. For a linear SDE the stationary second moments of
//!   the discretization depend only on the increments' variance, so they are exactly those of
//!   the Gaussian run (tested against the discrete Lyapunov solution).

#![allow(clippy::excessive_precision)] // the published fdlibm/musl constants, digit for digit

use crate::model::trig::sin_cos;

/// Which increment distribution a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Noise {
    Gaussian,
    ThreePoint,
}

impl Noise {
    pub fn name(self) -> &'static str {
        match self {
            Noise::Gaussian => "gaussian",
            Noise::ThreePoint => "three-point",
        }
    }

    pub fn from_name(name: &str) -> Option<Noise> {
        match name {
            "gaussian" => Some(Noise::Gaussian),
            "three-point" => Some(Noise::ThreePoint),
            _ => None,
        }
    }
}

impl std::fmt::Display for Noise {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A uniform in [0, 1) from the top 52 bits: they become the mantissa of a number in
/// [1, 2), and 1 is subtracted. Pure bit operations, where an integer-to-float conversion
/// would not vectorize on AVX2.
#[inline(always)]
pub fn uniform(bits: u64) -> f64 {
    f64::from_bits(0x3ff0_0000_0000_0000 | (bits >> 12)) - 1.0
}

/// ±√3 with probability 1/6 each, else 0.
#[inline(always)]
pub fn three_point(bits: u64) -> f64 {
    let u = uniform(bits);
    let root3 = 1.732_050_807_568_877_2;
    if u < 1.0 / 6.0 {
        -root3
    } else if u < 2.0 / 6.0 {
        root3
    } else {
        0.0
    }
}

/// Two independent standard normals from two 64-bit draws (Box–Muller).
#[inline(always)]
pub fn box_muller(a: u64, b: u64) -> (f64, f64) {
    // u1 in (0, 1] so the logarithm is finite.
    let u1 = 1.0 - uniform(a);
    let r = (-2.0 * ln(u1)).sqrt();
    let (s, c) = sin_cos(2.0 * std::f64::consts::PI * uniform(b));
    (r * c, r * s)
}

/// Natural logarithm of a positive normal number (musl's `log`, branch-free for x in (0, 1]),
/// its polynomial and final sum in fused multiply-adds (see `model::trig`).
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    const LG1: f64 = 6.666_666_666_666_735_130e-01;
    const LG2: f64 = 3.999_999_999_940_941_908e-01;
    const LG3: f64 = 2.857_142_874_366_239_149e-01;
    const LG4: f64 = 2.222_219_843_214_978_396e-01;
    const LG5: f64 = 1.818_357_216_161_805_012e-01;
    const LG6: f64 = 1.531_383_769_920_937_332e-01;
    const LG7: f64 = 1.479_819_860_511_658_591e-01;
    let bits = x.to_bits();
    let mut hx = (bits >> 32) as u32;
    hx = hx.wrapping_add(0x3ff0_0000 - 0x3fe6_a09e);
    let k = (hx >> 20) as i32 - 0x3ff;
    hx = (hx & 0x000f_ffff) + 0x3fe6_a09e;
    let x = f64::from_bits((u64::from(hx) << 32) | (bits & 0xffff_ffff));
    let f = x - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * w.mul_add(w.mul_add(LG6, LG4), LG2);
    let t2 = z * w.mul_add(w.mul_add(w.mul_add(LG7, LG5), LG3), LG1);
    let dk = f64::from(k);
    dk.mul_add(LN2_HI, (s.mul_add(hfsq + t1 + t2, dk * LN2_LO) - hfsq) + f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_agrees_with_libm() {
        for i in 1..100_000u64 {
            let x = i as f64 / 100_000.0;
            assert!((ln(x) - x.ln()).abs() <= 4.0 * f64::EPSILON * x.ln().abs().max(1.0), "{x}");
        }
        let tiny = 2f64.powi(-52);
        assert!((ln(tiny) - tiny.ln()).abs() < 1e-14);
    }

    #[test]
    fn increment_moments() {
        let mut rng = crate::ensemble::stream::LaneRng::<1>::new(1, 2, 3);
        let n = 400_000;
        let (mut g2, mut g4, mut t2, mut t4) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let (a, b) = box_muller(rng.next_u64s()[0], rng.next_u64s()[0]);
            let t = three_point(rng.next_u64s()[0]);
            g2 += a * a + b * b;
            g4 += a.powi(4) + b.powi(4);
            t2 += t * t;
            t4 += t.powi(4);
        }
        let n = n as f64;
        // E z^2 = 1 (SE ~ sqrt(2/2n)), E z^4 = 3 (SE ~ sqrt(96/2n)).
        assert!((g2 / (2.0 * n) - 1.0).abs() < 0.01 && (g4 / (2.0 * n) - 3.0).abs() < 0.06);
        assert!((t2 / n - 1.0).abs() < 0.01 && (t4 / n - 3.0).abs() < 0.06);
    }
}
