//! The Fast-Hessian detector of Bay et al. 2006: the determinant of box-filter
//! approximations of the Hessian, over octaves of growing filters, local maxima in
//! 3x3x3 neighbourhoods refined to sub-pixel and sub-scale precision.

use super::integral::IntegralImage;

/// Octaves searched (OpenCV's `nOctaves = 4`). On a 96x96 patch the fourth octave's
/// filters (51 to 195 pixels) barely fit, so it rarely contributes.
pub const OCTAVES: usize = 4;
/// Filter sizes per octave; maxima are sought in the two middle ones (OpenCV's
/// `nOctaveLayers = 2`).
pub const LAYERS_PER_OCTAVE: usize = 4;
/// Weight of the Dxy term: Bay's 0.9 corrects the box approximation's energy,
/// squared in the determinant (`0.9^2 = 0.81`).
const DXY_WEIGHT_SQUARED: f32 = 0.81;
/// The first filter (9x9) approximates a Gaussian second derivative of this sigma.
const BASE_SIGMA: f32 = 1.2;
/// Side of the first filter.
const BASE_SIZE: f32 = 9.0;
/// Largest accepted sub-sample offset in any of x, y, scale (OpenCV's rule).
const MAX_OFFSET: f32 = 1.0;

/// A detected interest point, in pixel coordinates of the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterestPoint {
    /// Column.
    pub x: f32,
    /// Row.
    pub y: f32,
    /// Gaussian scale `s` the point was found at (1.2 for a 9x9 filter).
    pub scale: f32,
    /// Hessian determinant at the point.
    pub response: f32,
}

/// Side of the filter of layer `layer` in octave `octave` (Bay: 9, 15, 21, 27; then
/// 15, 27, 39, 51; 27, 51, 75, 99; ...). Always 3 times an odd lobe.
pub fn filter_size(octave: usize, layer: usize) -> usize {
    3 * ((2usize << octave) * (layer + 1) + 1)
}

/// Sampling step in octave `octave`: 1, 2, 4, ... pixels.
fn sample_step(octave: usize) -> usize {
    1 << octave
}

/// The box-filter Hessian entries `(Dxx, Dyy, Dxy)` of side `size` centred on pixel
/// `(x, y)`, each lobe normalised by its area as OpenCV does, so the determinant is in
/// squared grey levels whatever the size.
pub fn hessian_at(ii: &IntegralImage, x: i64, y: i64, size: usize) -> (f32, f32, f32) {
    let lobe = (size / 3) as i64;
    let half = (size as i64 - 1) / 2;
    // Dyy: three stacked lobes (+1, -2, +1), each `lobe` rows by `2 lobe - 1` columns;
    // whole - 3 * middle = top - 2 middle + bottom.
    let w = lobe - 1;
    let m = (lobe - 1) / 2;
    let lobe_area = (lobe * (2 * lobe - 1)) as f64;
    let whole_v = ii.box_sum(x - w, y - half, x + w + 1, y + half + 1);
    let mid_v = ii.box_sum(x - w, y - m, x + w + 1, y + m + 1);
    let dyy = (whole_v - 3.0 * mid_v) / lobe_area;
    let whole_h = ii.box_sum(x - half, y - w, x + half + 1, y + w + 1);
    let mid_h = ii.box_sum(x - m, y - w, x + m + 1, y + w + 1);
    let dxx = (whole_h - 3.0 * mid_h) / lobe_area;
    // Dxy: four `lobe x lobe` squares around a one-pixel cross, +1 on the diagonal.
    let square = |x0: i64, y0: i64| ii.box_sum(x0, y0, x0 + lobe, y0 + lobe);
    let dxy = (square(x - lobe, y - lobe) + square(x + 1, y + 1)
        - square(x + 1, y - lobe)
        - square(x - lobe, y + 1))
        / (lobe * lobe) as f64;
    (dxx as f32, dyy as f32, dxy as f32)
}

/// Determinant of the approximated Hessian (Bay's eq. 4).
pub fn determinant(dxx: f32, dyy: f32, dxy: f32) -> f32 {
    dxx * dyy - DXY_WEIGHT_SQUARED * dxy * dxy
}

/// Determinant responses of one layer on its octave's sample grid; `NaN` where the
/// filter does not fit in the image (no response can be a maximum next to one).
struct Layer {
    cols: usize,
    rows: usize,
    values: Vec<f32>,
}

impl Layer {
    fn compute(ii: &IntegralImage, octave: usize, layer: usize) -> Layer {
        let step = sample_step(octave);
        let size = filter_size(octave, layer);
        let half = (size - 1) / 2;
        let cols = ii.width().div_ceil(step);
        let rows = ii.height().div_ceil(step);
        let mut values = vec![f32::NAN; cols * rows];
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = (c * step, r * step);
                let fits =
                    x >= half && y >= half && x + half < ii.width() && y + half < ii.height();
                if fits {
                    let (dxx, dyy, dxy) = hessian_at(ii, x as i64, y as i64, size);
                    values[r * cols + c] = determinant(dxx, dyy, dxy);
                }
            }
        }
        Layer { cols, rows, values }
    }

    fn at(&self, c: i64, r: i64) -> f32 {
        if c < 0 || r < 0 || c >= self.cols as i64 || r >= self.rows as i64 {
            return f32::NAN;
        }
        self.values[r as usize * self.cols + c as usize]
    }
}

/// All interest points whose determinant exceeds `threshold` (squared grey levels).
pub fn detect(ii: &IntegralImage, threshold: f32) -> Vec<InterestPoint> {
    let mut points = Vec::new();
    for octave in 0..OCTAVES {
        let layers: Vec<Layer> = (0..LAYERS_PER_OCTAVE)
            .map(|l| Layer::compute(ii, octave, l))
            .collect();
        for l in 1..LAYERS_PER_OCTAVE - 1 {
            let stack = [&layers[l - 1], &layers[l], &layers[l + 1]];
            for r in 0..layers[l].rows as i64 {
                for c in 0..layers[l].cols as i64 {
                    if let Some(p) = refine(&stack, c, r, threshold, octave, l) {
                        points.push(p);
                    }
                }
            }
        }
    }
    points
}

/// A maximum at grid cell `(c, r)` of the middle layer, refined by one Newton step on
/// the quadratic through its 3x3x3 neighbourhood (Brown and Lowe 2002).
fn refine(
    stack: &[&Layer; 3],
    c: i64,
    r: i64,
    threshold: f32,
    octave: usize,
    layer: usize,
) -> Option<InterestPoint> {
    let v = |s: usize, dc: i64, dr: i64| stack[s].at(c + dc, r + dr);
    let centre = v(1, 0, 0);
    if centre.is_nan() || centre <= threshold {
        return None;
    }
    for s in 0..3 {
        for dr in -1..=1 {
            for dc in -1..=1 {
                if (s, dr, dc) == (1, 0, 0) {
                    continue;
                }
                // A NaN neighbour is a filter out of the image: no maximum beside it.
                let n = v(s, dc, dr);
                if n.is_nan() || centre <= n {
                    return None;
                }
            }
        }
    }
    // Gradient and Hessian of the response over (x, y, scale) in grid units.
    let g = [
        (v(1, 1, 0) - v(1, -1, 0)) / 2.0,
        (v(1, 0, 1) - v(1, 0, -1)) / 2.0,
        (v(2, 0, 0) - v(0, 0, 0)) / 2.0,
    ];
    let hxx = v(1, 1, 0) + v(1, -1, 0) - 2.0 * centre;
    let hyy = v(1, 0, 1) + v(1, 0, -1) - 2.0 * centre;
    let hss = v(2, 0, 0) + v(0, 0, 0) - 2.0 * centre;
    let hxy = (v(1, 1, 1) - v(1, -1, 1) - v(1, 1, -1) + v(1, -1, -1)) / 4.0;
    let hxs = (v(2, 1, 0) - v(2, -1, 0) - v(0, 1, 0) + v(0, -1, 0)) / 4.0;
    let hys = (v(2, 0, 1) - v(2, 0, -1) - v(0, 0, 1) + v(0, 0, -1)) / 4.0;
    let h = [[hxx, hxy, hxs], [hxy, hyy, hys], [hxs, hys, hss]];
    let offset = solve3(&h, &[-g[0], -g[1], -g[2]])?;
    if offset.iter().any(|o| o.abs() > MAX_OFFSET) {
        return None;
    }
    let step = sample_step(octave) as f32;
    let size_step = (filter_size(octave, 1) - filter_size(octave, 0)) as f32;
    let size = filter_size(octave, layer) as f32 + offset[2] * size_step;
    Some(InterestPoint {
        x: (c as f32 + offset[0]) * step,
        y: (r as f32 + offset[1]) * step,
        scale: BASE_SIGMA * size / BASE_SIZE,
        response: centre,
    })
}

/// Solves `a x = b` by Cramer's rule; `None` when `a` is singular.
fn solve3(a: &[[f32; 3]; 3], b: &[f32; 3]) -> Option<[f32; 3]> {
    let det3 = |m: &[[f32; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(a);
    if d.abs() < f32::EPSILON || !d.is_finite() {
        return None;
    }
    let mut x = [0.0; 3];
    for (col, xi) in x.iter_mut().enumerate() {
        let mut m = *a;
        for row in 0..3 {
            m[row][col] = b[row];
        }
        *xi = det3(&m) / d;
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 96;

    #[test]
    fn filter_sizes_follow_bay() {
        let first: Vec<usize> = (0..4).map(|l| filter_size(0, l)).collect();
        assert_eq!(first, [9, 15, 21, 27]);
        let second: Vec<usize> = (0..4).map(|l| filter_size(1, l)).collect();
        assert_eq!(second, [15, 27, 39, 51]);
        assert_eq!(filter_size(2, 0), 27);
    }

    #[test]
    fn single_bright_pixel_by_hand() {
        // One pixel of 255 at (48, 48), 9x9 filter, lobes 3 rows x 5 columns (area 15):
        // the pixel lies in the middle lobe of Dyy and of Dxx, so both are
        // (255 - 3 * 255) / 15 = -34, and in no lobe of Dxy (the centre cross), so 0.
        let mut pixels = vec![0u8; N * N];
        pixels[48 * N + 48] = 255;
        let ii = IntegralImage::new(&pixels, N, N);
        let (dxx, dyy, dxy) = hessian_at(&ii, 48, 48, 9);
        assert_eq!((dxx, dyy, dxy), (-34.0, -34.0, 0.0));
        assert_eq!(determinant(dxx, dyy, dxy), 1156.0); // 34^2
                                                        // One pixel up-left of the centre, the pixel sits in Dxy's +1 bottom-right lobe
                                                        // (area 9): 255 / 9.
        let (_, _, dxy) = hessian_at(&ii, 47, 47, 9);
        assert!((dxy - 255.0 / 9.0).abs() < 1e-4);
    }

    #[test]
    fn flat_image_has_no_interest_points() {
        let ii = IntegralImage::new(&vec![128u8; N * N], N, N);
        assert!(detect(&ii, 1.0).is_empty());
    }

    #[test]
    fn gaussian_blob_is_found_at_its_centre_and_scale() {
        // A bright Gaussian blob of sigma 2.8 at (48, 48): the scale-normalised Hessian
        // determinant peaks at the blob's centre and at sigma = 2.8 (Lindeberg), which
        // is the 21x21 filter (1.2 * 21 / 9 = 2.8), a middle layer of octave 0.
        let sigma = 2.8f32;
        let pixels: Vec<u8> = (0..N * N)
            .map(|i| {
                let (x, y) = ((i % N) as f32 - 48.0, (i / N) as f32 - 48.0);
                (200.0 * (-(x * x + y * y) / (2.0 * sigma * sigma)).exp()).round() as u8
            })
            .collect();
        let ii = IntegralImage::new(&pixels, N, N);
        let points = detect(&ii, 100.0);
        let best = points
            .iter()
            .max_by(|a, b| a.response.total_cmp(&b.response))
            .expect("a blob gives a point");
        assert!(
            (best.x - 48.0).abs() < 1.0 && (best.y - 48.0).abs() < 1.0,
            "{best:?}"
        );
        assert!((best.scale - sigma).abs() < 0.8, "{best:?}");
    }

    #[test]
    fn solve3_by_hand() {
        // diag(2, 4, 8) x = (2, 4, 8) -> x = (1, 1, 1).
        let a = [[2.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 8.0]];
        assert_eq!(solve3(&a, &[2.0, 4.0, 8.0]), Some([1.0, 1.0, 1.0]));
        assert_eq!(solve3(&[[0.0; 3]; 3], &[1.0, 1.0, 1.0]), None);
    }
}
