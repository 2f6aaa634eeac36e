//! sin and cos together for the physical-optics hot loop, where they dominate the cost.
//!
//! Cody–Waite reduction by π/2 (a 33-bit head of π/2, so q·head is exact, plus a tail)
//! and the fdlibm minimax kernels on [−π/4, π/4]; within 2 ulp of the true values for
//! |x| < 2²⁰ (the tile phases stay below a few hundred radians). Larger arguments fall
//! back to the standard library.

// fdlibm's published constants, kept digit for digit.
#![allow(clippy::excessive_precision)]

/// π/2 to 33 significant bits: q·PIO2_HEAD is exact for |q| < 2²⁰.
const PIO2_HEAD: f64 = 1.570_796_326_734_125_614_17;
/// π/2 − PIO2_HEAD.
const PIO2_TAIL: f64 = 6.077_100_506_506_192_249_32e-11;
/// Above this |x| the reduction is no longer exact enough.
const MAX_FAST_ARGUMENT: f64 = 1_048_576.0;

const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// (sin x, cos x) for x in radians.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() >= MAX_FAST_ARGUMENT {
        return x.sin_cos();
    }
    let q = (x * core::f64::consts::FRAC_2_PI).round();
    let r = (x - q * PIO2_HEAD) - q * PIO2_TAIL;
    let z = r * r;
    let s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let c = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    match (q as i64).rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_standard_library() {
        let mut worst = 0.0f64;
        let mut x = -2000.0;
        while x < 2000.0 {
            let (s, c) = sin_cos(x);
            let (ws, wc) = x.sin_cos();
            worst = worst.max((s - ws).abs()).max((c - wc).abs());
            x += 0.012_345_678_9;
        }
        assert!(worst < 1e-15, "{worst}");
        for x in [0.0, -0.0, 1e-300, core::f64::consts::FRAC_PI_4, 1e5 + 0.3, -7e5] {
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() < 1e-15 * x.abs().max(1.0), "{x}");
            assert!((c - x.cos()).abs() < 1e-15 * x.abs().max(1.0), "{x}");
        }
        let (s, c) = sin_cos(1e9);
        assert_eq!((s, c), 1e9f64.sin_cos());
        assert!(sin_cos(f64::NAN).0.is_nan());
    }
}
