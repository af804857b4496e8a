//! 'Valid', stride-1 2-D convolution on plain `f32` slices, forward and backward, as im2col
//! plus one matrix product per image (the `gemm` crate: cache-blocked, AVX2/AVX-512 chosen at
//! run time).
//!
//! Why not burn's own: flex's forward is im2col + gemm too, but tiles and converts to NHWC
//! first, and its backward has no kernel of its own: burn's default derives the input and
//! weight gradients from transposed and permuted convolutions, which for a 92x92 output map
//! is a convolution with a 92x92 kernel. Here the weight gradient is one product of the output
//! gradient with the same im2col matrix the forward built, and the input gradient one product
//! with the transposed weights followed by col2im.
//!
//! Layouts are NCHW, row-major, contiguous: input `[n, c, h, w]`, weights `[o, c, k, k]`,
//! bias `[o]`, output `[n, o, h - k + 1, w - k + 1]`. Images are spread over rayon's threads;
//! each matrix product is single-threaded, except for a batch of one, where the product
//! itself is split.

use rayon::prelude::*;

/// Shape of one valid convolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvShape {
    /// Images in the batch.
    pub batch: usize,
    /// Input channels.
    pub channels: usize,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Output channels (filters).
    pub filters: usize,
    /// Side of the square kernel.
    pub kernel: usize,
}

impl ConvShape {
    /// Output height.
    pub fn out_height(&self) -> usize {
        self.height + 1 - self.kernel
    }
    /// Output width.
    pub fn out_width(&self) -> usize {
        self.width + 1 - self.kernel
    }
    /// Output positions per image and channel.
    pub(crate) fn positions(&self) -> usize {
        self.out_height() * self.out_width()
    }
    /// Rows of the im2col matrix: one per (input channel, kernel row, kernel column).
    pub(crate) fn taps(&self) -> usize {
        self.channels * self.kernel * self.kernel
    }
    pub(crate) fn image_len(&self) -> usize {
        self.channels * self.height * self.width
    }
    pub(crate) fn out_image_len(&self) -> usize {
        self.filters * self.positions()
    }
    /// Elements of the input.
    pub fn input_len(&self) -> usize {
        self.batch * self.image_len()
    }
    /// Elements of the weights.
    pub fn weight_len(&self) -> usize {
        self.filters * self.taps()
    }
    /// Elements of the output.
    pub fn output_len(&self) -> usize {
        self.batch * self.out_image_len()
    }
    /// Whether the input has a channel and the kernel fits it (a valid convolution has at
    /// least one output).
    pub fn is_valid(&self) -> bool {
        self.channels >= 1
            && self.kernel >= 1
            && self.kernel <= self.height
            && self.kernel <= self.width
    }
}

/// Gradients of one convolution.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvGrads {
    /// Gradient of the input, when asked for.
    pub input: Option<Vec<f32>>,
    /// Gradient of the weights, `[o, c, k, k]`.
    pub weight: Vec<f32>,
    /// Gradient of the bias, `[o]`.
    pub bias: Vec<f32>,
}

/// Row `row = (c*k + ki)*k + kj` of the im2col matrix: `dst[y*ow + x] = img[c][y + ki][x + kj]`.
fn im2col_row(img: &[f32], s: &ConvShape, row: usize, dst: &mut [f32]) {
    let (k, oh, ow) = (s.kernel, s.out_height(), s.out_width());
    let (c, ki, kj) = (row / (k * k), row / k % k, row % k);
    let plane = &img[c * s.height * s.width..(c + 1) * s.height * s.width];
    for y in 0..oh {
        let src = &plane[(y + ki) * s.width + kj..(y + ki) * s.width + kj + ow];
        dst[y * ow..(y + 1) * ow].copy_from_slice(src);
    }
}

/// `cols[(c*k + ki)*k + kj][y*ow + x] = img[c][y + ki][x + kj]`.
pub(crate) fn im2col(img: &[f32], s: &ConvShape, cols: &mut [f32]) {
    for (row, dst) in cols.chunks_mut(s.positions()).take(s.taps()).enumerate() {
        im2col_row(img, s, row, dst);
    }
}

/// The adjoint of [`im2col`]: adds every column entry back onto the pixel it was read from.
pub(crate) fn col2im(cols: &[f32], s: &ConvShape, img: &mut [f32]) {
    let (k, oh, ow, p) = (s.kernel, s.out_height(), s.out_width(), s.positions());
    img.fill(0.0);
    for c in 0..s.channels {
        let plane = &mut img[c * s.height * s.width..(c + 1) * s.height * s.width];
        for ki in 0..k {
            for kj in 0..k {
                let row = (c * k + ki) * k + kj;
                let src = &cols[row * p..(row + 1) * p];
                for y in 0..oh {
                    let dst = &mut plane[(y + ki) * s.width + kj..(y + ki) * s.width + kj + ow];
                    for (d, v) in dst.iter_mut().zip(&src[y * ow..(y + 1) * ow]) {
                        *d += v;
                    }
                }
            }
        }
    }
}

/// A row-major or transposed view of a matrix stored in a slice.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    data: &'a [f32],
    row_stride: usize,
    col_stride: usize,
}

impl<'a> View<'a> {
    /// A row-major `rows x cols` matrix.
    pub(crate) fn rows(data: &'a [f32], cols: usize) -> View<'a> {
        View {
            data,
            row_stride: cols,
            col_stride: 1,
        }
    }
    /// The transpose of a row-major matrix with `cols` columns.
    pub(crate) fn transposed(data: &'a [f32], cols: usize) -> View<'a> {
        View {
            data,
            row_stride: 1,
            col_stride: cols,
        }
    }
    /// Largest offset touched by an `r x c` block.
    fn fits(&self, r: usize, c: usize) -> bool {
        r == 0 || c == 0 || (r - 1) * self.row_stride + (c - 1) * self.col_stride < self.data.len()
    }
}

/// `dst (m x n, row-major) = [dst +] lhs (m x k) * rhs (k x n)`, with `[m, n, k] = dims`.
pub(crate) fn matmul(
    [m, n, k]: [usize; 3],
    dst: &mut [f32],
    accumulate: bool,
    lhs: View<'_>,
    rhs: View<'_>,
    threads: gemm::Parallelism,
) {
    // gemm reads and writes through raw strides, so every extent is checked against its
    // slice first. A failure is a bug in this module.
    assert!(
        dst.len() >= m * n && lhs.fits(m, k) && rhs.fits(k, n),
        "matmul: a {m}x{k} by {k}x{n} product does not fit its buffers"
    );
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: the assertion above bounds every offset gemm computes from these strides; the
    // three slices are distinct borrows, so dst does not alias lhs or rhs.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.col_stride as isize,
            lhs.row_stride as isize,
            rhs.data.as_ptr(),
            rhs.col_stride as isize,
            rhs.row_stride as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            threads,
        );
    }
}

/// Split the product itself only when there is one image to spread over the threads.
fn product_threads(batch: usize) -> gemm::Parallelism {
    if batch == 1 {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    }
}

/// One image's convolution into `z` (`[o][p]`), with `cols` as the im2col buffer.
pub(crate) fn forward_image(
    img: &[f32],
    weight: &[f32],
    bias: &[f32],
    s: &ConvShape,
    cols: &mut [f32],
    z: &mut [f32],
) {
    let (p, taps) = (s.positions(), s.taps());
    im2col(img, s, cols);
    for (row, &b) in z.chunks_mut(p).zip(bias) {
        row.fill(b);
    }
    matmul(
        [s.filters, p, taps],
        z,
        true,
        View::rows(weight, taps),
        View::rows(cols, p),
        product_threads(s.batch),
    );
}

/// Checks the lengths every kernel relies on (callers check shapes first, so a failure is a
/// bug, reported with the shape).
pub(crate) fn check_lengths(x: &[f32], weight: &[f32], s: &ConvShape) {
    assert!(s.is_valid(), "conv: kernel larger than input: {s:?}");
    assert_eq!(x.len(), s.input_len(), "conv: input length for {s:?}");
    assert_eq!(
        weight.len(),
        s.weight_len(),
        "conv: weight length for {s:?}"
    );
}

/// `work(first, images, input_gradients)` on one contiguous run of the images of `x`
/// (`image_len` values each) per thread, in parallel: `first` is the run's first image's
/// index in the batch, and `input_gradients` the run's part of the input gradient, which is
/// allocated (zeroed) and returned when `input_grad`. The results come in run order. One run
/// a thread means one weight-gradient accumulator a thread, and a sum over threads of a
/// handful of small additions, in a fixed order, so a run repeats exactly on the same
/// thread count.
pub(crate) fn over_image_runs<T: Send>(
    x: &[f32],
    image_len: usize,
    input_grad: bool,
    work: impl Fn(usize, &[f32], Option<&mut [f32]>) -> T + Sync,
) -> (Vec<T>, Option<Vec<f32>>) {
    let batch = x.len() / image_len.max(1);
    let per_thread = batch.div_ceil(rayon::current_num_threads().max(1)).max(1);
    let runs = x.par_chunks(per_thread * image_len).enumerate();
    if input_grad {
        let mut dx = vec![0.0f32; x.len()];
        let results = runs
            .zip(dx.par_chunks_mut(per_thread * image_len))
            .map(|((r, xs), dxs)| work(r * per_thread, xs, Some(dxs)))
            .collect();
        (results, Some(dx))
    } else {
        let results = runs.map(|(r, xs)| work(r * per_thread, xs, None)).collect();
        (results, None)
    }
}

/// The gradients of a convolution given, per image `i`, its output gradient, which
/// `output_grad(i, dz)` writes into `dz` (`[o][p]`): plain convolution copies it, a fused
/// stage routes it back through pooling and ReLU first.
pub(crate) fn gradients(
    x: &[f32],
    weight: &[f32],
    s: &ConvShape,
    input_grad: bool,
    output_grad: impl Fn(usize, &mut [f32]) + Sync,
) -> ConvGrads {
    check_lengths(x, weight, s);
    let (p, taps) = (s.positions(), s.taps());
    let threads = product_threads(s.batch);
    let work = |first: usize, xs: &[f32], mut dxs: Option<&mut [f32]>| {
        let mut dw = vec![0.0f32; s.weight_len()];
        let mut db = vec![0.0f32; s.filters];
        let mut cols = vec![0.0f32; taps * p];
        let mut dz = vec![0.0f32; s.out_image_len()];
        for (i, img) in xs.chunks(s.image_len()).enumerate() {
            output_grad(first + i, &mut dz);
            im2col(img, s, &mut cols);
            // dW (o x taps) += dZ (o x p) * cols^T (p x taps)
            matmul(
                [s.filters, taps, p],
                &mut dw,
                true,
                View::rows(&dz, p),
                View::transposed(&cols, p),
                threads,
            );
            for (acc, row) in db.iter_mut().zip(dz.chunks(p)) {
                *acc += row.iter().sum::<f32>();
            }
            if let Some(dxs) = dxs.as_deref_mut() {
                // dcols (taps x p) = W^T (taps x o) * dZ (o x p), in the im2col buffer.
                matmul(
                    [taps, p, s.filters],
                    &mut cols,
                    false,
                    View::transposed(weight, taps),
                    View::rows(&dz, p),
                    threads,
                );
                col2im(
                    &cols,
                    s,
                    &mut dxs[i * s.image_len()..(i + 1) * s.image_len()],
                );
            }
        }
        (dw, db)
    };
    let (partials, dx) = over_image_runs(x, s.image_len(), input_grad, work);
    let mut weight_grad = vec![0.0f32; s.weight_len()];
    let mut bias_grad = vec![0.0f32; s.filters];
    for (dw, db) in partials {
        weight_grad.iter_mut().zip(&dw).for_each(|(a, b)| *a += b);
        bias_grad.iter_mut().zip(&db).for_each(|(a, b)| *a += b);
    }
    ConvGrads {
        input: dx,
        weight: weight_grad,
        bias: bias_grad,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::test_data::{naive_forward, pseudo_random};

    // Plain (unfused) convolution from the building blocks: the fused stage's pieces, tested
    // here against the definition and finite differences.
    /// Forward pass: `out[i][f] = bias[f] + sum over (c, ki, kj) of w[f][c][ki][kj] * x[i][c][. + ki][. + kj]`.
    ///
    /// # Panics
    /// When a slice's length disagrees with `shape` (callers check shapes first).
    fn forward(x: &[f32], weight: &[f32], bias: &[f32], s: &ConvShape) -> Vec<f32> {
        check_lengths(x, weight, s);
        assert_eq!(bias.len(), s.filters, "conv forward: bias length");
        let mut out = vec![0.0f32; s.output_len()];
        out.par_chunks_mut(s.out_image_len())
            .zip(x.par_chunks(s.image_len()))
            .for_each_init(
                || vec![0.0f32; s.taps() * s.positions()],
                |cols, (y, img)| forward_image(img, weight, bias, s, cols, y),
            );
        out
    }

    /// Backward pass: the gradients of a loss with respect to input (if `input_grad`), weights and
    /// bias, given the output gradient `dy` (same layout as the forward output).
    ///
    /// # Panics
    /// When a slice's length disagrees with `shape`.
    fn backward(
        x: &[f32],
        weight: &[f32],
        dy: &[f32],
        s: &ConvShape,
        input_grad: bool,
    ) -> ConvGrads {
        assert_eq!(
            dy.len(),
            s.output_len(),
            "conv backward: output-gradient length"
        );
        let len = s.out_image_len();
        gradients(x, weight, s, input_grad, |i, dz| {
            dz.copy_from_slice(&dy[i * len..(i + 1) * len]);
        })
    }

    #[test]
    fn a_2x2_kernel_on_a_3x3_image_by_hand() {
        // x = 1..9 row-major, w = [[1, 0], [0, -1]], bias 0.5:
        // out[y][x] = x[y][x] - x[y+1][x+1] + 0.5 = -4 + 0.5 everywhere.
        let s = ConvShape {
            batch: 1,
            channels: 1,
            height: 3,
            width: 3,
            filters: 1,
            kernel: 2,
        };
        let x: Vec<f32> = (1..=9).map(|v| v as f32).collect();
        let out = forward(&x, &[1.0, 0.0, 0.0, -1.0], &[0.5], &s);
        assert_eq!(out, vec![-3.5; 4]);
        // With dy = 1 everywhere: dW[ki][kj] = sum of the 2x2 window at (ki, kj):
        // (1+2+4+5, 2+3+5+6, 4+5+7+8, 5+6+8+9) = (12, 16, 24, 28); db = 4;
        // dx = how often each pixel meets each tap, weighted: corner (0,0) sees w[0][0] = 1 once,
        // centre (1,1) sees all four taps: 1 + 0 + 0 - 1 = 0, corner (2,2) sees w[1][1] = -1.
        let g = backward(&x, &[1.0, 0.0, 0.0, -1.0], &[1.0; 4], &s, true);
        assert_eq!(g.weight, vec![12.0, 16.0, 24.0, 28.0]);
        assert_eq!(g.bias, vec![4.0]);
        assert_eq!(
            g.input.unwrap(),
            vec![1.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, -1.0, -1.0]
        );
    }

    #[test]
    fn forward_agrees_with_the_definition() {
        for s in [
            ConvShape {
                batch: 3,
                channels: 2,
                height: 12,
                width: 10,
                filters: 4,
                kernel: 5,
            },
            ConvShape {
                batch: 1,
                channels: 3,
                height: 5,
                width: 5,
                filters: 2,
                kernel: 5,
            },
        ] {
            let x = pseudo_random(s.input_len(), 1);
            let w = pseudo_random(s.weight_len(), 2);
            let b = pseudo_random(s.filters, 3);
            let fast = forward(&x, &w, &b, &s);
            let slow = naive_forward(&x, &w, &b, &s);
            for (a, e) in fast.iter().zip(&slow) {
                assert!((a - e).abs() < 1e-4, "{a} vs {e}");
            }
        }
    }

    #[test]
    fn backward_agrees_with_finite_differences_of_a_linear_loss() {
        // loss = sum(out * r) for a fixed r, so dloss/dout = r and every gradient entry equals
        // the change of the loss when that one input moves, exactly (the loss is linear in each).
        let s = ConvShape {
            batch: 2,
            channels: 2,
            height: 8,
            width: 7,
            filters: 3,
            kernel: 3,
        };
        let x = pseudo_random(s.input_len(), 4);
        let w = pseudo_random(s.weight_len(), 5);
        let b = pseudo_random(s.filters, 6);
        let r = pseudo_random(s.output_len(), 7);
        let loss = |x: &[f32], w: &[f32], b: &[f32]| -> f64 {
            naive_forward(x, w, b, &s)
                .iter()
                .zip(&r)
                .map(|(o, r)| f64::from(o * r))
                .sum()
        };
        let g = backward(&x, &w, &r, &s, true);
        let base = loss(&x, &w, &b);
        let dx = g.input.expect("asked for the input gradient");
        for i in (0..x.len()).step_by(7) {
            let mut x2 = x.clone();
            x2[i] += 1.0;
            let expected = loss(&x2, &w, &b) - base;
            assert!((f64::from(dx[i]) - expected).abs() < 1e-3, "dx[{i}]");
        }
        for i in 0..w.len() {
            let mut w2 = w.clone();
            w2[i] += 1.0;
            let expected = loss(&x, &w2, &b) - base;
            assert!((f64::from(g.weight[i]) - expected).abs() < 1e-3, "dw[{i}]");
        }
        for i in 0..b.len() {
            let mut b2 = b.clone();
            b2[i] += 1.0;
            let expected = loss(&x, &w, &b2) - base;
            assert!((f64::from(g.bias[i]) - expected).abs() < 1e-3, "db[{i}]");
        }
        let without = backward(&x, &w, &r, &s, false);
        assert!(without.input.is_none());
        assert_eq!(without.weight, g.weight);
    }
}
