//! The 128-value descriptor (`calcSIFTDescriptor`, Lowe 2004 section 6): gradients in a
//! window rotated to the keypoint's orientation, binned by trilinear interpolation into
//! a 4 x 4 grid of 8-bin angle histograms, normalised, clipped at 0.2, renormalised and
//! scaled to bytes.
//!
//! The samples are gathered first and their exponentials, magnitudes and angles computed
//! in one pass each (these loops vectorise); the histogram is then summed in OpenCV's
//! sample order, on which its float sums depend.

use super::samples::Samples;

/// Cells per side of the grid (`SIFT_DESCR_WIDTH`).
const WIDTH: usize = 4;
/// Angle bins per cell (`SIFT_DESCR_HIST_BINS`).
const BINS: usize = 8;
/// Values in a descriptor.
pub(super) const LEN: usize = WIDTH * WIDTH * BINS;
/// A cell's side in units of the keypoint's scale (`SIFT_DESCR_SCL_FCTR`).
const CELL: f32 = 3.0;
/// Largest share of the norm one value may keep (`SIFT_DESCR_MAG_THR`).
const CLIP: f32 = 0.2;
/// The normalised descriptor is scaled by this before rounding to bytes.
const BYTE_SCALE: f32 = 512.0;
/// The histogram with a border cell on each side and two wrap-around angle bins.
const PADDED: usize = (WIDTH + 2) * (WIDTH + 2) * (BINS + 2);

/// Scratch: the window's accepted samples, one value of each per sample.
#[derive(Default)]
pub(super) struct DescriptorScratch {
    /// Per window row: (row offset, first and last column offset, first sample).
    runs: Vec<(i32, i32, i32, usize)>,
    row_bin: Vec<f32>,
    col_bin: Vec<f32>,
    samples: Samples,
    /// Index of the sample's lowest bin in the padded histogram.
    first_bin: Vec<u32>,
    /// Its shares of the eight bins around, ordered (row, column, angle) 000 to 111.
    shares: [Vec<f32>; 8],
}

/// `floor` to an integer, as `cvFloor` does it.
#[inline(always)]
fn floor_i32(v: f32) -> i32 {
    let i = v as i32;
    i - i32::from(v < i as f32)
}

/// Narrows the column offsets `[lo, hi]` of one window row to those whose bin coordinate
/// `j * coef + off` can lie in (-1, limit): a conservative cut, the exact test follows.
fn clip_columns(coef: f32, off: f32, limit: f32, lo: &mut f32, hi: &mut f32) {
    if coef > 0.0 {
        *lo = lo.max((-1.0 - off) / coef);
        *hi = hi.min((limit - off) / coef);
    } else if coef < 0.0 {
        *lo = lo.max((limit - off) / coef);
        *hi = hi.min((-1.0 - off) / coef);
    } else if !(off > -1.0 && off < limit) {
        *lo = 1.0;
        *hi = 0.0;
    }
}

/// The sum of squares as OpenCV's vectorised norm takes it: four running lanes, then
/// `(l0 + l1) + (l2 + l3)`.
fn norm_squared(v: &[f32; LEN]) -> f32 {
    let mut lanes = [0.0f32; 4];
    for chunk in v.chunks_exact(4) {
        for (l, &x) in lanes.iter_mut().zip(chunk) {
            *l = x.mul_add(x, *l);
        }
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

/// Describes the keypoint at (`x`, `y`) of scale `scale` (all in the octave's pixels)
/// and orientation `angle` (degrees, clockwise: OpenCV's `360 - angle`) in `img`
/// (`w x h`, its Gaussian layer); writes the 128 values to `out`.
#[allow(clippy::too_many_arguments)]
pub(super) fn describe(
    img: &[f32],
    w: usize,
    h: usize,
    x: f32,
    y: f32,
    scale: f32,
    angle: f32,
    scratch: &mut DescriptorScratch,
    out: &mut [f32],
) {
    const D: f32 = WIDTH as f32;
    let px = x.round_ties_even() as i32;
    let py = y.round_ties_even() as i32;
    let radians = angle * (std::f32::consts::PI / 180.0);
    let exp_scale = -1.0 / (D * D * 0.5);
    let cell = CELL * scale;
    let diagonal = ((w as f32) * (w as f32) + (h as f32) * (h as f32)).sqrt() as i32;
    let radius = ((cell * std::f32::consts::SQRT_2 * (D + 1.0) * 0.5).round_ties_even() as i32)
        .min(diagonal);
    let cos_t = radians.cos() / cell;
    let sin_t = radians.sin() / cell;

    let s = scratch;
    let (w_i, h_i) = (w as i32, h as i32);
    let inside = |i: i32, j: i32| {
        let (_, _, rbin, cbin) = rotated(i, j, cos_t, sin_t);
        rbin > -1.0 && rbin < D && cbin > -1.0 && cbin < D
    };
    s.runs.clear();
    let mut n = 0usize;
    for i in (-radius).max(1 - py)..=radius.min(h_i - 2 - py) {
        let (mut lo, mut hi) = (-(radius as f32), radius as f32);
        let centre = D / 2.0 - 0.5;
        clip_columns(sin_t, i as f32 * cos_t + centre, D, &mut lo, &mut hi);
        clip_columns(cos_t, -(i as f32) * sin_t + centre, D, &mut lo, &mut hi);
        if lo > hi {
            continue;
        }
        let mut j0 = (lo.floor() as i32 - 1).max(-radius).max(1 - px);
        let mut j1 = (hi.ceil() as i32 + 1).min(radius).min(w_i - 2 - px);
        // Each bin coordinate is monotonic in j (a product by a constant plus constants,
        // rounded monotonically), so the kept samples of a row are one run: trim its
        // ends with the exact test, and everything between passes it.
        while j0 <= j1 && !inside(i, j0) {
            j0 += 1;
        }
        while j1 >= j0 && !inside(i, j1) {
            j1 -= 1;
        }
        if j0 <= j1 {
            s.runs.push((i, j0, j1, n));
            n += (j1 - j0 + 1) as usize;
        }
    }
    s.row_bin.resize(n, 0.0);
    s.col_bin.resize(n, 0.0);
    s.samples.resize(n);
    for &(i, j0, j1, start) in &s.runs {
        let len = (j1 - j0 + 1) as usize;
        s.samples
            .gradients(img, w, (py + i) as usize, (px + j0) as usize, start, len);
        let range = start..start + len;
        bin_coordinates(
            i,
            j0,
            cos_t,
            sin_t,
            exp_scale,
            &mut s.row_bin[range.clone()],
            &mut s.col_bin[range.clone()],
            &mut s.samples.weight[range],
        );
    }
    s.samples.finish();
    // Each sample's share of its 2 x 2 x 2 nearest bins (row, column, angle), for all
    // samples in one pass (it vectorises), then added to the histogram in sample order.
    s.first_bin.resize(n, 0);
    for part in s.shares.iter_mut() {
        part.resize(n, 0.0);
    }
    bin_shares(
        &s.row_bin,
        &s.col_bin,
        &s.samples.ang,
        &s.samples.mag,
        &s.samples.weight,
        angle,
        &mut s.first_bin,
        &mut s.shares,
    );

    const ROW: usize = (WIDTH + 2) * (BINS + 2);
    const COL: usize = BINS + 2;
    let [s000, s001, s010, s011, s100, s101, s110, s111] = &s.shares;
    // The histogram has a border cell on each side, so the samples of the outer cells
    // (bin coordinate in (-1, 0) or [3, 4)) add their share to a border cell without a
    // test, as OpenCV does; the border is dropped below.
    let mut hist = [0.0f32; PADDED];
    for k in 0..n {
        let idx = s.first_bin[k] as usize;
        let cells = &mut hist[idx..idx + ROW + COL + 2];
        cells[0] += s000[k];
        cells[1] += s001[k];
        cells[COL] += s010[k];
        cells[COL + 1] += s011[k];
        cells[ROW] += s100[k];
        cells[ROW + 1] += s101[k];
        cells[ROW + COL] += s110[k];
        cells[ROW + COL + 1] += s111[k];
    }

    // Fold the wrap-around bin into bin 0 and drop the border cells.
    let mut raw = [0.0f32; LEN];
    for i in 0..WIDTH {
        for j in 0..WIDTH {
            let idx = (i + 1) * ROW + (j + 1) * COL;
            hist[idx] += hist[idx + BINS];
            raw[(i * WIDTH + j) * BINS..][..BINS].copy_from_slice(&hist[idx..idx + BINS]);
        }
    }
    let clip = norm_squared(&raw).sqrt() * CLIP;
    let mut sum = 0.0f32;
    for v in raw.iter_mut() {
        *v = v.min(clip);
        sum += *v * *v;
    }
    let to_bytes = BYTE_SCALE / sum.sqrt().max(f32::EPSILON);
    for (o, v) in out.iter_mut().zip(raw) {
        *o = (v * to_bytes).round_ties_even().clamp(0.0, 255.0);
    }
}

/// The sample's rotated offsets (column, row) and its bin coordinates (row, column): a
/// sample is kept when both bin coordinates are in (-1, 4). The coordinate is
/// `(offset + 2) - 0.5`, two roundings, as OpenCV writes it (`+ d/2 - 0.5`): adding 1.5
/// at once would change last bits.
#[inline(always)]
fn rotated(i: i32, j: i32, cos_t: f32, sin_t: f32) -> (f32, f32, f32, f32) {
    const D: f32 = WIDTH as f32;
    let c_rot = j as f32 * cos_t - i as f32 * sin_t;
    let r_rot = j as f32 * sin_t + i as f32 * cos_t;
    (c_rot, r_rot, r_rot + D / 2.0 - 0.5, c_rot + D / 2.0 - 0.5)
}

/// Bin coordinates and the exponent of the Gaussian weight of the samples of window row
/// `i` from column offset `j0` on.
#[allow(clippy::too_many_arguments)]
fn bin_coordinates(
    i: i32,
    j0: i32,
    cos_t: f32,
    sin_t: f32,
    exp_scale: f32,
    row_bin: &mut [f32],
    col_bin: &mut [f32],
    weight: &mut [f32],
) {
    debug_assert!(row_bin.len() == col_bin.len() && weight.len() == row_bin.len());
    let n = row_bin.len().min(col_bin.len()).min(weight.len());
    for t in 0..n {
        let (c_rot, r_rot, rbin, cbin) = rotated(i, j0 + t as i32, cos_t, sin_t);
        row_bin[t] = rbin;
        col_bin[t] = cbin;
        weight[t] = (c_rot * c_rot + r_rot * r_rot) * exp_scale;
    }
}

/// Each sample's lowest bin in the padded histogram and its trilinear shares of the eight
/// bins from there, of its magnitude times its Gaussian weight.
#[allow(clippy::too_many_arguments)]
fn bin_shares(
    row_bin: &[f32],
    col_bin: &[f32],
    ang: &[f32],
    mag: &[f32],
    weight: &[f32],
    angle: f32,
    first_bin: &mut [u32],
    shares: &mut [Vec<f32>; 8],
) {
    const ROW: i32 = ((WIDTH + 2) * (BINS + 2)) as i32;
    const COL: i32 = (BINS + 2) as i32;
    let bins_per_degree = BINS as f32 / 360.0;
    let n = first_bin.len();
    let (row_bin, col_bin, ang, mag, weight) = (
        &row_bin[..n],
        &col_bin[..n],
        &ang[..n],
        &mag[..n],
        &weight[..n],
    );
    let [s000, s001, s010, s011, s100, s101, s110, s111] = shares;
    let (s000, s001, s010, s011) = (
        &mut s000[..n],
        &mut s001[..n],
        &mut s010[..n],
        &mut s011[..n],
    );
    let (s100, s101, s110, s111) = (
        &mut s100[..n],
        &mut s101[..n],
        &mut s110[..n],
        &mut s111[..n],
    );
    for k in 0..n {
        let (mut rb, mut cb) = (row_bin[k], col_bin[k]);
        let mut ob = (ang[k] - angle) * bins_per_degree;
        let (r0, c0) = (floor_i32(rb), floor_i32(cb));
        let mut o0 = floor_i32(ob);
        rb -= r0 as f32;
        cb -= c0 as f32;
        ob -= o0 as f32;
        o0 = if o0 < 0 { o0 + BINS as i32 } else { o0 };
        o0 = if o0 >= BINS as i32 {
            o0 - BINS as i32
        } else {
            o0
        };
        let m = mag[k] * weight[k];
        let r1 = m * rb;
        let r0v = m - r1;
        let rc11 = r1 * cb;
        let rc10 = r1 - rc11;
        let rc01 = r0v * cb;
        let rc00 = r0v - rc01;
        s001[k] = rc00 * ob;
        s000[k] = rc00 - s001[k];
        s011[k] = rc01 * ob;
        s010[k] = rc01 - s011[k];
        s101[k] = rc10 * ob;
        s100[k] = rc10 - s101[k];
        s111[k] = rc11 * ob;
        s110[k] = rc11 - s111[k];
        // r0 and c0 are in [-1, 3], o0 in [0, 7]: the index and the 71 cells after it
        // are in the padded histogram (at most 287 + 71 < 360).
        debug_assert!((-1..=3).contains(&r0) && (-1..=3).contains(&c0) && (0..8).contains(&o0));
        first_bin[k] = ((r0 + 1) * ROW + (c0 + 1) * COL + o0) as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_rounds_towards_minus_infinity() {
        assert_eq!(floor_i32(1.5), 1);
        assert_eq!(floor_i32(-0.5), -1);
        assert_eq!(floor_i32(-2.0), -2);
        assert_eq!(floor_i32(0.0), 0);
    }

    #[test]
    fn a_ramp_puts_its_weight_in_angle_bin_zero() {
        // Grey value 2 x: every gradient points along +x; unrotated, every cell's mass is
        // in its angle bin 0, and the central cells (nearer, so heavier by the Gaussian)
        // are the clipped ones at the top.
        let (w, h) = (64usize, 64usize);
        let img: Vec<f32> = (0..w * h).map(|i| 2.0 * (i % w) as f32).collect();
        let mut out = [0.0f32; LEN];
        describe(
            &img,
            w,
            h,
            32.0,
            32.0,
            3.0,
            0.0,
            &mut DescriptorScratch::default(),
            &mut out,
        );
        for cell in 0..WIDTH * WIDTH {
            let v = &out[cell * BINS..(cell + 1) * BINS];
            assert!(v[0] > 0.0, "cell {cell}: {v:?}");
            assert!(v[1..].iter().all(|&b| b == 0.0), "cell {cell}: {v:?}");
        }
        assert!(out
            .iter()
            .all(|&v| (0.0..=255.0).contains(&v) && v == v.round()));
        // Symmetric window: cells mirrored through the centre weigh the same (to the
        // rounding of sums taken in another order).
        assert!((out[0] - out[15 * BINS]).abs() <= 1.0);
        assert!((out[5 * BINS] - out[10 * BINS]).abs() <= 1.0);
        assert!(out[5 * BINS] > out[0]);
    }
}
