//! Test inputs and the convolution's definition, shared by the kernels' tests.

use super::conv::ConvShape;

/// `n` values in [-0.5, 0.5) from a small LCG: deterministic test data without a dependency.
pub fn pseudo_random(n: usize, seed: u32) -> Vec<f32> {
    let mut state = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
    (0..n)
        .map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        })
        .collect()
}

/// The definition, written out: the reference the fast paths must agree with.
/// `out[i][f][y][x] = b[f] + sum over (c, ki, kj) of w[f][c][ki][kj] * x[i][c][y + ki][x + kj]`.
pub fn naive_forward(x: &[f32], w: &[f32], b: &[f32], s: &ConvShape) -> Vec<f32> {
    let (oh, ow, k) = (s.out_height(), s.out_width(), s.kernel);
    let mut out = vec![0.0; s.output_len()];
    for i in 0..s.batch {
        for f in 0..s.filters {
            for y in 0..oh {
                for xx in 0..ow {
                    let mut acc = b[f];
                    for c in 0..s.channels {
                        for ki in 0..k {
                            for kj in 0..k {
                                acc += w[((f * s.channels + c) * k + ki) * k + kj]
                                    * x[((i * s.channels + c) * s.height + y + ki) * s.width
                                        + xx
                                        + kj];
                            }
                        }
                    }
                    out[((i * s.filters + f) * oh + y) * ow + xx] = acc;
                }
            }
        }
    }
    out
}
