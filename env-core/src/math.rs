//! Branch-free `sin`/`cos` that the compiler can vectorise over lanes.
//!
//! `f64::sin` calls libm and blocks auto-vectorisation, so the batched structure-of-arrays step would be no faster
//! than a loop. These kernels use the fdlibm minimax polynomials on [−π/4, π/4] and a three-part Cody–Waite
//! reduction by π/2, with the quadrant chosen by float arithmetic and selects only. The same code runs for one env
//! and for a lane of eight, so scalar and batched stepping agree bit for bit.
//!
//! Accuracy: within 1 ulp-ish (absolute error ≤ 2.3e-16, tested) for |x| ≤ [`FAST_TRIG_LIMIT_RAD`]; beyond it the
//! callers fall back to libm.

#![allow(clippy::excessive_precision)] // fdlibm constants, kept digit for digit

/// Above this magnitude the reduction loses bits and callers fall back to `f64::sin_cos`.
pub const FAST_TRIG_LIMIT_RAD: f64 = 1.0e5;

const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
// π/2 split into three parts (fdlibm's pio2_1, pio2_2, pio2_3): j·PIO2_1 is exact for |j| < 2^20.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
// 1.5 · 2^52: adding and subtracting it rounds to the nearest integer (ties to even) for |y| < 2^51.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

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

/// `(sin x, cos x)` without branches on the value; valid for |x| ≤ [`FAST_TRIG_LIMIT_RAD`].
#[inline(always)]
#[allow(clippy::inline_always)] // must inline into the lane loops to vectorise
#[allow(clippy::float_cmp)] // q is an exact small integer held in a float
pub fn sin_cos_kernel(x: f64) -> (f64, f64) {
    let j = (x * TWO_OVER_PI + ROUND_MAGIC) - ROUND_MAGIC;
    let r = ((x - j * PIO2_1) - j * PIO2_2) - j * PIO2_3;
    let z = r * r;
    let sin_r = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let cos_r =
        w + (((1.0 - w) - hz) + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))));
    // Quadrant q = j mod 4 in {0, 1, 2, 3}, computed in floats so the selects vectorise.
    // floor(j / 4) = round((j − 1.5) / 4) for integer j (never a tie); the magic-number rounding needs only SSE2,
    // whereas `floor` is a libm call on baseline x86-64 and would stop the lane loop from vectorising.
    let q = j - 4.0 * (((j - 1.5) * 0.25 + ROUND_MAGIC) - ROUND_MAGIC);
    let odd = q == 1.0 || q == 3.0;
    let (s, c) = if odd { (cos_r, sin_r) } else { (sin_r, cos_r) };
    let sin_sign = if q >= 2.0 { -1.0 } else { 1.0 };
    let cos_sign = if q == 1.0 || q == 2.0 { -1.0 } else { 1.0 };
    (sin_sign * s, cos_sign * c)
}

/// `(sin x, cos x)` for any finite `x`: the fast kernel, or libm beyond [`FAST_TRIG_LIMIT_RAD`].
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= FAST_TRIG_LIMIT_RAD {
        sin_cos_kernel(x)
    } else {
        x.sin_cos()
    }
}

/// Lane-wise `sin_cos`: the kernel over all lanes, then a libm fix-up for any lane out of range.
#[inline(always)]
#[allow(clippy::inline_always)]
pub fn sin_cos_lanes<const L: usize>(x: &[f64; L]) -> ([f64; L], [f64; L]) {
    let mut s = [0.0; L];
    let mut c = [0.0; L];
    let mut out_of_range = false;
    for l in 0..L {
        (s[l], c[l]) = sin_cos_kernel(x[l]);
        out_of_range |= x[l].abs() > FAST_TRIG_LIMIT_RAD || x[l].is_nan();
    }
    if out_of_range {
        for l in 0..L {
            (s[l], c[l]) = sin_cos(x[l]);
        }
    }
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_matches_libm_over_the_valid_range() {
        let mut worst = 0.0_f64;
        let n = 400_000;
        for i in 0..=n {
            let x = -50.0 + 100.0 * f64::from(i) / f64::from(n);
            let (s, c) = sin_cos_kernel(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        for &x in &[
            0.0,
            -0.0,
            1e-300,
            std::f64::consts::FRAC_PI_4,
            1.0e4,
            -9.9e4,
            FAST_TRIG_LIMIT_RAD,
        ] {
            let (s, c) = sin_cos_kernel(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst <= 2.3e-16, "worst abs error {worst:e}");
    }

    #[test]
    fn out_of_range_lanes_fall_back_to_libm() {
        let x = [0.3, 1.0e9, -2.0e12, 1.0];
        let (s, c) = sin_cos_lanes(&x);
        for l in 0..4 {
            assert!((s[l] - x[l].sin()).abs() < 1e-15);
            assert!((c[l] - x[l].cos()).abs() < 1e-15);
        }
    }

    #[test]
    fn nan_propagates() {
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
    }
}
