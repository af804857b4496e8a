//! Hand-written CPU kernels behind burn's backend-extension mechanism.
//!
//! The networks' time goes almost all into their conv stages (5x5 valid convolution, or
//! 3x3 in the five-stage tower, ReLU, 2x2 max-pooling): 73.9 MFLOP of two-chan-class's forward pass, the FC layers well under 1%.
//! [`stage`] computes a whole stage in one pass, forward and backward: the forward pass with
//! [`direct`]'s AVX-512 or AVX2 micro-tiles that read the image itself, the backward pass
//! with [`winners`]' AVX2 walk over the pooling's winners (a quarter of the conv outputs at
//! most have a gradient); CPUs without AVX2 take im2col plus matrix products ([`conv`]) both
//! ways.
//! [`StageKernels`] plugs that into burn for the flex backend, with a backward pass of its
//! own under autodiff, so a model's `forward` and burn's optimisers see one ordinary
//! differentiable operation.
//!
//! Any other backend (wgpu, ndarray), or `SONARMATCH_REFERENCE_CONV=1`, keeps burn's own
//! `Conv2d`, `Relu` and `MaxPool2d`: [`conv_relu_pool`] chooses.

pub mod conv;
pub mod direct;
pub mod norm;
pub mod stage;
#[cfg(test)]
mod test_data;
pub mod winners;

use std::sync::Arc;

use burn::backend::{
    backend_extension, tensor::FloatTensor, AutodiffBackend, Backend, Flex, TensorMetadata,
};
use burn::nn::conv::Conv2d;
use burn::nn::PaddingConfig2d;
use burn::tensor::{DType, Device, Shape, Tensor, TensorData};
use burn_autodiff::{
    checkpoint::{base::Checkpointer, strategy::CheckpointStrategy},
    grads::Gradients,
    ops::{Backward, Ops, OpsKind},
    Autodiff,
};

use conv::ConvShape;
use stage::Argmax;

/// A conv stage, `pool2x2(relu(conv_valid(x, weight) + bias))`, as one backend operation.
#[backend_extension(Flex, Autodiff)]
pub trait StageKernels: Backend {
    /// `x: [n, c, h, w]`, `weight: [o, c, k, k]`, `bias: [o]` ->
    /// `[n, o, (h - k + 1) / 2, (w - k + 1) / 2]`.
    fn conv_relu_pool(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

/// The halves the autodiff wrapper calls on the inner backend: a forward pass that keeps the
/// pooling's argmax, and the backward pass that uses it.
pub trait StageGrad: Backend {
    /// The stage's output and which window position won each pooled value.
    fn stage_forward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, Arc<Argmax>);

    /// Gradients of input (when `input_grad`), weight and bias from the output gradient.
    fn stage_backward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        argmax: &Argmax,
        output_grad: FloatTensor<Self>,
        input_grad: bool,
    ) -> (
        Option<FloatTensor<Self>>,
        FloatTensor<Self>,
        FloatTensor<Self>,
    );
}

/// Batch normalisation with the batch's own statistics (training's arithmetic) as one
/// backend operation: [`norm`]'s passes instead of burn's reductions over copied maps.
#[backend_extension(Flex, Autodiff)]
pub trait NormKernels: Backend {
    /// `x: [n, c, h, w]`, `gamma`, `beta`: `[c]` -> the normalised map `[n, c, h, w]`, and
    /// the batch's mean and biased variance `[c]` each (untracked under autodiff).
    fn batch_norm_batch(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

/// Batch normalisation with given statistics (the running ones) outside training, where
/// no gradient is taken: flex only, so [`batch_norm`] sends it nothing from an autodiff
/// device.
#[backend_extension(Flex)]
pub trait NormInference: Backend {
    /// `x: [n, c, h, w]`, `gamma`, `beta`, `mean`, `variance`: `[c]` -> `[n, c, h, w]`.
    fn batch_norm_given(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
    ) -> FloatTensor<Self>;
}

/// The backward pass the autodiff wrapper of [`NormKernels`] calls on the inner backend.
pub trait NormGrad: Backend {
    /// Gradients of input, gamma and beta from the output gradient and the statistics
    /// the forward pass returned.
    fn batch_norm_batch_backward(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
        output_grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

/// The shape of a map to normalise, read from the tensor: `[n, c, h, w]` -> `n, c, h * w`
/// (missing axes read as 0, an empty map).
fn norm_shape(x: &FloatTensor<Flex>) -> (norm::NormShape, Vec<usize>) {
    let xs = x.shape();
    let dims: Vec<usize> = (0..xs.num_dims()).map(|i| xs[i]).collect();
    let dim = |i: usize| dims.get(i).copied().unwrap_or(0);
    let shape = norm::NormShape {
        batch: dim(0),
        channels: dim(1),
        plane: dims.iter().skip(2).product::<usize>() * usize::from(dims.len() > 2),
    };
    (shape, dims)
}

/// The shape of the stage, read from the tensors. [`conv_relu_pool`] only sends shapes and
/// dtypes here that [`fast_path`] accepted, so the fallback is never taken in practice; it
/// exists so a misuse gives a shape error from the kernels' checks, not undefined values.
fn shape_of(x: &FloatTensor<Flex>, weight: &FloatTensor<Flex>) -> ConvShape {
    let (xs, ws) = (x.shape(), weight.shape());
    let dim = |s: &Shape, i: usize| if s.num_dims() > i { s[i] } else { 0 };
    ConvShape {
        batch: dim(&xs, 0),
        channels: dim(&xs, 1),
        height: dim(&xs, 2),
        width: dim(&xs, 3),
        filters: dim(&ws, 0),
        kernel: dim(&ws, 2),
    }
}

/// The tensor's elements in row-major order, copied only when its layout is not already that.
fn contiguous(t: FloatTensor<Flex>) -> FloatTensor<Flex> {
    if t.as_slice::<f32>().is_some() {
        t
    } else {
        t.to_contiguous()
    }
}

fn values(t: &FloatTensor<Flex>) -> &[f32] {
    // An f32 tensor made contiguous always has a slice; anything else fails the kernels'
    // length checks with a message instead of being read wrongly.
    t.as_slice::<f32>().unwrap_or(&[])
}

fn flex_tensor(values: Vec<f32>, shape: Vec<usize>) -> FloatTensor<Flex> {
    FloatTensor::<Flex>::from_data(TensorData::new(values, Shape::from(shape)))
}

/// `[n, o, ph, pw]`: the stage's output shape.
fn pooled_shape(s: &ConvShape) -> Vec<usize> {
    vec![
        s.batch,
        s.filters,
        stage::pooled_height(s),
        stage::pooled_width(s),
    ]
}

impl StageKernels for Flex {
    fn conv_relu_pool(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        // Untracked: no backward pass will ask for the pooling's argmax.
        let s = shape_of(&x, &weight);
        let (x, weight, bias) = (contiguous(x), contiguous(weight), contiguous(bias));
        let y = stage::forward_values(values(&x), values(&weight), values(&bias), &s);
        flex_tensor(y, pooled_shape(&s))
    }
}

impl StageGrad for Flex {
    fn stage_forward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, Arc<Argmax>) {
        let s = shape_of(&x, &weight);
        let (x, weight, bias) = (contiguous(x), contiguous(weight), contiguous(bias));
        let (y, argmax) = stage::forward(values(&x), values(&weight), values(&bias), &s);
        (flex_tensor(y, pooled_shape(&s)), Arc::new(argmax))
    }

    fn stage_backward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        argmax: &Argmax,
        output_grad: FloatTensor<Self>,
        input_grad: bool,
    ) -> (
        Option<FloatTensor<Self>>,
        FloatTensor<Self>,
        FloatTensor<Self>,
    ) {
        let s = shape_of(&x, &weight);
        let (x, weight, dy) = (contiguous(x), contiguous(weight), contiguous(output_grad));
        let g = stage::backward(
            values(&x),
            values(&weight),
            argmax,
            values(&dy),
            &s,
            input_grad,
        );
        (
            g.input
                .map(|dx| flex_tensor(dx, vec![s.batch, s.channels, s.height, s.width])),
            flex_tensor(g.weight, vec![s.filters, s.channels, s.kernel, s.kernel]),
            flex_tensor(g.bias, vec![s.filters]),
        )
    }
}

impl<B: Backend + StageKernels + StageGrad, C: CheckpointStrategy> StageKernels for Autodiff<B, C> {
    fn conv_relu_pool(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct ConvReluPool;

        impl<B: Backend + StageGrad> Backward<B, 3> for ConvReluPool {
            // The input and weights as the forward pass saw them, and the pooling's argmax.
            type State = (FloatTensor<B>, FloatTensor<B>, Arc<Argmax>);

            fn backward(
                self,
                ops: Ops<Self::State, 3>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let [node_x, node_weight, node_bias] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (x, weight, argmax) = ops.state;
                let (dx, dw, db) = B::stage_backward(x, weight, &argmax, grad, node_x.is_some());
                if let (Some(node), Some(dx)) = (node_x, dx) {
                    grads.register::<B>(node.id, dx);
                }
                if let Some(node) = node_weight {
                    grads.register::<B>(node.id, dw);
                }
                if let Some(node) = node_bias {
                    grads.register::<B>(node.id, db);
                }
            }
        }

        let prep = ConvReluPool
            .prepare::<C>([x.node(), weight.node(), bias.node()])
            .compute_bound()
            .stateful();
        match prep {
            OpsKind::Tracked(prep) => {
                let (x, weight) = (x.into_primitive(), weight.into_primitive());
                let (out, argmax) =
                    B::stage_forward(x.clone(), weight.clone(), bias.into_primitive());
                prep.finish((x, weight, argmax), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::conv_relu_pool(
                x.into_primitive(),
                weight.into_primitive(),
                bias.into_primitive(),
            )),
        }
    }
}

impl NormKernels for Flex {
    fn batch_norm_batch(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let (s, dims) = norm_shape(&x);
        let (x, gamma, beta) = (contiguous(x), contiguous(gamma), contiguous(beta));
        let out = norm::forward(values(&x), values(&gamma), values(&beta), epsilon, &s);
        (
            flex_tensor(out.output, dims),
            flex_tensor(out.mean, vec![s.channels]),
            flex_tensor(out.variance, vec![s.channels]),
        )
    }
}

impl NormInference for Flex {
    fn batch_norm_given(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
    ) -> FloatTensor<Self> {
        let (s, dims) = norm_shape(&x);
        let [x, gamma, beta, mean, variance] = [x, gamma, beta, mean, variance].map(contiguous);
        let out = norm::normalise(
            values(&x),
            values(&gamma),
            values(&beta),
            values(&mean),
            values(&variance),
            epsilon,
            &s,
        );
        flex_tensor(out, dims)
    }
}

impl NormGrad for Flex {
    fn batch_norm_batch_backward(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
        output_grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let (s, dims) = norm_shape(&x);
        let (x, gamma, dy) = (contiguous(x), contiguous(gamma), contiguous(output_grad));
        let (mean, variance) = (contiguous(mean), contiguous(variance));
        let g = norm::backward(
            values(&x),
            values(&gamma),
            values(&mean),
            values(&variance),
            epsilon,
            values(&dy),
            &s,
        );
        (
            flex_tensor(g.input, dims),
            flex_tensor(g.gamma, vec![s.channels]),
            flex_tensor(g.beta, vec![s.channels]),
        )
    }
}

impl<B: Backend + NormKernels + NormGrad, C: CheckpointStrategy> NormKernels for Autodiff<B, C> {
    fn batch_norm_batch(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        #[derive(Debug)]
        struct BatchNormBatch;

        impl<B: Backend + NormGrad> Backward<B, 3> for BatchNormBatch {
            // The input and gamma as the forward pass saw them, its statistics, epsilon.
            type State = (
                FloatTensor<B>,
                FloatTensor<B>,
                FloatTensor<B>,
                FloatTensor<B>,
                f64,
            );

            fn backward(
                self,
                ops: Ops<Self::State, 3>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let [node_x, node_gamma, node_beta] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (x, gamma, mean, variance, epsilon) = ops.state;
                let (dx, dgamma, dbeta) =
                    B::batch_norm_batch_backward(x, gamma, mean, variance, epsilon, grad);
                for (node, g) in [(node_x, dx), (node_gamma, dgamma), (node_beta, dbeta)] {
                    if let Some(node) = node {
                        grads.register::<B>(node.id, g);
                    }
                }
            }
        }

        let prep = BatchNormBatch
            .prepare::<C>([x.node(), gamma.node(), beta.node()])
            .compute_bound()
            .stateful();
        let (out, mean, variance) = match prep {
            OpsKind::Tracked(prep) => {
                let (x, gamma) = (x.into_primitive(), gamma.into_primitive());
                let (out, mean, variance) =
                    B::batch_norm_batch(x.clone(), gamma.clone(), beta.into_primitive(), epsilon);
                let state = (x, gamma, mean.clone(), variance.clone(), epsilon);
                (prep.finish(state, out), mean, variance)
            }
            OpsKind::UnTracked(prep) => {
                let (out, mean, variance) = B::batch_norm_batch(
                    x.into_primitive(),
                    gamma.into_primitive(),
                    beta.into_primitive(),
                    epsilon,
                );
                (prep.finish(out), mean, variance)
            }
        };
        // The statistics feed the running averages only: detached, as burn's are.
        (out, Self::from_inner(mean), Self::from_inner(variance))
    }
}

/// Environment variable that sends every convolution through burn's own `Conv2d` instead
/// (set to `1`): the "before" of the benchmarks, and a cross-check when results look wrong.
pub const REFERENCE_CONV_ENV: &str = "SONARMATCH_REFERENCE_CONV";

fn reference_requested() -> bool {
    static REQUESTED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *REQUESTED.get_or_init(|| std::env::var(REFERENCE_CONV_ENV).is_ok_and(|v| v == "1"))
}

/// Whether tensors on `device` take the hand-written kernels.
pub fn is_fast(device: &Device) -> bool {
    !reference_requested() && device.clone().without_autodiff() == Device::flex()
}

/// Whether the fused kernel computes `pool2x2(relu(conv(x)))` exactly as burn would: flex,
/// f32, a square valid convolution of stride 1 (the caller checks the bias), and a conv output of at least 2x2.
fn fast_path(conv: &Conv2d, x: &Tensor<4>) -> bool {
    let [_, channels, height, width] = x.dims();
    let [_, weight_channels, kh, kw] = conv.weight.val().dims();
    conv.stride == [1, 1]
        && conv.dilation == [1, 1]
        && conv.groups == 1
        && matches!(conv.padding, PaddingConfig2d::Valid)
        && kh == kw
        && weight_channels == channels
        && height + 1 >= kh + stage::POOL
        && width + 1 >= kw + stage::POOL
        && x.dtype() == DType::F32
        && is_fast(&x.device())
}

/// A conv stage of the paper's networks: `[B, C, H, W]` -> `[B, O, (H - k + 1) / 2, (W - k + 1) / 2]`,
/// 2x2 max-pooling of the rectified valid convolution. One fused kernel on flex, burn's own
/// modules (`reference`) elsewhere.
pub fn conv_relu_pool(
    conv: &Conv2d,
    x: Tensor<4>,
    reference: impl FnOnce(Tensor<4>) -> Tensor<4>,
) -> Tensor<4> {
    let (Some(bias), true) = (conv.bias.as_ref(), fast_path(conv, &x)) else {
        return reference(x);
    };
    let out = <burn::backend::Dispatch as StageKernels>::conv_relu_pool(
        x.into_dispatch(),
        conv.weight.val().into_dispatch(),
        bias.val().into_dispatch(),
    );
    Tensor::from_dispatch(out)
}

/// Batch normalisation of `x: [B, C, H, W]` with the batch's own statistics, which come
/// back too (`[C]` each, detached): [`NormKernels`] on flex, burn's own
/// `batch_norm_train` elsewhere (and under `SONARMATCH_REFERENCE_CONV=1`).
pub fn batch_norm_train(
    x: Tensor<4>,
    gamma: Tensor<1>,
    beta: Tensor<1>,
    epsilon: f64,
) -> burn::tensor::module::BatchNormTrainOutput<4> {
    if !(is_fast(&x.device()) && x.dtype() == DType::F32) {
        return burn::tensor::module::batch_norm_train(x, gamma, beta, epsilon);
    }
    let (output, mean, variance) = <burn::backend::Dispatch as NormKernels>::batch_norm_batch(
        x.into_dispatch(),
        gamma.into_dispatch(),
        beta.into_dispatch(),
        epsilon,
    );
    burn::tensor::module::BatchNormTrainOutput {
        output: Tensor::from_dispatch(output),
        mean: Tensor::from_dispatch(mean),
        variance: Tensor::from_dispatch(variance),
    }
}

/// `norm`'s forward pass outside training: `x: [B, C, H, W]` normalised with its
/// running statistics, by [`NormInference`] on flex without autodiff, by burn's module
/// elsewhere.
pub fn batch_norm(norm: &burn::nn::BatchNorm, x: Tensor<4>) -> Tensor<4> {
    let device = x.device();
    if device.is_autodiff() || !is_fast(&device) || x.dtype() != DType::F32 {
        return norm.forward(x);
    }
    let out = <burn::backend::Dispatch as NormInference>::batch_norm_given(
        x.into_dispatch(),
        norm.gamma.val().into_dispatch(),
        norm.beta.val().into_dispatch(),
        norm.running_mean.value().to_device(&device).into_dispatch(),
        norm.running_var.value().to_device(&device).into_dispatch(),
        norm.epsilon,
    );
    Tensor::from_dispatch(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::conv::Conv2dConfig;
    use burn::nn::pool::MaxPool2dConfig;
    use burn::tensor::activation::relu;
    use burn::tensor::Distribution;

    fn close<const D: usize>(a: Tensor<D>, b: Tensor<D>, what: &str) {
        let a = a.into_data().try_to_vec::<f32>().expect("f32");
        let b = b.into_data().try_to_vec::<f32>().expect("f32");
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        let scale = b.iter().fold(1e-3f32, |m, v| m.max(v.abs()));
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!(
                (x - y).abs() <= 1e-4 * scale,
                "{what}[{i}]: {x} vs burn's {y}"
            );
        }
    }

    /// Inference (no autodiff: the untracked kernel, without the argmax) against burn's
    /// modules, at batch 1 and at a batch, on shapes that take the direct kernel.
    #[test]
    fn inference_agrees_with_burns_conv_relu_pool() {
        // (batch, channels, filters, side, kernel): the paper's 5x5 stages and the
        // five-stage tower's 3x3 ones (47 -> 45 -> 22 drops a row and a column; 4 -> 1).
        for (batch, channels, filters, side, k) in [
            (1, 2, 16, 96, 5),
            (3, 16, 32, 46, 5),
            (2, 32, 16, 8, 5),
            (2, 16, 32, 47, 3),
            (3, 64, 64, 4, 3),
        ] {
            let device = Device::flex();
            device.seed(9);
            let conv = Conv2dConfig::new([channels, filters], [k, k]).init(&device);
            let pool = MaxPool2dConfig::new([2, 2]).init();
            let x = Tensor::<4>::random(
                [batch, channels, side, side],
                Distribution::Default,
                &device,
            );
            let reference = |x: Tensor<4>| pool.forward(relu(conv.forward(x)));
            let ours = conv_relu_pool(&conv, x.clone(), reference);
            close(ours, reference(x), "inference");
        }
    }

    /// Forward and all three gradients against burn's Conv2d -> ReLU -> MaxPool2d: on an odd
    /// conv output (9x7, so pooling drops a row and a column), at batch 1 (where the matrix
    /// product itself is threaded), and on the first two stages of two-chan at full size.
    #[test]
    fn agrees_with_burns_conv_relu_pool_forward_and_backward() {
        // (batch, channels, filters, side, kernel), as above, with the five-stage tower's
        // 3x3 stages on an odd map (47) and on its last 4x4 map.
        for (batch, channels, filters, side, k) in [
            (3, 3, 4, 13, 5),
            (1, 3, 4, 13, 5),
            (2, 2, 16, 96, 5),
            (2, 16, 32, 46, 5),
            (2, 16, 32, 47, 3),
            (2, 64, 64, 4, 3),
        ] {
            let device = Device::flex().autodiff();
            device.seed(7);
            let conv = Conv2dConfig::new([channels, filters], [k, k]).init(&device);
            let pool = MaxPool2dConfig::new([2, 2]).init();
            let width = if side == 13 { 11 } else { side };
            let x = Tensor::<4>::random(
                [batch, channels, side, width],
                Distribution::Default,
                &device,
            )
            .require_grad();
            let out = [batch, filters, (side - (k - 1)) / 2, (width - (k - 1)) / 2];
            let r = Tensor::<4>::random(out, Distribution::Default, &device);

            let reference = |x: Tensor<4>| pool.forward(relu(conv.forward(x)));
            let ours = conv_relu_pool(&conv, x.clone(), reference);
            let theirs = reference(x.clone());
            close(ours.clone(), theirs.clone(), "forward");

            let grads_ours = (ours * r.clone()).sum().backward();
            let grads_theirs = (theirs * r).sum().backward();
            let grad = |t: &Tensor<4>, g| t.grad(g).expect("a gradient");
            close(
                grad(&x, &grads_ours),
                grad(&x, &grads_theirs),
                "input gradient",
            );
            let w = conv.weight.val();
            close(
                grad(&w, &grads_ours),
                grad(&w, &grads_theirs),
                "weight gradient",
            );
            let b = conv.bias.as_ref().expect("bias").val();
            let bias_grad = |g| {
                b.grad(g)
                    .expect("a bias gradient")
                    .reshape([1, 1, 1, filters])
            };
            close(
                bias_grad(&grads_ours),
                bias_grad(&grads_theirs),
                "bias gradient",
            );
        }
    }

    /// The batch normalisation against burn's `batch_norm_train`: output, statistics and
    /// the three gradients, on an odd little map, on the first stage's maps at batch 2, and
    /// on a 1x1 plane.
    #[test]
    fn batch_norm_agrees_with_burns_forward_and_backward() {
        for (batch, channels, side) in [(3, 4, 5), (2, 32, 46), (4, 2, 1)] {
            let device = Device::flex().autodiff();
            device.seed(5);
            let shape = [batch, channels, side, side];
            let x =
                Tensor::<4>::random(shape, Distribution::Normal(1.0, 2.0), &device).require_grad();
            let gamma = Tensor::<1>::random([channels], Distribution::Uniform(0.5, 1.5), &device)
                .require_grad();
            let beta =
                Tensor::<1>::random([channels], Distribution::Default, &device).require_grad();
            let r = Tensor::<4>::random(shape, Distribution::Default, &device);

            let ours = batch_norm_train(x.clone(), gamma.clone(), beta.clone(), 1e-5);
            let theirs = burn::tensor::module::batch_norm_train(
                x.clone(),
                gamma.clone(),
                beta.clone(),
                1e-5,
            );
            close(ours.output.clone(), theirs.output.clone(), "output");
            close(ours.mean, theirs.mean, "mean");
            close(ours.variance, theirs.variance, "variance");

            let grads_ours = (ours.output * r.clone()).sum().backward();
            let grads_theirs = (theirs.output * r).sum().backward();
            let grad = |t: &Tensor<4>, g| t.grad(g).expect("a gradient");
            close(
                grad(&x, &grads_ours),
                grad(&x, &grads_theirs),
                "input gradient",
            );
            for (t, what) in [(&gamma, "gamma gradient"), (&beta, "beta gradient")] {
                close(
                    t.grad(&grads_ours).expect("ours"),
                    t.grad(&grads_theirs).expect("theirs"),
                    what,
                );
            }
        }
    }

    /// Inference with running statistics: the kernel against burn's `BatchNorm::forward`
    /// off autodiff, with gamma, beta and the running statistics all away from their
    /// initial 1s and 0s.
    #[test]
    fn batch_norm_inference_agrees_with_burns_module() {
        use burn::module::{Param, RunningState};
        let device = Device::flex();
        device.seed(6);
        let channels = 5;
        let mut norm = burn::nn::BatchNormConfig::new(channels).init(&device);
        let random = |low: f64, high: f64| {
            Tensor::<1>::random([channels], Distribution::Uniform(low, high), &device)
        };
        norm.gamma = Param::from_tensor(random(0.5, 2.0));
        norm.beta = Param::from_tensor(random(-1.0, 1.0));
        norm.running_mean = RunningState::new(random(-3.0, 3.0));
        norm.running_var = RunningState::new(random(0.1, 4.0));
        let x = Tensor::<4>::random([3, channels, 7, 6], Distribution::Normal(0.5, 2.0), &device);
        close(batch_norm(&norm, x.clone()), norm.forward(x), "inference");
    }
}
