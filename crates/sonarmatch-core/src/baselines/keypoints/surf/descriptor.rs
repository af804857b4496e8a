//! SURF orientation and descriptor (Bay et al. 2006, sections 4.1 and 4.2): Haar-wavelet
//! responses, read off the integral image, summed in a sliding window for the
//! orientation and over a 4x4 grid of sub-regions for the 64-d descriptor.

use super::hessian::InterestPoint;
use super::integral::IntegralImage;

/// Orientation samples lie within this many scales of the point.
const ORI_RADIUS: i64 = 6;
/// Haar wavelet side for the orientation, in scales.
const ORI_HAAR_SCALES: f32 = 4.0;
/// Gaussian weight of orientation samples, in scales (OpenCV's `ORI_SIGMA`).
const ORI_SIGMA_SCALES: f32 = 2.5;
/// The sliding window covers pi/3.
const ORI_WINDOW: f32 = std::f32::consts::FRAC_PI_3;
/// The window turns in steps of 5 degrees (OpenCV's `ORI_SEARCH_INC`).
const ORI_SEARCH_STEPS: usize = 72;
/// Sub-regions per side of the descriptor window.
const GRID: usize = 4;
/// Samples per side of one sub-region.
const SAMPLES_PER_REGION: usize = 5;
/// Haar wavelet side for the descriptor, in scales.
const DESC_HAAR_SCALES: f32 = 2.0;
/// Gaussian weight of descriptor samples, in scales.
const DESC_SIGMA_SCALES: f32 = 3.3;
/// Descriptor length: 4 sums in each of 4x4 sub-regions.
pub const SURF_DESCRIPTOR_LEN: usize = GRID * GRID * 4;

/// An even wavelet side of at least 2 pixels for `scales * scale`.
fn haar_side(scale: f32, scales: f32) -> i64 {
    let side = (scales * scale).round() as i64;
    (side + side % 2).max(2)
}

/// Haar responses `(dx, dy)` of side `side` (even) centred on pixel `(x, y)`: right
/// half minus left half, and bottom half minus top half.
pub fn haar(ii: &IntegralImage, x: i64, y: i64, side: i64) -> (f32, f32) {
    let h = side / 2;
    let dx = ii.box_sum(x, y - h, x + h, y + h) - ii.box_sum(x - h, y - h, x, y + h);
    let dy = ii.box_sum(x - h, y, x + h, y + h) - ii.box_sum(x - h, y - h, x + h, y);
    (dx as f32, dy as f32)
}

/// Dominant orientation of an interest point, in radians (0 = +x, y down).
pub fn orientation(ii: &IntegralImage, p: &InterestPoint) -> f32 {
    let s = p.scale;
    let side = haar_side(s, ORI_HAAR_SCALES);
    let sigma = ORI_SIGMA_SCALES * s;
    let mut samples: Vec<(f32, f32, f32)> = Vec::new(); // (angle, dx, dy)
    for j in -ORI_RADIUS..=ORI_RADIUS {
        for i in -ORI_RADIUS..=ORI_RADIUS {
            if i * i + j * j >= ORI_RADIUS * ORI_RADIUS {
                continue;
            }
            let (fx, fy) = (i as f32 * s, j as f32 * s);
            let x = (p.x + fx).round() as i64;
            let y = (p.y + fy).round() as i64;
            let weight = (-(fx * fx + fy * fy) / (2.0 * sigma * sigma)).exp();
            let (dx, dy) = haar(ii, x, y, side);
            let (dx, dy) = (dx * weight, dy * weight);
            if dx != 0.0 || dy != 0.0 {
                samples.push((dy.atan2(dx), dx, dy));
            }
        }
    }
    let mut best = (0.0f32, 0.0f32, 0.0f32); // (squared length, sum dx, sum dy)
    for k in 0..ORI_SEARCH_STEPS {
        let start =
            k as f32 * std::f32::consts::TAU / ORI_SEARCH_STEPS as f32 - std::f32::consts::PI;
        let (mut sx, mut sy) = (0.0f32, 0.0f32);
        for &(angle, dx, dy) in &samples {
            if (angle - start).rem_euclid(std::f32::consts::TAU) < ORI_WINDOW {
                sx += dx;
                sy += dy;
            }
        }
        let len = sx * sx + sy * sy;
        if len > best.0 {
            best = (len, sx, sy);
        }
    }
    best.2.atan2(best.1)
}

/// The 64-d descriptor of an interest point at orientation `angle`, unit length
/// (all zeros where the image is flat around the point).
pub fn descriptor(ii: &IntegralImage, p: &InterestPoint, angle: f32) -> [f32; SURF_DESCRIPTOR_LEN] {
    let s = p.scale;
    let side = haar_side(s, DESC_HAAR_SCALES);
    let sigma = DESC_SIGMA_SCALES * s;
    let (sin, cos) = angle.sin_cos();
    let n = GRID * SAMPLES_PER_REGION;
    let centre = (n as f32 - 1.0) / 2.0;
    let mut d = [0.0f32; SURF_DESCRIPTOR_LEN];
    for row in 0..n {
        for col in 0..n {
            // Sample offset in the point's frame, then in the image.
            let u = (col as f32 - centre) * s;
            let v = (row as f32 - centre) * s;
            let x = (p.x + u * cos - v * sin).round() as i64;
            let y = (p.y + u * sin + v * cos).round() as i64;
            let weight = (-(u * u + v * v) / (2.0 * sigma * sigma)).exp();
            let (dx, dy) = haar(ii, x, y, side);
            // Responses along the point's own axes.
            let rx = weight * (dx * cos + dy * sin);
            let ry = weight * (-dx * sin + dy * cos);
            let region = (row / SAMPLES_PER_REGION) * GRID + col / SAMPLES_PER_REGION;
            let o = region * 4;
            d[o] += rx;
            d[o + 1] += rx.abs();
            d[o + 2] += ry;
            d[o + 3] += ry.abs();
        }
    }
    let norm = d.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm > 0.0 {
        d.iter_mut().for_each(|v| *v /= norm);
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 96;

    fn image(f: impl Fn(usize, usize) -> u8) -> IntegralImage {
        let pixels: Vec<u8> = (0..N * N).map(|i| f(i % N, i / N)).collect();
        IntegralImage::new(&pixels, N, N)
    }

    fn point() -> InterestPoint {
        InterestPoint {
            x: 48.0,
            y: 48.0,
            scale: 2.0,
            response: 1.0,
        }
    }

    #[test]
    fn haar_on_a_vertical_step_by_hand() {
        // Columns >= 48 are 255, the rest 0. A side-4 wavelet at (48, 40): the right half
        // is 2 columns x 4 rows of 255 = 2040, the left half 0; top and bottom halves are
        // equal, so dy = 0.
        let ii = image(|x, _| if x >= 48 { 255 } else { 0 });
        assert_eq!(haar(&ii, 48, 40, 4), (2040.0, 0.0));
        // Away from the edge both responses vanish.
        assert_eq!(haar(&ii, 20, 40, 4), (0.0, 0.0));
    }

    #[test]
    fn orientation_follows_the_gradient() {
        // Brightness growing with x: every response points along +x, angle 0.
        let ramp_x = image(|x, _| (x * 2) as u8);
        assert!(orientation(&ramp_x, &point()).abs() < 0.1);
        // Growing with y (downwards): angle +pi/2.
        let ramp_y = image(|_, y| (y * 2) as u8);
        assert!((orientation(&ramp_y, &point()) - std::f32::consts::FRAC_PI_2).abs() < 0.1);
    }

    #[test]
    fn descriptor_of_a_ramp_by_hand() {
        // On an x-ramp at angle 0 every rx is positive and every ry zero, so each
        // sub-region has sum(rx) = sum(|rx|) and sum(ry) = sum(|ry|) = 0.
        let ii = image(|x, _| (x * 2) as u8);
        let d = descriptor(&ii, &point(), 0.0);
        let norm: f32 = d.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5);
        for region in d.chunks(4) {
            assert!(region[0] > 0.0);
            assert!((region[0] - region[1]).abs() < 1e-6);
            assert_eq!((region[2], region[3]), (0.0, 0.0));
        }
        // Turning the frame by pi swaps the sign of rx and keeps |rx|.
        let turned = descriptor(&ii, &point(), std::f32::consts::PI);
        assert!(turned.chunks(4).all(|r| r[0] < 0.0 && r[1] > 0.0));
    }

    #[test]
    fn flat_image_gives_a_zero_descriptor() {
        let ii = image(|_, _| 77);
        assert!(descriptor(&ii, &point(), 0.3).iter().all(|&v| v == 0.0));
    }
}
