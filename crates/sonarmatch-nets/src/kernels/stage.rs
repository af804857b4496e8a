//! One conv stage of the paper's networks fused into one pass: valid convolution, bias, ReLU
//! and 2x2 max-pooling (stride 2, a trailing odd row or column dropped, as burn and PyTorch
//! do by default).
//!
//! Fusing is where most of the gain over burn's separate operations comes from: the
//! convolution's full-size output (69 MB for the first stage at batch 128) lives only in a
//! buffer of one image (im2col path) or one block of eight filters of one image (direct path),
//! reused across the images of a rayon job, so the whole map is never allocated, faulted in
//! and freed per step, and neither ReLU nor pooling makes a pass of its own. Since ReLU is monotonic, `relu(max(window)) =
//! max(relu(window))`, so the ReLU is applied once per pooled value. The backward pass needs
//! only which of the four window positions won, one byte per pooled value.

use rayon::prelude::*;

use super::conv::{check_lengths, forward_image, gradients, ConvGrads, ConvShape};
use super::direct;
use super::winners;

/// Side of the pooling window (and its stride).
pub const POOL: usize = 2;
// `pool` spells out the window's four positions.
const _: () = assert!(POOL == 2, "pool reads 2x2 windows");
/// Window positions.
pub(crate) const WINDOW: u8 = (POOL * POOL) as u8;
/// The argmax entry of a pooled value whose maximum was not positive: ReLU cut it off, so no
/// gradient flows back through it.
const INACTIVE: u8 = WINDOW;

/// Which window position won each pooled value (`0..4`, row-major in the window), or
/// [`INACTIVE`]; `[n, o, ph, pw]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Argmax(pub Vec<u8>);

/// Pooled output height.
pub fn pooled_height(s: &ConvShape) -> usize {
    s.out_height() / POOL
}

/// Pooled output width.
pub fn pooled_width(s: &ConvShape) -> usize {
    s.out_width() / POOL
}

pub(crate) fn pooled_image_len(s: &ConvShape) -> usize {
    s.filters * pooled_height(s) * pooled_width(s)
}

/// Offset in one filter's conv output of window position `d` of pooled value `(py, px)`,
/// for conv output rows `row_stride` elements apart.
pub(crate) fn window_offset(row_stride: usize, py: usize, px: usize, d: usize) -> usize {
    (POOL * py + d / POOL) * row_stride + POOL * px + d % POOL
}

/// Pools the rectified conv output of `filters` filters: `z[f * filter_stride + y *
/// row_stride + x]` -> `y[(f * ph + py) * pw + px]`, with the winners in `arg` when given.
///
/// The maximum starts at 0 and takes a value only when it is larger, so it is the ReLU of
/// the window's maximum, and a window with nothing positive is inactive; the same comparison
/// with or without `arg`, so training and inference compute the same values.
fn pool(
    z: &[f32],
    [filter_stride, row_stride]: [usize; 2],
    [filters, ph, pw]: [usize; 3],
    y: &mut [f32],
    mut arg: Option<&mut [u8]>,
) {
    for f in 0..filters {
        let zf = &z[f * filter_stride..];
        for py in 0..ph {
            // The window's two rows, in the order of `window_offset`'s positions 0..4.
            let top = zf[POOL * py * row_stride..][..POOL * pw].chunks_exact(POOL);
            let bottom = zf[(POOL * py + 1) * row_stride..][..POOL * pw].chunks_exact(POOL);
            let o = (f * ph + py) * pw;
            let windows = top.zip(bottom);
            match arg.as_deref_mut() {
                Some(arg) => {
                    for ((out, won), (t, b)) in y[o..o + pw]
                        .iter_mut()
                        .zip(&mut arg[o..o + pw])
                        .zip(windows)
                    {
                        let (mut best, mut at) = (0.0f32, INACTIVE);
                        for (d, &v) in [t[0], t[1], b[0], b[1]].iter().enumerate() {
                            if v > best {
                                best = v;
                                at = d as u8;
                            }
                        }
                        *out = best;
                        *won = at;
                    }
                }
                // Without the winners: the same comparisons, so the same values, and a loop
                // the compiler can turn into vector maxima.
                None => {
                    for (out, (t, b)) in y[o..o + pw].iter_mut().zip(windows) {
                        let mut best = 0.0f32;
                        for v in [t[0], t[1], b[0], b[1]] {
                            if v > best {
                                best = v;
                            }
                        }
                        *out = best;
                    }
                }
            }
        }
    }
}

/// How a stage's convolution, or its gradients, are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvPath {
    /// Kernels that read the image itself: forward, [`direct`]'s AVX-512 or AVX2 micro-tiles
    /// (filters in blocks of eight); backward, [`winners`]' AVX2 walk over the pooling's
    /// winners.
    Direct,
    /// im2col plus `gemm` products per image: any CPU, any filter count.
    Im2col,
}

impl ConvPath {
    /// The direct forward kernel where the CPU and the shape allow it, im2col otherwise.
    pub fn best(s: &ConvShape) -> ConvPath {
        if direct::applies(s) {
            ConvPath::Direct
        } else {
            ConvPath::Im2col
        }
    }

    /// The winners' backward pass where the CPU and the shape allow it, im2col otherwise.
    pub fn best_backward(s: &ConvShape) -> ConvPath {
        if winners::applies(s) {
            ConvPath::Direct
        } else {
            ConvPath::Im2col
        }
    }
}

/// `pool(relu(conv(x) + bias))` and the argmax of every pooled value (what training needs).
///
/// # Panics
/// When a slice's length disagrees with `s`, or the conv output is smaller than one window.
pub fn forward(x: &[f32], weight: &[f32], bias: &[f32], s: &ConvShape) -> (Vec<f32>, Argmax) {
    let (y, argmax) = forward_with(x, weight, bias, s, ConvPath::best(s), true);
    (y, argmax.unwrap_or_else(|| Argmax(Vec::new())))
}

/// `pool(relu(conv(x) + bias))` alone: inference, where no gradient will need the argmax.
///
/// # Panics
/// As [`forward`].
pub fn forward_values(x: &[f32], weight: &[f32], bias: &[f32], s: &ConvShape) -> Vec<f32> {
    forward_with(x, weight, bias, s, ConvPath::best(s), false).0
}

/// The stage's forward pass on a chosen path, with the argmax when `with_argmax`.
///
/// # Panics
/// As [`forward`], and when `path` is [`ConvPath::Direct`] but [`direct::applies`] does not.
pub fn forward_with(
    x: &[f32],
    weight: &[f32],
    bias: &[f32],
    s: &ConvShape,
    path: ConvPath,
    with_argmax: bool,
) -> (Vec<f32>, Option<Argmax>) {
    check_lengths(x, weight, s);
    assert!(
        s.out_height() >= POOL && s.out_width() >= POOL,
        "stage forward: conv output smaller than the pooling window: {s:?}"
    );
    assert_eq!(bias.len(), s.filters, "stage forward: bias length");
    let (ph, pw) = (pooled_height(s), pooled_width(s));
    let mut out = vec![0.0f32; s.batch * pooled_image_len(s)];
    let mut argmax = if with_argmax {
        vec![INACTIVE; out.len()]
    } else {
        Vec::new()
    };
    match path {
        ConvPath::Direct => {
            assert!(
                direct::applies(s),
                "stage forward: no direct path for {s:?}"
            );
            direct_forward(
                x,
                weight,
                bias,
                s,
                &mut out,
                with_argmax.then_some(&mut argmax),
            );
        }
        ConvPath::Im2col => {
            let p = s.positions();
            let pooled = pooled_image_len(s);
            let work = |(cols, z): &mut (Vec<f32>, Vec<f32>),
                        img: &[f32],
                        y: &mut [f32],
                        arg: Option<&mut [u8]>| {
                forward_image(img, weight, bias, s, cols, z);
                pool(z, [p, s.out_width()], [s.filters, ph, pw], y, arg);
            };
            let init = || (vec![0.0f32; s.taps() * p], vec![0.0f32; s.out_image_len()]);
            let images = out.par_chunks_mut(pooled).zip(x.par_chunks(s.image_len()));
            if with_argmax {
                images
                    .zip(argmax.par_chunks_mut(pooled))
                    .for_each_init(init, |buf, ((y, img), arg)| work(buf, img, y, Some(arg)));
            } else {
                images.for_each_init(init, |buf, (y, img)| work(buf, img, y, None));
            }
        }
    }
    (out, with_argmax.then_some(Argmax(argmax)))
}

/// The direct path: one work item per (image, block of filters), so that a batch of one
/// still spreads over the threads (by filter block), and a block's conv output (8 filters,
/// at most 280 KB) stays in L2 between the products and the pooling.
fn direct_forward(
    x: &[f32],
    weight: &[f32],
    bias: &[f32],
    s: &ConvShape,
    out: &mut [f32],
    argmax: Option<&mut Vec<u8>>,
) {
    let plan = direct::Plan::new(s);
    let packed = direct::pack_weights(weight, s);
    let (ph, pw) = (pooled_height(s), pooled_width(s));
    let (taps, blocks) = (s.taps(), s.filters / direct::FILTER_BLOCK);
    let item_len = direct::FILTER_BLOCK * ph * pw;
    let image_len = s.image_len();
    let work = |(padded, z): &mut (Vec<f32>, Vec<f32>),
                item: usize,
                y: &mut [f32],
                arg: Option<&mut [u8]>| {
        let (i, b) = (item / blocks, item % blocks);
        let start = i * image_len;
        // The tiles read a little past the image: the next image's pixels serve for all but
        // the last, which is copied into a buffer with room after it.
        let image = if start + plan.read_len() <= x.len() {
            &x[start..start + plan.read_len()]
        } else {
            // Allocated on first use: only the rayon job that holds the last image needs it.
            padded.resize(plan.read_len().max(image_len), 0.0);
            padded[..image_len].copy_from_slice(&x[start..start + image_len]);
            &padded[..]
        };
        let fb = direct::FILTER_BLOCK;
        direct::conv_block(
            image,
            &packed[b * taps * fb..(b + 1) * taps * fb],
            &bias[b * fb..(b + 1) * fb],
            &plan,
            z,
        );
        pool(
            z,
            [plan.filter_stride(), plan.row_stride()],
            [fb, ph, pw],
            y,
            arg,
        );
    };
    let init = || (Vec::new(), vec![0.0f32; plan.block_len()]);
    let items = out.par_chunks_mut(item_len).enumerate();
    match argmax {
        Some(argmax) => items
            .zip(argmax.par_chunks_mut(item_len))
            .for_each_init(init, |buf, ((item, y), arg)| work(buf, item, y, Some(arg))),
        None => items.for_each_init(init, |buf, (item, y)| work(buf, item, y, None)),
    }
}

/// Gradients of the stage from the gradient of its pooled output `dy` (`[n, o, ph, pw]`).
///
/// # Panics
/// When a slice's length disagrees with `s`.
pub fn backward(
    x: &[f32],
    weight: &[f32],
    argmax: &Argmax,
    dy: &[f32],
    s: &ConvShape,
    input_grad: bool,
) -> ConvGrads {
    let path = ConvPath::best_backward(s);
    backward_with(x, weight, argmax, dy, s, input_grad, path)
}

/// [`backward`] on a chosen path.
///
/// # Panics
/// As [`backward`], and when `path` is [`ConvPath::Direct`] but [`winners::applies`] does
/// not.
pub fn backward_with(
    x: &[f32],
    weight: &[f32],
    argmax: &Argmax,
    dy: &[f32],
    s: &ConvShape,
    input_grad: bool,
    path: ConvPath,
) -> ConvGrads {
    let pooled = pooled_image_len(s);
    assert_eq!(
        dy.len(),
        s.batch * pooled,
        "stage backward: output-gradient length"
    );
    assert_eq!(argmax.0.len(), dy.len(), "stage backward: argmax length");
    if path == ConvPath::Direct {
        return winners::backward(x, weight, argmax, dy, s, input_grad);
    }
    let p = s.positions();
    let (ph, pw) = (pooled_height(s), pooled_width(s));
    gradients(x, weight, s, input_grad, |i, dz| {
        // Route each pooled gradient to the conv output that won its window.
        let (g, arg) = (
            &dy[i * pooled..(i + 1) * pooled],
            &argmax.0[i * pooled..(i + 1) * pooled],
        );
        dz.fill(0.0);
        for f in 0..s.filters {
            let dzf = &mut dz[f * p..(f + 1) * p];
            for py in 0..ph {
                for px in 0..pw {
                    let o = (f * ph + py) * pw + px;
                    if arg[o] < WINDOW {
                        dzf[window_offset(s.out_width(), py, px, usize::from(arg[o]))] = g[o];
                    }
                }
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::test_data::pseudo_random;

    /// The direct kernel against im2col on the same stage: values within float tolerance,
    /// the same winners (up to near-ties, where the two sums' rounding may pick another), at
    /// batch 1 (blocks spread over threads), on odd sizes (pooling drops a row and a column)
    /// and at a batch whose last image is copied into the padded buffer.
    #[test]
    fn direct_and_im2col_paths_agree() {
        let shapes = [
            (1, 2, 24, 16),
            (3, 16, 21, 8),
            (2, 1, 96, 16),
            (4, 32, 8, 16),
        ];
        for (batch, channels, side, filters) in shapes {
            let s = ConvShape {
                batch,
                channels,
                height: side,
                width: side + 1,
                filters,
                kernel: 5,
            };
            if !direct::applies(&s) {
                eprintln!(
                    "skipped: this CPU has neither AVX-512F nor AVX2 (im2col is used instead)"
                );
                return;
            }
            let x = pseudo_random(s.input_len(), 11);
            let w = pseudo_random(s.weight_len(), 12);
            let b = pseudo_random(s.filters, 13);
            let (yd, ad) = forward_with(&x, &w, &b, &s, ConvPath::Direct, true);
            let (yi, ai) = forward_with(&x, &w, &b, &s, ConvPath::Im2col, true);
            let (ad, ai) = (ad.expect("argmax").0, ai.expect("argmax").0);
            assert_eq!(yd.len(), yi.len());
            for (i, (d, e)) in yd.iter().zip(&yi).enumerate() {
                assert!((d - e).abs() < 1e-4, "{s:?}: y[{i}] {d} vs {e}");
            }
            let differ = ad.iter().zip(&ai).filter(|(d, e)| d != e).count();
            assert!(differ * 1000 <= ad.len(), "{s:?}: {differ} winners differ");
            // Inference computes the very values training does, without the winners.
            let values = forward_with(&x, &w, &b, &s, ConvPath::Direct, false);
            assert_eq!(values.0, yd);
            assert!(values.1.is_none());
        }
    }

    #[test]
    fn pools_the_rectified_convolution_by_hand() {
        // A 1x1 kernel of weight 1 and bias -5 on a 5x5 image 0..25: z = x - 5. The 5x5 map
        // pools to 2x2 (the fifth row and column dropped). Window maxima of x: 6, 8, 16, 18,
        // always the bottom-right position (3); minus 5: 1, 3, 11, 13, all positive.
        // A second filter with weight -1, bias 0: z = -x <= 0 everywhere, so every pooled
        // value is 0 and inactive.
        let s = ConvShape {
            batch: 1,
            channels: 1,
            height: 5,
            width: 5,
            filters: 2,
            kernel: 1,
        };
        let x: Vec<f32> = (0..25).map(|v| v as f32).collect();
        let (y, arg) = forward(&x, &[1.0, -1.0], &[-5.0, 0.0], &s);
        assert_eq!(y, vec![1.0, 3.0, 11.0, 13.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            arg.0,
            vec![3, 3, 3, 3, INACTIVE, INACTIVE, INACTIVE, INACTIVE]
        );
        // dy = 1 for the first filter: the gradient reaches exactly the four winners
        // x = 6, 8, 16, 18, so dW = 6 + 8 + 16 + 18 = 48, db = 4, and dx is 1 at those pixels.
        // The second filter's gradient (dy = 7) is cut off everywhere.
        let dy = [1.0, 1.0, 1.0, 1.0, 7.0, 7.0, 7.0, 7.0];
        let g = backward(&x, &[1.0, -1.0], &arg, &dy, &s, true);
        assert_eq!(g.weight, vec![48.0, 0.0]);
        assert_eq!(g.bias, vec![4.0, 0.0]);
        let dx = g.input.expect("asked for the input gradient");
        let hot: Vec<usize> = (0..25).filter(|&i| dx[i] != 0.0).collect();
        assert_eq!(hot, vec![6, 8, 16, 18]);
        assert!(hot.iter().all(|&i| dx[i] == 1.0));
    }
}
