//! OpenCV's approximations of the exponential and the angle of a gradient
//! (`cv::hal::exp32f`, `fastAtan2`), which SIFT's orientation histograms and descriptors
//! use, with the magnitude as a square root; all three as kornia computes them on x86
//! (kornia's ARM build composes OpenCV's reciprocal estimates instead, which this does
//! not). They are not replaced by `f32::exp` and `atan2`: which histogram bin a sample
//! falls in, and so every descriptor, depends on their last bits. Each batch function is a plain loop over slices so that the compiler can
//! vectorise it (the lane-wise arithmetic is the scalar one).

use std::sync::LazyLock;

/// `exp32f`'s constant that the polynomial's coefficients are divided by.
const EXP_A0: f64 = 0.009_670_371_139_572_338;

/// Table and polynomial of the exponential: `x` in steps of 1/64 of a binary octave.
struct ExpTables {
    /// `2^(i/64) * A0`, i = 0..63.
    table: [f32; 64],
    a1: f32,
    a2: f32,
    a3: f32,
    a4: f32,
    prescale: f32,
    postscale: f32,
    min: f32,
    max: f32,
}

static EXP: LazyLock<ExpTables> = LazyLock::new(|| {
    let mut table = [0.0f32; 64];
    for (i, t) in table.iter_mut().enumerate() {
        *t = (2f64.powf(i as f64 / 64.0) * EXP_A0) as f32;
    }
    let prescale = std::f64::consts::LOG2_E * 64.0;
    let limit = 3000.0 * 64.0;
    ExpTables {
        table,
        a1: (0.055_503_393_667_531_25 / EXP_A0) as f32,
        a2: (0.240_226_510_951_330_15 / EXP_A0) as f32,
        a3: (0.693_147_180_552_144_8 / EXP_A0) as f32,
        a4: (1.0 / EXP_A0) as f32,
        prescale: prescale as f32,
        postscale: (1.0 / 64.0) as f32,
        min: (-limit / prescale) as f32,
        max: (limit / prescale) as f32,
    }
});

/// The angle polynomial's coefficients (in degrees) and its guard against 0 / 0.
struct AtanConsts {
    p1: f32,
    p3: f32,
    p5: f32,
    p7: f32,
    eps: f32,
}

static ATAN: LazyLock<AtanConsts> = LazyLock::new(|| {
    let deg = 180.0 / std::f64::consts::PI;
    AtanConsts {
        p1: (0.999_787_841_279_480_7 * deg) as f32,
        p3: (-0.325_808_397_464_097_5 * deg) as f32,
        p5: (0.155_578_651_846_328_1 * deg) as f32,
        p7: (-0.044_326_555_547_921_28 * deg) as f32,
        eps: f64::EPSILON as f32,
    }
});

#[inline(always)]
fn exp_one(c: &ExpTables, x: f32) -> f32 {
    let x = x.clamp(c.min, c.max) * c.prescale;
    let xi = x.round_ties_even() as i32;
    let xf = (x - xi as f32) * c.postscale;
    // The integer part of x / 64 goes straight into the exponent bits.
    let octave = f32::from_bits((((xi >> 6) + 127).clamp(0, 255) as u32) << 23);
    let y = c.table[(xi & 63) as usize] * octave;
    let mut z = xf + c.a1;
    z = z.mul_add(xf, c.a2);
    z = z.mul_add(xf, c.a3);
    z = z.mul_add(xf, c.a4);
    z * y
}

/// `exp32f`: replaces every value by its exponential.
pub(super) fn exp_in_place(values: &mut [f32]) {
    let c = &*EXP;
    for v in values.iter_mut() {
        *v = exp_one(c, *v);
    }
}

#[inline(always)]
fn atan2_deg_one(c: &AtanConsts, y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    let t = lo / (hi + c.eps);
    let t2 = t * t;
    let mut a = t2.mul_add(c.p7, c.p5);
    a = a.mul_add(t2, c.p3);
    a = a.mul_add(t2, c.p1);
    a *= t;
    // Selects, not branches, so that a batch vectorises.
    a = if ax >= ay { a } else { 90.0 - a };
    a = if x < 0.0 { 180.0 - a } else { a };
    if y < 0.0 {
        360.0 - a
    } else {
        a
    }
}

/// `fastAtan2` in degrees, in [0, 360]: the angle of (x, y), counter-clockwise from +x.
#[cfg(test)]
pub(super) fn atan2_deg(y: f32, x: f32) -> f32 {
    atan2_deg_one(&ATAN, y, x)
}

/// The exponential of one value (tests).
#[cfg(test)]
pub(super) fn exp(x: f32) -> f32 {
    exp_one(&EXP, x)
}

/// Magnitude `sqrt(dx^2 + dy^2)` (one fused multiply-add) and angle in degrees of each
/// gradient; `mag` and `ang` are overwritten and must be as long as `dx` and `dy`.
pub(super) fn magnitude_and_angle(dx: &[f32], dy: &[f32], mag: &mut [f32], ang: &mut [f32]) {
    let c = &*ATAN;
    debug_assert!(dx.len() == dy.len() && mag.len() == dx.len() && ang.len() == dx.len());
    let n = dx.len().min(dy.len()).min(mag.len()).min(ang.len());
    let (dx, dy, mag, ang) = (&dx[..n], &dy[..n], &mut mag[..n], &mut ang[..n]);
    for i in 0..n {
        mag[i] = dx[i].mul_add(dx[i], dy[i] * dy[i]).sqrt();
        ang[i] = atan2_deg_one(c, dy[i], dx[i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_is_within_float_precision_of_the_true_one() {
        for &x in &[-20.0f32, -3.5, -1.0, -0.125, 0.0, 0.3, 1.0, 4.0] {
            let want = x.exp();
            assert!(
                ((exp(x) - want) / want).abs() < 1e-6,
                "exp({x}) = {}",
                exp(x)
            );
        }
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn angles_of_the_axes_and_diagonals() {
        let near = |a: f32, b: f32| (a - b).abs() < 0.01;
        assert!(near(atan2_deg(0.0, 1.0), 0.0));
        assert!(near(atan2_deg(1.0, 1.0), 45.0));
        assert!(near(atan2_deg(1.0, 0.0), 90.0));
        assert!(near(atan2_deg(0.0, -1.0), 180.0));
        assert!(near(atan2_deg(-1.0, 0.0), 270.0));
        assert!(near(atan2_deg(-1.0, 1.0), 315.0));
        // 0 / 0 is guarded: the angle of no gradient is 0.
        assert_eq!(atan2_deg(0.0, 0.0), 0.0);
    }

    #[test]
    fn batches_agree_with_one_at_a_time() {
        let dx = [3.0f32, -4.0, 0.5, 0.0, -2.0];
        let dy = [4.0f32, 3.0, -0.5, -7.0, -2.0];
        let (mut m, mut a) = ([0.0f32; 5], [0.0f32; 5]);
        magnitude_and_angle(&dx, &dy, &mut m, &mut a);
        assert_eq!(m[0], 5.0);
        assert_eq!(m[1], 5.0);
        for i in 0..5 {
            assert_eq!(a[i], atan2_deg(dy[i], dx[i]));
        }
        let mut v = [-1.0f32, 0.0, 2.0];
        exp_in_place(&mut v);
        assert_eq!(v, [exp(-1.0), 1.0, exp(2.0)]);
    }
}
