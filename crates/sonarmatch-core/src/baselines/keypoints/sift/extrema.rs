//! Scale-space extrema of the difference of Gaussians and their refinement to sub-pixel
//! and sub-layer position (`cv::SIFT`'s `findScaleSpaceExtrema` and
//! `adjustLocalExtrema`, Lowe 2004 section 4).
//!
//! The refinement solves a near-singular 3x3 system (entries about 1e-3, determinant
//! about 1e-9): one rounding more or less upstream moves the offset, so the expressions
//! below keep OpenCV's order of operations and its fused multiply-adds.

use super::{Config, IMG_BORDER, LAYERS};

/// Refinement steps before a candidate is given up (`SIFT_MAX_INTERP_STEPS`).
const MAX_STEPS: usize = 5;
/// Grey values are 0..255 in the pyramid; the refinement works in 0..1.
const IMG_SCALE: f32 = 1.0 / 255.0;

/// A refined extremum, in the coordinates of its octave's pyramid base (the 2x image for
/// octave 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Extremum {
    pub x: f32,
    pub y: f32,
    pub size: f32,
    pub response: f32,
    /// `octave | layer << 8 | round((sub-layer + 0.5) * 255) << 16`, as OpenCV packs it.
    pub packed: i32,
    pub layer: usize,
    /// The pixel the refinement converged to, in the octave's layer.
    pub col: i32,
    pub row: i32,
}

/// `a * b - c * d`, the second product rounded, then fused.
#[inline(always)]
fn mul_sub(a: f32, b: f32, c: f32, d: f32) -> f32 {
    a.mul_add(b, -(c * d))
}

/// `p0 * p1 - q0 * q1 + r0 * r1`, as two fused steps from the left.
#[inline(always)]
fn dot3(p0: f32, p1: f32, q0: f32, q1: f32, r0: f32, r1: f32) -> f32 {
    r0.mul_add(r1, p0.mul_add(p1, -(q0 * q1)))
}

/// The least |DoG| in grey levels a candidate extremum needs (before the refined contrast
/// test), floored to an integer as OpenCV does: `floor(0.5 * contrast / layers * 255)`.
pub(super) fn extremum_threshold(contrast: f64) -> f32 {
    (0.5 * contrast / LAYERS as f64 * 255.0).floor() as f32
}

/// Scratch of the extremum search: per difference-of-Gaussian plane, the maximum and
/// minimum over the 3 x 3 neighbourhood of each pixel of the current row.
#[derive(Default)]
pub(super) struct ExtremaScratch {
    column_max: Vec<f32>,
    column_min: Vec<f32>,
    max: Vec<f32>,
    min: Vec<f32>,
    /// Whether each pixel of the row passes the extremum test.
    flags: Vec<bool>,
}

/// Appends the refined extrema of one octave's DoG layers 1 to 3 to `out`, row by row.
/// `dog` holds the octave's five planes of `w * h`, of finite values (8-bit grey levels
/// blurred: `f32::max` would skip a NaN where OpenCV's comparisons reject it).
///
/// The order differs from OpenCV's (layer by layer), which changes nothing: the
/// keypoints are sorted in the end by every field a descriptor depends on.
pub(super) fn find(
    dog: &[f32],
    w: usize,
    h: usize,
    octave: usize,
    config: &Config,
    scratch: &mut ExtremaScratch,
    out: &mut Vec<Extremum>,
) {
    if w <= 2 * IMG_BORDER || h <= 2 * IMG_BORDER {
        return;
    }
    let plane = w * h;
    let threshold = extremum_threshold(config.contrast);
    let planes = LAYERS + 2;
    let (c0, c1) = (IMG_BORDER, w - IMG_BORDER);
    let n = c1 - c0;
    let s = scratch;
    s.column_max.resize(planes * (n + 2), 0.0);
    s.column_min.resize(planes * (n + 2), 0.0);
    s.max.resize(planes * n, 0.0);
    s.min.resize(planes * n, 0.0);
    s.flags.resize(n, false);
    for r in IMG_BORDER..h - IMG_BORDER {
        // A pixel is an extremum when it is at least (at most) each of its 26 neighbours,
        // that is, at least the maximum of the 3 x 3 neighbourhoods around it in its plane
        // and the planes below and above (its own value in it changes nothing). Each
        // plane's neighbourhood maxima of this row are taken once, columns then rows, and
        // serve the three layers that look at that plane.
        for p in 0..planes {
            let base = p * plane + (r - 1) * w + c0 - 1;
            let (above, mid, below) = (
                &dog[base..base + n + 2],
                &dog[base + w..base + w + n + 2],
                &dog[base + 2 * w..base + 2 * w + n + 2],
            );
            let cmax = &mut s.column_max[p * (n + 2)..(p + 1) * (n + 2)];
            let cmin = &mut s.column_min[p * (n + 2)..(p + 1) * (n + 2)];
            for x in 0..n + 2 {
                cmax[x] = above[x].max(mid[x]).max(below[x]);
                cmin[x] = above[x].min(mid[x]).min(below[x]);
            }
            let (mx, mn) = (
                &mut s.max[p * n..(p + 1) * n],
                &mut s.min[p * n..(p + 1) * n],
            );
            for x in 0..n {
                mx[x] = cmax[x].max(cmax[x + 1]).max(cmax[x + 2]);
                mn[x] = cmin[x].min(cmin[x + 1]).min(cmin[x + 2]);
            }
        }
        for layer in 1..=LAYERS {
            let centre = &dog[layer * plane + r * w + c0..layer * plane + r * w + c1];
            let (m0, m1, m2) = (
                &s.max[(layer - 1) * n..layer * n],
                &s.max[layer * n..(layer + 1) * n],
                &s.max[(layer + 1) * n..(layer + 2) * n],
            );
            let (n0, n1, n2) = (
                &s.min[(layer - 1) * n..layer * n],
                &s.min[layer * n..(layer + 1) * n],
                &s.min[(layer + 1) * n..(layer + 2) * n],
            );
            // The test for every pixel of the row first (a loop that vectorises), then the
            // refinement of the few that pass.
            let flags = &mut s.flags[..n];
            for x in 0..n {
                let v = centre[x];
                flags[x] = v.abs() > threshold
                    && ((v > 0.0 && v >= m0[x].max(m1[x]).max(m2[x]))
                        || (v < 0.0 && v <= n0[x].min(n1[x]).min(n2[x])));
            }
            for (x, _) in flags.iter().enumerate().filter(|(_, &f)| f) {
                out.extend(refine(dog, w, h, layer, r, c0 + x, octave, config));
            }
        }
    }
}

/// Fits a quadratic to the DoG around (row, col, layer) and moves to its peak until the
/// offset is under half a pixel in all three; then rejects low contrast and edges.
#[allow(clippy::too_many_arguments)]
fn refine(
    dog: &[f32],
    w: usize,
    h: usize,
    layer0: usize,
    row0: usize,
    col0: usize,
    octave: usize,
    config: &Config,
) -> Option<Extremum> {
    const DERIV: f32 = IMG_SCALE * 0.5;
    const SECOND: f32 = IMG_SCALE;
    const CROSS: f32 = IMG_SCALE * 0.25;
    let plane = w * h;
    let at = |l: i32, r: i32, c: i32| dog[l as usize * plane + r as usize * w + c as usize];
    let (mut r, mut c, mut l) = (row0 as i32, col0 as i32, layer0 as i32);
    let (mut xl, mut xr, mut xc) = (0.0f32, 0.0f32, 0.0f32);
    let mut step = 0;
    // The gradient at the current point: (d/dx, d/dy, d/dlayer).
    let gradient = |l: i32, r: i32, c: i32| {
        (
            (at(l, r, c + 1) - at(l, r, c - 1)) * DERIV,
            (at(l, r + 1, c) - at(l, r - 1, c)) * DERIV,
            (at(l + 1, r, c) - at(l - 1, r, c)) * DERIV,
        )
    };
    // The spatial second derivatives (xx, yy, xy).
    let spatial_hessian = |l: i32, r: i32, c: i32| {
        let v2 = at(l, r, c) * 2.0;
        (
            (at(l, r, c + 1) + at(l, r, c - 1) - v2) * SECOND,
            (at(l, r + 1, c) + at(l, r - 1, c) - v2) * SECOND,
            (at(l, r + 1, c + 1) - at(l, r + 1, c - 1) - at(l, r - 1, c + 1) + at(l, r - 1, c - 1))
                * CROSS,
        )
    };
    while step < MAX_STEPS {
        let (dx, dy, ds) = gradient(l, r, c);
        let (dxx, dyy, dxy) = spatial_hessian(l, r, c);
        let v2 = at(l, r, c) * 2.0;
        let dss = (at(l + 1, r, c) + at(l - 1, r, c) - v2) * SECOND;
        let dxs = (at(l + 1, r, c + 1) - at(l + 1, r, c - 1) - at(l - 1, r, c + 1)
            + at(l - 1, r, c - 1))
            * CROSS;
        let dys = (at(l + 1, r + 1, c) - at(l + 1, r - 1, c) - at(l - 1, r + 1, c)
            + at(l - 1, r - 1, c))
            * CROSS;
        // Cramer's rule on [[dxx dxy dxs] [dxy dyy dys] [dxs dys dss]] x = -gradient.
        let det = dot3(
            dxx,
            mul_sub(dyy, dss, dys, dys),
            dxy,
            mul_sub(dxy, dss, dys, dxs),
            dxs,
            mul_sub(dxy, dys, dxs, dyy),
        );
        if det == 0.0 {
            return None;
        }
        let inv = 1.0f32 / det;
        let x0 = inv
            * dot3(
                dx,
                mul_sub(dyy, dss, dys, dys),
                dxy,
                mul_sub(dy, dss, dys, ds),
                dxs,
                mul_sub(dy, dys, dyy, ds),
            );
        let x1 = inv
            * dot3(
                dxx,
                mul_sub(dy, dss, dys, ds),
                dx,
                mul_sub(dxy, dss, dys, dxs),
                dxs,
                mul_sub(dxy, ds, dy, dxs),
            );
        let x2 = inv
            * dot3(
                dxx,
                -mul_sub(dy, dys, dyy, ds),
                dxy,
                mul_sub(dxy, ds, dy, dxs),
                dx,
                mul_sub(dxy, dys, dyy, dxs),
            );
        (xl, xr, xc) = (-x2, -x1, -x0);
        if xl.abs() < 0.5 && xr.abs() < 0.5 && xc.abs() < 0.5 {
            break;
        }
        // INT_MAX / 3: beyond it the rounding below would overflow (OpenCV's guard).
        const FAR: f32 = 715_827_882.0;
        if xl.abs() > FAR || xr.abs() > FAR || xc.abs() > FAR {
            return None;
        }
        c += xc.round_ties_even() as i32;
        r += xr.round_ties_even() as i32;
        l += xl.round_ties_even() as i32;
        let border = IMG_BORDER as i32;
        if l < 1
            || l > LAYERS as i32
            || c < border
            || c >= w as i32 - border
            || r < border
            || r >= h as i32 - border
        {
            return None;
        }
        step += 1;
    }
    if step >= MAX_STEPS {
        return None;
    }
    let (dx, dy, ds) = gradient(l, r, c);
    let t = ds.mul_add(xl, dy.mul_add(xr, dx * xc));
    let contrast = at(l, r, c).mul_add(IMG_SCALE, t * 0.5);
    if contrast.abs() * (LAYERS as f32) < config.contrast as f32 {
        return None;
    }
    // Edges: the ratio of the principal curvatures, through trace^2 / determinant.
    let (dxx, dyy, dxy) = spatial_hessian(l, r, c);
    let trace = dxx + dyy;
    let det = mul_sub(dxx, dyy, dxy, dxy);
    let edge = config.edge as f32;
    if det <= 0.0 || trace * trace * edge >= (edge + 1.0) * (edge + 1.0) * det {
        return None;
    }
    let scale = (1u32 << octave) as f32;
    let size = config.sigma as f32 * ((l as f32 + xl) / LAYERS as f32).exp2() * scale * 2.0;
    Some(Extremum {
        x: (c as f32 + xc) * scale,
        y: (r as f32 + xr) * scale,
        size,
        response: contrast.abs(),
        packed: octave as i32 + (l << 8) + ((((xl + 0.5) * 255.0).round_ties_even() as i32) << 16),
        layer: l as usize,
        col: c,
        row: r,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_extremum_threshold_is_floored_grey_levels() {
        // 0.5 * 0.04 / 3 * 255 = 1.7 -> 1; 0.5 * 0.0035 / 3 * 255 = 0.149 -> 0.
        assert_eq!(extremum_threshold(0.04), 1.0);
        assert_eq!(extremum_threshold(0.0035), 0.0);
        assert_eq!(extremum_threshold(0.2), 8.0);
    }

    #[test]
    fn a_gaussian_blob_in_the_middle_layer_is_found_at_its_centre() {
        // Five 21 x 21 planes; a peak of the DoG at layer 2, row 10, col 11, sharper in
        // space than in scale.
        let (w, h) = (21usize, 21usize);
        let mut dog = vec![0.0f32; 5 * w * h];
        for l in 0..5 {
            for r in 0..h {
                for c in 0..w {
                    let d2 = (r as f32 - 10.0).powi(2) + (c as f32 - 11.0).powi(2);
                    let s = (l as f32 - 2.0).powi(2);
                    dog[l * w * h + r * w + c] = 40.0 * (-d2 / 8.0 - s / 2.0).exp();
                }
            }
        }
        let config = Config::with_contrast(0.04);
        let mut out = Vec::new();
        let mut scratch = ExtremaScratch::default();
        find(&dog, w, h, 0, &config, &mut scratch, &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        let e = out[0];
        assert_eq!((e.layer, e.row, e.col), (2, 10, 11));
        assert!((e.x - 11.0).abs() < 1e-3 && (e.y - 10.0).abs() < 1e-3);
        // sigma 1.6 at layer 2 of 3: 1.6 * 2^(2/3) * 2 = 5.08 pixels across.
        assert!((e.size - 5.080).abs() < 1e-2, "size {}", e.size);
        assert_eq!(e.packed & 255, 0);
        assert_eq!((e.packed >> 8) & 255, 2);
    }
}
