//! The Gaussian scale space and its differences, as OpenCV's SIFT builds them: a 2x
//! bilinear upsample, a base blur, then per octave five incremental blurs and five
//! difference-of-Gaussian layers, the next octave starting from every second pixel of
//! layer 3.
//!
//! The arithmetic of each output value is OpenCV's (and kornia's, this module's
//! reference in the tests): the row pass seeds with the first tap and adds the others
//! in order with fused multiply-adds; the column pass adds the two taps at equal
//! distance before multiplying. What differs is only the loop order: taps outside,
//! pixels inside, so that each tap is one vectorised sweep over a row.

/// `cv::BORDER_REFLECT_101`: index `i` of a line of `n` reflected about its end pixels
/// (`-1 -> 1`, `n -> n - 2`), as often as needed.
fn reflect_101(mut i: i64, n: usize) -> usize {
    let n = n as i64;
    if n == 1 {
        return 0;
    }
    while i < 0 || i >= n {
        i = if i < 0 { -i } else { 2 * n - i - 2 };
    }
    i as usize
}

/// Taps of `cv::getGaussianKernel` for SIFT's sizes: `round(8 sigma + 1)`, made odd.
pub(super) fn kernel_size(sigma: f64) -> usize {
    ((sigma * 8.0 + 1.0).round_ties_even() as usize) | 1
}

/// `cv::getGaussianKernel(n, sigma, CV_32F)` for odd `n`: computed in f64, normalised
/// by the sum of both halves and the centre, then narrowed.
pub(super) fn gaussian_kernel(n: usize, sigma: f64) -> Vec<f32> {
    let half = n / 2;
    // (2x)^2 * (-1/8 sigma^2) = -x^2 / 2 sigma^2, with 2x an integer from 1 - n.
    let scale = -0.125 / (sigma * sigma);
    let side: Vec<f64> = (0..half)
        .map(|i| {
            let twice_x = 2 * i as i64 + 1 - n as i64;
            ((twice_x * twice_x) as f64 * scale).exp()
        })
        .collect();
    let norm = 1.0 / (side.iter().sum::<f64>() * 2.0 + 1.0);
    let mut kernel = vec![0.0f32; n];
    for (i, &t) in side.iter().enumerate() {
        kernel[i] = (t * norm) as f32;
        kernel[n - 1 - i] = kernel[i];
    }
    kernel[half] = norm as f32;
    kernel
}

/// Doubles `src` (`w x h`) into `dst` (`2w x 2h`) bilinearly, pixel centres aligned (the
/// resize of `cv::SIFT`'s first octave); `rows` is scratch of `2w * h`.
pub(super) fn upsample_2x(src: &[f32], w: usize, h: usize, dst: &mut [f32], rows: &mut [f32]) {
    // Output d reads source s(d) and s(d) + 1 with weights (1 - f, f); clamped at the
    // ends, where the weight of the second is 0.
    let tap = |d: usize, n: usize| -> (usize, usize, f32) {
        let odd = d & 1;
        let s = (d >> 1) as i64 - (1 - odd as i64);
        let f = if odd == 1 { 0.25f32 } else { 0.75 };
        if s < 0 {
            (0, 0, 0.0)
        } else if s >= n as i64 - 1 {
            (n - 1, n - 1, 0.0)
        } else {
            (s as usize, s as usize + 1, f)
        }
    };
    let dw = 2 * w;
    for y in 0..h {
        let s = &src[y * w..(y + 1) * w];
        for (x, out) in rows[y * dw..(y + 1) * dw].iter_mut().enumerate() {
            let (s0, s1, f) = tap(x, w);
            *out = s[s0] * (1.0 - f) + s[s1] * f;
        }
    }
    for y in 0..2 * h {
        let (r0, r1, f) = tap(y, h);
        let (a, b) = (&rows[r0 * dw..(r0 + 1) * dw], &rows[r1 * dw..(r1 + 1) * dw]);
        let out = &mut dst[y * dw..(y + 1) * dw];
        for x in 0..dw {
            out[x] = a[x] * (1.0 - f) + b[x] * f;
        }
    }
}

/// Scratch of the separable blur: one row with its reflected borders, and the rows a
/// column pass reads for one output row.
#[derive(Default)]
pub(super) struct BlurScratch {
    extended: Vec<f32>,
    pairs: Vec<(usize, usize)>,
}

/// Outputs computed together: four AVX2 registers of eight, whose independent chains of
/// multiply-adds hide each other's latency, held in registers over all the taps.
const BLOCK: usize = 32;
/// The next narrower block, for rows that are not a multiple of [`BLOCK`].
const LANES: usize = 8;

/// `B` outputs of the row pass from `ext` (the row with `kernel.len() / 2` reflected
/// pixels before it), starting at output `x`.
#[inline(always)]
fn row_block<const B: usize>(ext: &[f32], x: usize, kernel: &[f32]) -> [f32; B] {
    let mut acc = [0.0f32; B];
    let first = &ext[x..x + B];
    for l in 0..B {
        acc[l] = first[l] * kernel[0];
    }
    for (j, &k) in kernel.iter().enumerate().skip(1) {
        let taps = &ext[x + j..x + j + B];
        for l in 0..B {
            acc[l] = taps[l].mul_add(k, acc[l]);
        }
    }
    acc
}

/// Row pass of a separable blur of `src` (`w x h`) into `dst`.
pub(super) fn blur_rows(
    src: &[f32],
    dst: &mut [f32],
    w: usize,
    h: usize,
    kernel: &[f32],
    scratch: &mut BlurScratch,
) {
    let half = kernel.len() / 2;
    let ext = &mut scratch.extended;
    ext.resize(w + 2 * half, 0.0);
    for y in 0..h {
        let s = &src[y * w..(y + 1) * w];
        ext[half..half + w].copy_from_slice(s);
        for t in 0..half {
            ext[t] = s[reflect_101(t as i64 - half as i64, w)];
            ext[half + w + t] = s[reflect_101((w + t) as i64, w)];
        }
        let out = &mut dst[y * w..(y + 1) * w];
        let mut x = 0;
        while x + BLOCK <= w {
            out[x..x + BLOCK].copy_from_slice(&row_block::<BLOCK>(ext, x, kernel));
            x += BLOCK;
        }
        while x + LANES <= w {
            out[x..x + LANES].copy_from_slice(&row_block::<LANES>(ext, x, kernel));
            x += LANES;
        }
        for (x, o) in out.iter_mut().enumerate().skip(x) {
            *o = row_block::<1>(ext, x, kernel)[0];
        }
    }
}

/// `B` outputs of the column pass at columns `x..x + B`: the centre row `mid` times the
/// centre tap, then each pair of rows at equal distance, summed, times its tap.
#[inline(always)]
fn column_block<const B: usize>(
    src: &[f32],
    mid: usize,
    pairs: &[(usize, usize)],
    x: usize,
    kernel: &[f32],
) -> [f32; B] {
    let half = kernel.len() / 2;
    let mut acc = [0.0f32; B];
    let m = &src[mid + x..mid + x + B];
    for l in 0..B {
        acc[l] = m[l] * kernel[half];
    }
    for (j, &(below, above)) in pairs.iter().enumerate() {
        let k = kernel[half + 1 + j];
        let (a, b) = (
            &src[below + x..below + x + B],
            &src[above + x..above + x + B],
        );
        for l in 0..B {
            acc[l] = (a[l] + b[l]).mul_add(k, acc[l]);
        }
    }
    acc
}

/// Column pass of a separable blur of `src` (`w x h`) into `dst`; with `dog`, also the
/// difference `dst - lower` into the given plane.
pub(super) fn blur_columns(
    src: &[f32],
    dst: &mut [f32],
    w: usize,
    h: usize,
    kernel: &[f32],
    mut dog: Option<(&[f32], &mut [f32])>,
    scratch: &mut BlurScratch,
) {
    let half = kernel.len() / 2;
    let pairs = &mut scratch.pairs;
    for y in 0..h {
        let mid = reflect_101(y as i64, h) * w;
        pairs.clear();
        pairs.extend((1..=half).map(|j| {
            (
                reflect_101(y as i64 + j as i64, h) * w,
                reflect_101(y as i64 - j as i64, h) * w,
            )
        }));
        let out = &mut dst[y * w..(y + 1) * w];
        let mut x = 0;
        while x + BLOCK <= w {
            out[x..x + BLOCK].copy_from_slice(&column_block::<BLOCK>(src, mid, pairs, x, kernel));
            x += BLOCK;
        }
        while x + LANES <= w {
            out[x..x + LANES].copy_from_slice(&column_block::<LANES>(src, mid, pairs, x, kernel));
            x += LANES;
        }
        for (x, o) in out.iter_mut().enumerate().skip(x) {
            *o = column_block::<1>(src, mid, pairs, x, kernel)[0];
        }
        if let Some((lower, diff)) = dog.as_mut() {
            subtract(
                out,
                &lower[y * w..(y + 1) * w],
                &mut diff[y * w..(y + 1) * w],
            );
        }
    }
}

/// `diff = upper - lower`, element by element (a function of its own so that the
/// compiler knows the three do not overlap, and vectorises).
fn subtract(upper: &[f32], lower: &[f32], diff: &mut [f32]) {
    debug_assert!(upper.len() == diff.len() && lower.len() == diff.len());
    let n = diff.len().min(upper.len()).min(lower.len());
    for x in 0..n {
        diff[x] = upper[x] - lower[x];
    }
}

/// Every second pixel of every second row: `dst` is `w / 2 x h / 2`.
pub(super) fn halve(src: &[f32], w: usize, h: usize, dst: &mut [f32]) {
    let (dw, dh) = (w / 2, h / 2);
    for y in 0..dh {
        let row = &src[2 * y * w..(2 * y + 1) * w];
        for (x, out) in dst[y * dw..(y + 1) * dw].iter_mut().enumerate() {
            *out = row[2 * x];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect_101_mirrors_about_the_end_pixels() {
        assert_eq!(reflect_101(-1, 5), 1);
        assert_eq!(reflect_101(-2, 5), 2);
        assert_eq!(reflect_101(5, 5), 3);
        assert_eq!(reflect_101(6, 5), 2);
        assert_eq!(reflect_101(3, 5), 3);
        // Further than a line length: reflected again.
        assert_eq!(reflect_101(-6, 3), 2);
        assert_eq!(reflect_101(7, 1), 0);
    }

    #[test]
    fn kernel_sizes_and_weights() {
        // OpenCV: round(1.6 * 8 + 1) = 14, made odd: 15.
        assert_eq!(kernel_size(1.6), 15);
        assert_eq!(kernel_size(1.0), 9);
        let k = gaussian_kernel(3, 1.0);
        // exp(-1/2) = 0.60653; sum 1 + 2 * 0.60653 = 2.21306.
        assert!((k[1] - 1.0 / 2.213_061).abs() < 1e-6);
        assert!((k[0] - 0.606_531 / 2.213_061).abs() < 1e-6);
        assert_eq!(k[0], k[2]);
        let sum: f32 = gaussian_kernel(15, 1.6).iter().sum();
        assert!((sum - 1.0).abs() < 1e-6);
    }

    #[test]
    fn upsampling_interpolates_a_quarter_and_three_quarters() {
        // 2 x 1 source [0, 4]: output row 0.75 * 0 + 0.25 * 4 between them.
        let src = [0.0f32, 4.0];
        let mut dst = [0.0f32; 8];
        let mut rows = [0.0f32; 4];
        upsample_2x(&src, 2, 1, &mut dst, &mut rows);
        assert_eq!(&dst[..4], &[0.0, 1.0, 3.0, 4.0]);
        assert_eq!(&dst[4..], &[0.0, 1.0, 3.0, 4.0]);
    }

    #[test]
    fn a_blur_keeps_a_constant_image_and_spreads_a_point() {
        let (w, h) = (9, 7);
        let k = gaussian_kernel(5, 1.0);
        let mut tmp = vec![0.0f32; w * h];
        let mut out = vec![0.0f32; w * h];
        let mut scratch = BlurScratch::default();
        let flat = vec![10.0f32; w * h];
        blur_rows(&flat, &mut tmp, w, h, &k, &mut scratch);
        blur_columns(&tmp, &mut out, w, h, &k, None, &mut scratch);
        assert!(out.iter().all(|v| (v - 10.0).abs() < 1e-4));
        let mut point = vec![0.0f32; w * h];
        point[3 * w + 4] = 1.0;
        let mut dog = vec![0.0f32; w * h];
        blur_rows(&point, &mut tmp, w, h, &k, &mut scratch);
        blur_columns(
            &tmp,
            &mut out,
            w,
            h,
            &k,
            Some((&point, &mut dog)),
            &mut scratch,
        );
        // The centre gets the square of the kernel's centre weight.
        assert!((out[3 * w + 4] - k[2] * k[2]).abs() < 1e-7);
        assert!((out[3 * w + 5] - k[2] * k[3]).abs() < 1e-7);
        assert_eq!(dog[3 * w + 4], out[3 * w + 4] - 1.0);
    }

    #[test]
    fn halving_keeps_even_pixels() {
        let src: Vec<f32> = (0..20).map(|i| i as f32).collect();
        let mut dst = [0.0f32; 4];
        halve(&src, 5, 4, &mut dst);
        assert_eq!(dst, [0.0, 2.0, 10.0, 12.0]);
    }
}
