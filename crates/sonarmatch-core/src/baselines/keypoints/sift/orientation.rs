//! Orientation assignment (`calcOrientationHist`, Lowe 2004 section 5): a 36-bin
//! histogram of gradient angles around the extremum, weighted by magnitude and a
//! Gaussian, smoothed, and one keypoint per peak within 80% of the highest.
//!
//! The histogram is summed in OpenCV's sample order (rows, then columns), and its first
//! `4 * floor(n / 4)` samples are added as a rounded product, the rest with a fused
//! multiply-add, as OpenCV's vectorised loop and its tail do: float sums depend on both.

use super::extrema::Extremum;
use super::samples::Samples;

const BINS: usize = 36;
/// Window radius in units of the keypoint's scale (`SIFT_ORI_RADIUS`).
const RADIUS: f32 = 4.5;
/// Gaussian weight's sigma in units of the keypoint's scale (`SIFT_ORI_SIG_FCTR`).
const SIGMA: f32 = 1.5;
/// A secondary peak counts from this share of the highest (`SIFT_ORI_PEAK_RATIO`).
const PEAK_RATIO: f32 = 0.8;

/// An extremum with one dominant orientation, degrees counter-clockwise in [0, 360).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Oriented {
    pub extremum: Extremum,
    pub angle: f32,
}

/// An angle of a full turn to within rounding is 0 (OpenCV's `if (abs(angle - 360) <
/// FLT_EPSILON) angle = 0`).
pub(super) fn snap_full_turn(angle: f32) -> f32 {
    if (angle - 360.0).abs() < f32::EPSILON {
        0.0
    } else {
        angle
    }
}

/// Appends one [`Oriented`] per orientation peak of `e`, found in `img` (`w x h`), the
/// Gaussian layer it was detected in.
pub(super) fn assign(
    img: &[f32],
    w: usize,
    h: usize,
    e: &Extremum,
    samples: &mut Samples,
    out: &mut Vec<Oriented>,
) {
    let octave = e.packed & 255;
    let scale = e.size * 0.5 / (1u32 << octave) as f32;
    let radius = (RADIUS * scale).round_ties_even() as i32;
    let sigma = SIGMA * scale;
    let exp_scale = -1.0 / (2.0 * sigma * sigma);
    let (w_i, h_i) = (w as i32, h as i32);
    let (y0, y1) = ((e.row - radius).max(1), (e.row + radius).min(h_i - 2));
    let (x0, x1) = ((e.col - radius).max(1), (e.col + radius).min(w_i - 2));

    let s = samples;
    let (nx, ny) = ((x1 - x0 + 1).max(0) as usize, (y1 - y0 + 1).max(0) as usize);
    let n = nx * ny;
    s.resize(n);
    for (t, y) in (y0..=y1).enumerate() {
        let i = y - e.row;
        s.gradients(img, w, y as usize, x0 as usize, t * nx, nx);
        for (weight, j) in s.weight[t * nx..(t + 1) * nx].iter_mut().zip(x0 - e.col..) {
            *weight = (i * i + j * j) as f32 * exp_scale;
        }
    }
    s.finish();

    let mut raw = [0.0f32; BINS];
    let rounded = n & !3;
    for k in 0..n {
        let mut bin = ((BINS as f32 / 360.0) * s.ang[k]).round_ties_even() as i32;
        if bin >= BINS as i32 {
            bin -= BINS as i32;
        }
        if bin < 0 {
            bin += BINS as i32;
        }
        let b = bin as usize;
        raw[b] = if k < rounded {
            raw[b] + s.weight[k] * s.mag[k]
        } else {
            s.weight[k].mul_add(s.mag[k], raw[b])
        };
    }

    // Circular smoothing with (1 4 6 4 1) / 16.
    let mut hist = [0.0f32; BINS];
    for (i, out) in hist.iter_mut().enumerate() {
        let at = |d: usize| raw[(i + d) % BINS];
        let (m2, m1, c, p1, p2) = (at(BINS - 2), at(BINS - 1), at(0), at(1), at(2));
        *out = (m2 + p2).mul_add(1.0 / 16.0, (m1 + p1).mul_add(4.0 / 16.0, c * (6.0 / 16.0)));
    }
    let highest = hist[1..]
        .iter()
        .fold(hist[0], |m, &v| if v > m { v } else { m });
    let threshold = highest * PEAK_RATIO;
    for j in 0..BINS {
        let left = hist[(j + BINS - 1) % BINS];
        let right = hist[(j + 1) % BINS];
        let v = hist[j];
        if v > left && v > right && v >= threshold {
            // The parabola's peak through the bin and its neighbours.
            let mut bin = j as f32 + 0.5 * (left - right) / (left - 2.0 * v + right);
            if bin < 0.0 {
                bin += BINS as f32;
            } else if bin >= BINS as f32 {
                bin -= BINS as f32;
            }
            out.push(Oriented {
                extremum: *e,
                angle: snap_full_turn((-(360.0 / BINS as f32)).mul_add(bin, 360.0)),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ramp_rising_to_the_right_points_at_zero_degrees() {
        // Grey value = 4 x: every gradient is (8, 0), the angle 0.
        let (w, h) = (31usize, 31usize);
        let img: Vec<f32> = (0..w * h).map(|i| 4.0 * (i % w) as f32).collect();
        let e = Extremum {
            x: 15.0,
            y: 15.0,
            size: 4.0,
            response: 1.0,
            packed: 0,
            layer: 1,
            col: 15,
            row: 15,
        };
        let mut out = Vec::new();
        assign(&img, w, h, &e, &mut Samples::default(), &mut out);
        assert_eq!(out.len(), 1);
        assert!(out[0].angle.abs() < 1e-3, "angle {}", out[0].angle);
        // Rising upwards (towards row 0): gradient (0, +) in OpenCV's y-up sense, 90 degrees;
        // the keypoint's angle is 360 - 90 = 270, counted the other way round.
        let img: Vec<f32> = (0..w * h).map(|i| 4.0 * (h - i / w) as f32).collect();
        let mut out = Vec::new();
        assign(&img, w, h, &e, &mut Samples::default(), &mut out);
        assert_eq!(out.len(), 1);
        assert!(
            (out[0].angle - 270.0).abs() < 1e-3,
            "angle {}",
            out[0].angle
        );
    }
}
