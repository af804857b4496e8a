//! Batch normalisation with the batch's own statistics (training's arithmetic), forward and
//! backward, on `[n, c, h, w]` maps in row-major order.
//!
//! burn computes it out of general tensor operations: each statistic swaps the batch and
//! channel axes and copies the map before reducing it, the backward pass does so three
//! times more, and all of it runs in burn-flex's element-wise loops. Here each pass reads
//! a channel's planes where they lie: the statistics with one thread a channel, the
//! element-wise passes with one thread a plane. Sums are accumulated in f64, so the mean
//! and variance of a channel's 270,848 values (batch 128, 46x46, the first stage) keep
//! f32's precision.

use rayon::prelude::*;

/// The shape of a normalised map: `[batch, channels, plane]` with `plane = h * w`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NormShape {
    pub batch: usize,
    pub channels: usize,
    pub plane: usize,
}

impl NormShape {
    fn elements(&self) -> usize {
        self.batch * self.channels * self.plane
    }

    /// Values a channel's statistics are taken over.
    fn per_channel(&self) -> usize {
        self.batch * self.plane
    }

    /// The callers read the shape off the tensors whose values they pass (as the conv
    /// stage's kernels do), so a mismatch is a bug here, not bad input: it stops with the
    /// lengths rather than read out of bounds or compute on the wrong values.
    fn check(&self, what: &str, len: usize, expected: usize) {
        assert_eq!(
            len, expected,
            "batch normalisation of {self:?}: {what} has {len} values, expected {expected}"
        );
    }
}

/// The output and the batch statistics of [`forward`].
#[derive(Debug, Clone, PartialEq)]
pub struct Normalised {
    /// `[n, c, h, w]`: `gamma * (x - mean) / sqrt(variance + epsilon) + beta`.
    pub output: Vec<f32>,
    /// `[c]`: each channel's mean.
    pub mean: Vec<f32>,
    /// `[c]`: each channel's biased (population) variance, without epsilon.
    pub variance: Vec<f32>,
}

/// The gradients of [`backward`].
#[derive(Debug, Clone, PartialEq)]
pub struct NormGradients {
    /// `[n, c, h, w]`.
    pub input: Vec<f32>,
    /// `[c]`.
    pub gamma: Vec<f32>,
    /// `[c]`.
    pub beta: Vec<f32>,
}

/// Sums over each channel's values, one thread a channel: `f(channel, start, sums)` is
/// called for every plane of the channel (`start`: the plane's first index in the map) and
/// adds that plane's share to `sums`.
fn per_channel_sums<const K: usize>(
    s: &NormShape,
    f: impl Fn(usize, usize, &mut [f64; K]) + Sync,
) -> Vec<[f64; K]> {
    (0..s.channels)
        .into_par_iter()
        .map(|k| {
            let mut sums = [0.0f64; K];
            for image in 0..s.batch {
                f(k, (image * s.channels + k) * s.plane, &mut sums);
            }
            sums
        })
        .collect()
}

/// Lanes of [`plane_sums`]: 16 f32 partial sums, which the compiler keeps in vector
/// registers (a single running f64 sum would be one dependent addition a value).
const LANES: usize = 16;

/// `sum over i of f(a[i], b[i])` for `N` sums at once, over one plane (46 x 46 values at
/// most here): in [`LANES`] f32 partial sums, each of a few hundred values, then added up in
/// f64.
fn plane_sums<const N: usize>(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> [f32; N]) -> [f64; N] {
    let mut lanes = [[0.0f32; LANES]; N];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (a, b) in ca.zip(cb) {
        for i in 0..LANES {
            let v = f(a[i], b[i]);
            for (lane, v) in lanes.iter_mut().zip(v) {
                lane[i] += v;
            }
        }
    }
    let mut sums = lanes.map(|lane| lane.iter().map(|&v| v as f64).sum::<f64>());
    for (&a, &b) in ra.iter().zip(rb) {
        for (sum, v) in sums.iter_mut().zip(f(a, b)) {
            *sum += v as f64;
        }
    }
    sums
}

/// Each channel's mean and biased variance (two passes: the mean, then the squared
/// deviations from it, as burn computes them).
fn statistics(x: &[f32], s: &NormShape) -> (Vec<f32>, Vec<f32>) {
    let count = s.per_channel().max(1) as f64;
    let mean: Vec<f32> = per_channel_sums::<1>(s, |_, start, sums| {
        let plane = &x[start..start + s.plane];
        sums[0] += plane_sums(plane, plane, |v, _| [v])[0];
    })
    .into_iter()
    .map(|[sum]| (sum / count) as f32)
    .collect();
    let variance: Vec<f32> = per_channel_sums::<1>(s, |k, start, sums| {
        let (plane, m) = (&x[start..start + s.plane], mean[k]);
        sums[0] += plane_sums(plane, plane, |v, _| [(v - m) * (v - m)])[0];
    })
    .into_iter()
    .map(|[sum]| (sum / count) as f32)
    .collect();
    (mean, variance)
}

fn inverse_std(variance: f32, epsilon: f64) -> f64 {
    1.0 / (variance as f64 + epsilon).sqrt()
}

/// `gamma * (x - mean) / sqrt(variance + epsilon) + beta` a channel, as `x * scale + shift`
/// with `scale = gamma / std` and `shift = beta - mean * scale`, one thread a plane.
fn apply(
    x: &[f32],
    gamma: &[f32],
    beta: &[f32],
    mean: &[f32],
    variance: &[f32],
    epsilon: f64,
    s: &NormShape,
) -> Vec<f32> {
    let (scale, shift): (Vec<f32>, Vec<f32>) = (0..s.channels)
        .map(|k| {
            let scale = gamma[k] as f64 * inverse_std(variance[k], epsilon);
            (
                scale as f32,
                (beta[k] as f64 - mean[k] as f64 * scale) as f32,
            )
        })
        .unzip();
    let mut output = vec![0.0f32; x.len()];
    if s.plane > 0 {
        output
            .par_chunks_mut(s.plane)
            .zip(x.par_chunks(s.plane))
            .enumerate()
            .for_each(|(p, (out, x))| {
                let k = p % s.channels;
                let (a, b) = (scale[k], shift[k]);
                for (o, &v) in out.iter_mut().zip(x) {
                    *o = v * a + b;
                }
            });
    }
    output
}

/// `x: [n, c, h, w]` normalised with given statistics (the running ones: validation,
/// inference), `gamma`, `beta`, `mean`, `variance`: `[c]`.
pub fn normalise(
    x: &[f32],
    gamma: &[f32],
    beta: &[f32],
    mean: &[f32],
    variance: &[f32],
    epsilon: f64,
    s: &NormShape,
) -> Vec<f32> {
    s.check("the input", x.len(), s.elements());
    for (what, v) in [
        ("gamma", gamma),
        ("beta", beta),
        ("the mean", mean),
        ("the variance", variance),
    ] {
        s.check(what, v.len(), s.channels);
    }
    apply(x, gamma, beta, mean, variance, epsilon, s)
}

/// `x: [n, c, h, w]`, `gamma`, `beta`: `[c]` -> the map normalised with its own batch's
/// statistics, and those statistics.
pub fn forward(x: &[f32], gamma: &[f32], beta: &[f32], epsilon: f64, s: &NormShape) -> Normalised {
    s.check("the input", x.len(), s.elements());
    s.check("gamma", gamma.len(), s.channels);
    s.check("beta", beta.len(), s.channels);
    let (mean, variance) = statistics(x, s);
    let output = apply(x, gamma, beta, &mean, &variance, epsilon, s);
    Normalised {
        output,
        mean,
        variance,
    }
}

/// The gradients of [`forward`]'s output with respect to its input, gamma and beta, from
/// the output's gradient `dy` and the statistics the forward pass returned:
/// with `xhat = (x - mean) / std` and `M` values a channel,
/// `dbeta = sum(dy)`, `dgamma = sum(dy * xhat)` and
/// `dx = gamma / std * (dy - dbeta / M - xhat * dgamma / M)`.
pub fn backward(
    x: &[f32],
    gamma: &[f32],
    mean: &[f32],
    variance: &[f32],
    epsilon: f64,
    dy: &[f32],
    s: &NormShape,
) -> NormGradients {
    s.check("the input", x.len(), s.elements());
    s.check("the output gradient", dy.len(), s.elements());
    for (what, v) in [
        ("gamma", gamma),
        ("the mean", mean),
        ("the variance", variance),
    ] {
        s.check(what, v.len(), s.channels);
    }
    let inv_std: Vec<f64> = variance.iter().map(|&v| inverse_std(v, epsilon)).collect();
    // sums[1] is sum(dy * (x - mean)), the std applied after.
    let sums = per_channel_sums::<2>(s, |k, start, sums| {
        let m = mean[k];
        let range = start..start + s.plane;
        let [dbeta, centred] = plane_sums(&x[range.clone()], &dy[range], |v, g| [g, g * (v - m)]);
        sums[0] += dbeta;
        sums[1] += centred;
    });
    let sums: Vec<[f64; 2]> = sums
        .into_iter()
        .enumerate()
        .map(|(k, [dbeta, centred])| [dbeta, centred * inv_std[k]])
        .collect();
    let count = s.per_channel().max(1) as f64;
    // dx = a * dy + b * x + c a channel, the formula above with xhat expanded:
    // a = gamma / std, b = -a * dgamma / (M * std), c = -a * (dbeta / M - mean * dgamma / (M * std)).
    let coefficients: Vec<[f32; 3]> = (0..s.channels)
        .map(|k| {
            let [dbeta, dgamma] = sums[k];
            let a = gamma[k] as f64 * inv_std[k];
            let b = -a * dgamma / count * inv_std[k];
            let c = -a * dbeta / count - b * mean[k] as f64;
            [a as f32, b as f32, c as f32]
        })
        .collect();
    let mut input = vec![0.0f32; x.len()];
    if s.plane > 0 {
        input
            .par_chunks_mut(s.plane)
            .zip(x.par_chunks(s.plane).zip(dy.par_chunks(s.plane)))
            .enumerate()
            .for_each(|(p, (dx, (x, dy)))| {
                let [a, b, c] = coefficients[p % s.channels];
                for ((o, &v), &g) in dx.iter_mut().zip(x).zip(dy) {
                    *o = a * g + b * v + c;
                }
            });
    }
    NormGradients {
        input,
        gamma: sums.iter().map(|[_, dgamma]| *dgamma as f32).collect(),
        beta: sums.iter().map(|[dbeta, _]| *dbeta as f32).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHAPE: NormShape = NormShape {
        batch: 2,
        channels: 2,
        plane: 2,
    };
    // Channel 0 holds 1, 2 (image 0) and 3, 4 (image 1): mean 2.5, variance 1.25;
    // channel 1 holds 0, 0, 4, 4: mean 2, variance 4.
    const X: [f32; 8] = [1.0, 2.0, 0.0, 0.0, 3.0, 4.0, 4.0, 4.0];

    fn close(a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-5, "{a:?} against {b:?}");
        }
    }

    #[test]
    fn forward_by_hand() {
        let out = forward(&X, &[2.0, 1.0], &[0.5, -1.0], 0.0, &SHAPE);
        close(&out.mean, &[2.5, 2.0]);
        close(&out.variance, &[1.25, 4.0]);
        // Channel 0: 2 * (x - 2.5) / sqrt(1.25) + 0.5; channel 1: (x - 2) / 2 - 1.
        let s = 1.25f32.sqrt();
        let c0 = |v: f32| 2.0 * (v - 2.5) / s + 0.5;
        close(
            &out.output,
            &[c0(1.0), c0(2.0), -2.0, -2.0, c0(3.0), c0(4.0), 0.0, 0.0],
        );
    }

    #[test]
    fn normalise_with_given_statistics_by_hand() {
        // Channel 0 with mean 1 and variance 4 (std 2), gamma 2, beta 0: x - 1;
        // channel 1 with mean 0, variance 1, gamma 1, beta 3: x + 3.
        let out = normalise(
            &X,
            &[2.0, 1.0],
            &[0.0, 3.0],
            &[1.0, 0.0],
            &[4.0, 1.0],
            0.0,
            &SHAPE,
        );
        close(&out, &[0.0, 1.0, 3.0, 3.0, 2.0, 3.0, 7.0, 7.0]);
    }

    #[test]
    fn backward_by_hand() {
        // Channel 1 (values 0, 0, 4, 4; mean 2, std 2; xhat -1, -1, 1, 1), gamma 3, and
        // dy 1, 0, 0, 0: dbeta = 1, dgamma = -1, and
        // dx = 3 / 2 * (dy - 1 / 4 - xhat * (-1) / 4) = 1.5 * (dy - 0.25 + xhat / 4):
        // 1.5 * (1 - 0.25 - 0.25) = 0.75, 1.5 * (-0.5) = -0.75, 1.5 * 0 = 0, 0.
        // Channel 0 gets dy 0 everywhere: no gradient.
        let dy = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let g = backward(&X, &[1.0, 3.0], &[2.5, 2.0], &[1.25, 4.0], 0.0, &dy, &SHAPE);
        close(&g.beta, &[0.0, 1.0]);
        close(&g.gamma, &[0.0, -1.0]);
        close(&g.input, &[0.0, 0.0, 0.75, -0.75, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    #[should_panic(expected = "the input has 7 values, expected 8")]
    fn a_wrong_length_stops_with_the_lengths() {
        forward(&X[..7], &[1.0, 1.0], &[0.0, 0.0], 1e-5, &SHAPE);
    }
}
