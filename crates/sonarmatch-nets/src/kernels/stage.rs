//! One conv stage of the paper's networks fused into one pass: valid convolution, bias, ReLU
//! and 2x2 max-pooling (stride 2, a trailing odd row or column dropped, as burn and PyTorch
//! do by default).
//!
//! Fusing is where most of the gain over burn's separate operations comes from: the
//! convolution's full-size output (69 MB for the first stage at batch 128) lives only in a
//! per-image buffer, so it is never allocated, faulted in and freed per step, and neither ReLU
//! nor pooling makes a pass of its own. Since ReLU is monotonic, `relu(max(window)) =
//! max(relu(window))`, so the ReLU is applied once per pooled value. The backward pass needs
//! only which of the four window positions won, one byte per pooled value.

use rayon::prelude::*;

use super::conv::{check_lengths, forward_image, gradients, ConvGrads, ConvShape};

/// Side of the pooling window (and its stride).
pub const POOL: usize = 2;
/// Window positions.
const WINDOW: u8 = (POOL * POOL) as u8;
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

fn pooled_image_len(s: &ConvShape) -> usize {
    s.filters * pooled_height(s) * pooled_width(s)
}

/// Offset in one filter's conv output of window position `d` of pooled value `(py, px)`.
fn window_offset(s: &ConvShape, py: usize, px: usize, d: usize) -> usize {
    (POOL * py + d / POOL) * s.out_width() + POOL * px + d % POOL
}

/// `pool(relu(conv(x) + bias))` and the argmax of every pooled value.
///
/// # Panics
/// When a slice's length disagrees with `s`, or the conv output is smaller than one window.
pub fn forward(x: &[f32], weight: &[f32], bias: &[f32], s: &ConvShape) -> (Vec<f32>, Argmax) {
    check_lengths(x, weight, s);
    assert!(
        s.out_height() >= POOL && s.out_width() >= POOL,
        "stage forward: conv output smaller than the pooling window: {s:?}"
    );
    assert_eq!(bias.len(), s.filters, "stage forward: bias length");
    let p = s.positions();
    let (ph, pw) = (pooled_height(s), pooled_width(s));
    let pooled = pooled_image_len(s);
    let mut out = vec![0.0f32; s.batch * pooled];
    let mut argmax = vec![INACTIVE; s.batch * pooled];
    out.par_chunks_mut(pooled)
        .zip(argmax.par_chunks_mut(pooled))
        .zip(x.par_chunks(s.image_len()))
        .for_each_init(
            || (vec![0.0f32; s.taps() * p], vec![0.0f32; s.out_image_len()]),
            |(cols, z), ((y, arg), img)| {
                forward_image(img, weight, bias, s, cols, z);
                for f in 0..s.filters {
                    let zf = &z[f * p..(f + 1) * p];
                    for py in 0..ph {
                        for px in 0..pw {
                            let (mut best, mut won) = (0.0f32, INACTIVE);
                            for d in 0..WINDOW {
                                let v = zf[window_offset(s, py, px, usize::from(d))];
                                if v > best {
                                    best = v;
                                    won = d;
                                }
                            }
                            let o = (f * ph + py) * pw + px;
                            y[o] = best;
                            arg[o] = won;
                        }
                    }
                }
            },
        );
    (out, Argmax(argmax))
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
    let pooled = pooled_image_len(s);
    assert_eq!(
        dy.len(),
        s.batch * pooled,
        "stage backward: output-gradient length"
    );
    assert_eq!(argmax.0.len(), dy.len(), "stage backward: argmax length");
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
                        dzf[window_offset(s, py, px, usize::from(arg[o]))] = g[o];
                    }
                }
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
