//! The paper's four matching networks (section III-B), as one burn module.
//!
//! Shared conventions, as the paper and PROTOCOL.md fix them: 'valid' 5x5 convolutions,
//! 2x2 max-pooling with stride 2, ReLU after every layer but an output, dropout 0.5 after
//! every hidden fully connected layer. A 96x96 input shrinks 96 -conv-> 92 -pool-> 46 -conv->
//! 42 -pool-> 21 -conv-> 17 -pool-> 8 -conv-> 4 -pool-> 2, so the last feature map is 2x2.
//! Options not in the paper change some of this for the two-channel networks: the
//! central-surround streams ([`Input`]) and a tower of five 3x3 stages ([`Stages`]).
//!
//! `forward` returns the output layer's *pre-activation* values (logits); the softmax or
//! sigmoid the paper puts at the output is applied by [`MatchNet::match_probability`] and,
//! fused with the loss for numerical stability, by the training loss.
//!
//! A fifth network, not in the paper, is its future work: `siamese-descriptor`, the siamese
//! branch alone with an L2-normalised output, trained with the contrastive loss so that one
//! descriptor a patch (see [`MatchNet::embed`]) can be searched by distance. Its `forward`
//! returns the distance of the two descriptors instead of logits.

use burn::module::{Param, RunningState};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{
    BatchNorm, BatchNormConfig, Dropout, DropoutConfig, Initializer, Linear, LinearConfig, Relu,
};
use burn::prelude::*;
use burn::tensor::activation::{sigmoid, softmax};

use sonarmatch_core::Method;

use crate::{Error, Result};

/// Side of the input patches.
pub const INPUT_SIZE: usize = sonarmatch_core::PATCH_SIZE;
/// Side of every convolution kernel.
pub const KERNEL: usize = 5;
/// Side (and stride) of every max-pooling window.
pub const POOL: usize = 2;
/// Side of the feature map after the four conv+pool stages (see the module docs), and
/// after a central-surround stream's three on 48x48 ([`Input::CentralSurround`]).
pub const FINAL_MAP: usize = 2;
/// The paper's dropout probability.
pub const DROPOUT: f64 = 0.5;

/// Checks a dropout probability: in [0, 1) (burn's dropout layer panics outside it).
///
/// # Errors
/// Naming the value.
pub fn check_dropout(p: f64) -> Result<()> {
    if (0.0..1.0).contains(&p) {
        Ok(())
    } else {
        Err(Error::Config(format!("dropout must be in [0, 1), got {p}")))
    }
}

/// The widest [`ModelConfig::width`] accepted: eight times the paper's filters already
/// takes about 55 times its convolution arithmetic (64 times in every stage but the first).
pub const MAX_WIDTH: usize = 8;

/// Checks a width multiplier: 1 (the paper's networks) to [`MAX_WIDTH`].
///
/// # Errors
/// Naming the value.
pub fn check_width(width: usize) -> Result<()> {
    if (1..=MAX_WIDTH).contains(&width) {
        Ok(())
    } else {
        Err(Error::Config(format!(
            "width must be 1 to {MAX_WIDTH} (times the paper's filters), got {width}"
        )))
    }
}

/// `filters` with each stage's count multiplied by `width`.
fn widened<const N: usize>(filters: [usize; N], width: usize) -> [usize; N] {
    filters.map(|f| f * width)
}

/// What a two-channel network's conv layers see of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Input {
    /// The two whole 96x96 patches as two channels: the paper's networks.
    #[default]
    Whole,
    /// Two streams of two channels each (Zagoruyko and Komodakis's central-surround
    /// two-stream network): the central 48x48 of both patches at full resolution, and both
    /// whole patches averaged 2x2 down to 48x48, each through a tower of three conv stages
    /// ([`STREAM_FILTERS`]: 48 -conv-> 44 -pool-> 22 -conv-> 18 -pool-> 9 -conv-> 5 -pool->
    /// 2), their features concatenated for the FC layers. About a third of the whole
    /// input's convolution arithmetic. Two-channel networks only: a siamese branch sees one
    /// patch, and its descriptor would change meaning.
    CentralSurround,
}

/// Filters of each central-surround stream's conv stages ([`Input::CentralSurround`]).
pub const STREAM_FILTERS: [usize; 3] = [16, 32, 32];

impl Input {
    /// Every input, the default first.
    pub const ALL: [Input; 2] = [Input::Whole, Input::CentralSurround];

    /// The `train --input` name.
    pub fn name(self) -> &'static str {
        match self {
            Input::Whole => "whole",
            Input::CentralSurround => "central-surround",
        }
    }
}

/// Checks that `architecture` can read `input`: the central-surround streams are for the
/// two-channel networks.
///
/// # Errors
/// Naming both.
pub fn check_input(architecture: Architecture, input: Input) -> Result<()> {
    match (input, architecture) {
        (Input::Whole, _)
        | (Input::CentralSurround, Architecture::TwoChanClass | Architecture::TwoChanScore) => {
            Ok(())
        }
        (
            Input::CentralSurround,
            Architecture::SiameseClass
            | Architecture::SiameseScore
            | Architecture::SiameseDescriptor,
        ) => Err(Error::Config(format!(
            "input {}: only the two-channel networks have it (two-chan-class, \
             two-chan-score); {architecture} sees each patch through its own branch",
            input.name()
        ))),
    }
}

/// The central half of `x: [B, C, H, W]` in both directions, `[B, C, H / 2, W / 2]`:
/// the central-surround network's fovea, at full resolution.
fn fovea(x: Tensor<4>) -> Tensor<4> {
    let [_, _, h, w] = x.dims();
    x.narrow(2, h / 4, h / 2).narrow(3, w / 4, w / 2)
}

/// `x: [B, C, H, W]` (even sides) as the means of its 2x2 blocks, `[B, C, H / 2, W / 2]`:
/// the central-surround network's surround, the whole patch at half resolution.
fn surround(x: Tensor<4>) -> Tensor<4> {
    let [b, c, h, w] = x.dims();
    x.reshape([b, c, h / 2, 2, w / 2, 2])
        .mean_dim(5)
        .mean_dim(3)
        .reshape([b, c, h / 2, w / 2])
}
/// How deep a two-channel network's conv tower is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stages {
    /// Four stages of 5x5 convolutions ([`TWO_CHAN_FILTERS`]): the paper's networks.
    #[default]
    #[serde(rename = "four-5x5")]
    Four5x5,
    /// Five stages of 3x3 convolutions ([`DEEP_FILTERS`], the widths growing to 64): 96
    /// -conv-> 94 -pool-> 47 -conv-> 45 -pool-> 22 -conv-> 20 -pool-> 10 -conv-> 8 -pool->
    /// 4 -conv-> 2 -pool-> 1, so the FC layers read 64 features as the paper's do. A
    /// deeper tower of smaller kernels (as VGG's), each stage still one fused
    /// conv-ReLU-pool kernel; about 60% of the paper tower's multiply-adds. Two-channel
    /// networks on the whole patches only. With batch normalisation the last stage
    /// normalises a 1x1 map, its statistics a channel from the batch's items alone.
    #[serde(rename = "five-3x3")]
    Five3x3,
}

/// Filters of the five-stage tower's conv stages ([`Stages::Five3x3`]).
pub const DEEP_FILTERS: [usize; 5] = [16, 32, 64, 64, 64];
/// Side of the five-stage tower's kernels.
pub const DEEP_KERNEL: usize = 3;

impl Stages {
    /// Every tower, the default first.
    pub const ALL: [Stages; 2] = [Stages::Four5x5, Stages::Five3x3];

    /// The `train --stages` name.
    pub fn name(self) -> &'static str {
        match self {
            Stages::Four5x5 => "four-5x5",
            Stages::Five3x3 => "five-3x3",
        }
    }
}

/// Checks that a network of `architecture` reading `input` can have the tower `stages`:
/// the five-stage tower is for the two-channel networks on the whole patches.
///
/// # Errors
/// Naming them.
pub fn check_stages(architecture: Architecture, input: Input, stages: Stages) -> Result<()> {
    match (stages, architecture, input) {
        (Stages::Four5x5, _, _)
        | (
            Stages::Five3x3,
            Architecture::TwoChanClass | Architecture::TwoChanScore,
            Input::Whole,
        ) => Ok(()),
        (Stages::Five3x3, _, Input::CentralSurround) => Err(Error::Config(format!(
            "stages {}: the central-surround streams have three stages of their own; use it \
             with input whole",
            stages.name()
        ))),
        (
            Stages::Five3x3,
            Architecture::SiameseClass
            | Architecture::SiameseScore
            | Architecture::SiameseDescriptor,
            Input::Whole,
        ) => Err(Error::Config(format!(
            "stages {}: only the two-channel networks have it (two-chan-class, \
             two-chan-score); {architecture}'s branch keeps the paper's tower",
            stages.name()
        ))),
    }
}

/// What a siamese classifier's FC layers read of its two branch outputs `fa, fb` (each
/// [`BRANCH_FEATURES`] wide); either way [`BRANCH_FEATURES`] times two numbers, so fc1 has
/// the same shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairFeatures {
    /// `[fa, fb]`, concatenated: the paper's networks. fc1 sees which patch came first.
    #[default]
    Concat,
    /// `[|fa - fb|, fa * fb]` (element-wise): the same for `(a, b)` and `(b, a)` by
    /// construction, and each feature's difference and product, which fc1 reads directly
    /// instead of having to learn to subtract two halves of its input. Why that might matter:
    /// docs/results/ablations.md, "The siamese classifiers with their swaps batched
    /// together". Not in the paper; the siamese classifiers only.
    DiffProduct,
}

impl PairFeatures {
    /// Every choice, the default first.
    pub const ALL: [PairFeatures; 2] = [PairFeatures::Concat, PairFeatures::DiffProduct];

    /// The `train --pair-features` name.
    pub fn name(self) -> &'static str {
        match self {
            PairFeatures::Concat => "concat",
            PairFeatures::DiffProduct => "diff-product",
        }
    }

    /// `fa, fb: [B, F]` -> fc1's input `[B, 2F]`.
    fn combine(self, fa: Tensor<2>, fb: Tensor<2>) -> Tensor<2> {
        match self {
            PairFeatures::Concat => Tensor::cat(vec![fa, fb], 1),
            PairFeatures::DiffProduct => {
                let diff = (fa.clone() - fb.clone()).abs();
                Tensor::cat(vec![diff, fa * fb], 1)
            }
        }
    }
}

/// Checks that `architecture` can combine its branch outputs as `features`: only the
/// siamese classifiers have a branch output pair for FC layers (the two-channel networks
/// see the pair as channels, the descriptor network compares its descriptors' distance).
///
/// # Errors
/// Naming both.
pub fn check_pair_features(architecture: Architecture, features: PairFeatures) -> Result<()> {
    match (features, architecture) {
        (PairFeatures::Concat, _)
        | (PairFeatures::DiffProduct, Architecture::SiameseClass | Architecture::SiameseScore) => {
            Ok(())
        }
        (
            PairFeatures::DiffProduct,
            Architecture::TwoChanClass
            | Architecture::TwoChanScore
            | Architecture::SiameseDescriptor,
        ) => Err(Error::Config(format!(
            "pair features {}: only the siamese classifiers have it (siamese-class, \
             siamese-score); {architecture} has no pair of branch outputs for FC layers",
            features.name()
        ))),
    }
}

/// The contrastive loss's margin: non-matching descriptors are pushed at least this far
/// apart (unit descriptors are at most 2 apart), matching ones together.
pub const CONTRASTIVE_MARGIN: f32 = 1.0;
/// How steeply [`distance_to_probability`] falls around half the margin.
pub const DISTANCE_SHARPNESS: f32 = 8.0;
/// Added under the square roots of norms and distances, so that their gradients stay
/// finite for a zero vector and for two equal descriptors.
pub(crate) const NORM_EPSILON: f32 = 1e-12;

/// A descriptor distance `d` in [0, 2] as a match probability in (0, 1):
/// `sigmoid(DISTANCE_SHARPNESS * (CONTRASTIVE_MARGIN / 2 - d))`, one half at half the
/// margin, where the contrastive loss puts the boundary between matches (pulled to 0) and
/// non-matches (pushed past the margin). Monotone, so AUC and ROC are those of `-d`; the
/// scale only makes the usual 0.5 threshold mean "closer than half the margin".
pub fn distance_to_probability(d: f32) -> f32 {
    distance_to_probability_at(d, DEFAULT_DECISION_DISTANCE)
}

/// Where a descriptor network calls a pair a match when its run chose no distance of its
/// own (runs of before [`crate::run_dir::DECISION_FILE`], runs stopped before their end):
/// half the margin, the boundary the contrastive loss aims at.
pub const DEFAULT_DECISION_DISTANCE: f32 = CONTRASTIVE_MARGIN / 2.0;

/// [`distance_to_probability`] with its one half at `decision` instead of half the margin:
/// `sigmoid(DISTANCE_SHARPNESS * (decision - d))`.
pub fn distance_to_probability_at(d: f32, decision: f32) -> f32 {
    1.0 / (1.0 + (-DISTANCE_SHARPNESS * (decision - d)).exp())
}

/// Which of the four networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Architecture {
    /// Two patches as two channels, softmax over {no match, match}, cross-entropy.
    TwoChanClass,
    /// Two patches as two channels, one sigmoid score, binary cross-entropy.
    TwoChanScore,
    /// Shared branch per patch, concatenated, softmax over {no match, match}.
    SiameseClass,
    /// Shared branch per patch, concatenated, one sigmoid score.
    SiameseScore,
    /// The siamese branch alone, L2-normalised, contrastive loss on the descriptors'
    /// distance (not in the paper: its future work).
    SiameseDescriptor,
}

/// What the output layer means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Head {
    /// Two logits, softmax, categorical cross-entropy; the match probability is element 1.
    Class,
    /// One logit, sigmoid, binary cross-entropy.
    Score,
    /// The Euclidean distance of two unit descriptors, contrastive loss with margin
    /// [`CONTRASTIVE_MARGIN`]; the match probability is [`distance_to_probability_at`] the
    /// run's decision distance ([`crate::run_dir::Decision`]).
    Distance,
}

impl Head {
    /// Width of the output layer.
    pub fn outputs(self) -> usize {
        match self {
            Head::Class => 2,
            Head::Score | Head::Distance => 1,
        }
    }
}

/// How the weights start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// burn's defaults, the same as PyTorch's: Kaiming uniform weights with a = sqrt(5)
    /// and uniform biases in +-1/sqrt(fan_in).
    #[default]
    Default,
    /// Glorot (Xavier) uniform weights and zero biases: what Keras did in 2017, when the
    /// paper was written.
    Glorot,
    /// He (Kaiming) uniform weights for ReLU, variance 2 / fan_in, and zero biases. The
    /// default's variance is 1 / (3 fan_in): after ReLU each layer keeps a sixth of the
    /// signal's second moment, so six weight layers leave the output to the biases and
    /// the network starts near a constant (the siamese plateau); He's keeps it level.
    He,
    /// He for the two siamese classifiers (`siamese-class`, `siamese-score`), burn's
    /// default for the others: what the demo trains with. At its budget (2 epochs of
    /// 2,500 pairs) the default left the siamese classifiers constant on 2 seeds of 3 and
    /// He cured all three, while He made the two-channel networks constant on 2 seeds of 3
    /// and cost the descriptor network (BENCHMARKS.md, the demo's initialisations).
    SiameseHe,
}

/// He uniform: bound gain * sqrt(3 / fan_in) with gain sqrt(2), so variance 2 / fan_in.
const HE: Initializer = Initializer::KaimingUniform {
    gain: std::f64::consts::SQRT_2,
    fan_out_only: false,
};

/// How one layer's weights are drawn: what an [`Init`] comes to for one architecture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Draw {
    Burn,
    Glorot,
    He,
}

impl Draw {
    /// The weights' initializer, `None` for burn's own weights and biases; the others start
    /// their biases at zero.
    fn initializer(self) -> Option<Initializer> {
        match self {
            Draw::Burn => None,
            Draw::Glorot => Some(Initializer::XavierUniform { gain: 1.0 }),
            Draw::He => Some(HE),
        }
    }

    fn conv(
        self,
        channels_in: usize,
        channels_out: usize,
        kernel: usize,
        device: &Device,
    ) -> Conv2d {
        let config = Conv2dConfig::new([channels_in, channels_out], [kernel, kernel]);
        match self.initializer() {
            None => config.init(device),
            Some(initializer) => {
                let mut conv = config.with_initializer(initializer).init(device);
                conv.bias = Some(Param::from_tensor(Tensor::zeros([channels_out], device)));
                conv
            }
        }
    }

    fn linear(self, inputs: usize, outputs: usize, device: &Device) -> Linear {
        let config = LinearConfig::new(inputs, outputs);
        match self.initializer() {
            None => config.init(device),
            Some(initializer) => {
                let mut linear = config.with_initializer(initializer).init(device);
                linear.bias = Some(Param::from_tensor(Tensor::zeros([outputs], device)));
                linear
            }
        }
    }
}

impl Init {
    /// Every initialisation.
    pub const ALL: [Init; 4] = [Init::Default, Init::Glorot, Init::He, Init::SiameseHe];

    /// How `architecture`'s layers are drawn under this initialisation.
    fn draw(self, architecture: Architecture) -> Draw {
        match (self, architecture) {
            (Init::Default, _) => Draw::Burn,
            (Init::Glorot, _) => Draw::Glorot,
            (Init::He, _) => Draw::He,
            (Init::SiameseHe, Architecture::SiameseClass | Architecture::SiameseScore) => Draw::He,
            (
                Init::SiameseHe,
                Architecture::TwoChanClass
                | Architecture::TwoChanScore
                | Architecture::SiameseDescriptor,
            ) => Draw::Burn,
        }
    }

    /// The `--init` name.
    pub fn name(self) -> &'static str {
        match self {
            Init::Default => "default",
            Init::Glorot => "glorot",
            Init::He => "he",
            Init::SiameseHe => "siamese-he",
        }
    }
}

impl std::str::FromStr for Init {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Init::ALL
            .into_iter()
            .find(|i| i.name() == s)
            .ok_or_else(|| {
                Error::Config(format!(
                    "unknown initialisation {s:?} (expected default, glorot, he or siamese-he)"
                ))
            })
    }
}

impl Architecture {
    /// All five: the paper's four in its order, then the descriptor network.
    pub const ALL: [Architecture; 5] = [
        Architecture::TwoChanClass,
        Architecture::TwoChanScore,
        Architecture::SiameseClass,
        Architecture::SiameseScore,
        Architecture::SiameseDescriptor,
    ];

    /// The registry's method.
    pub fn method(self) -> Method {
        match self {
            Architecture::TwoChanClass => Method::TwoChanClass,
            Architecture::TwoChanScore => Method::TwoChanScore,
            Architecture::SiameseClass => Method::SiameseClass,
            Architecture::SiameseScore => Method::SiameseScore,
            Architecture::SiameseDescriptor => Method::SiameseDescriptor,
        }
    }

    /// The network behind a registry method, if it is one.
    pub fn from_method(method: Method) -> Option<Architecture> {
        Self::ALL.into_iter().find(|a| a.method() == method)
    }

    /// The name used on the command line and in reports (the registry's).
    pub fn name(self) -> &'static str {
        self.method().name()
    }

    /// The output layer's kind.
    pub fn head(self) -> Head {
        match self {
            Architecture::TwoChanClass | Architecture::SiameseClass => Head::Class,
            Architecture::TwoChanScore | Architecture::SiameseScore => Head::Score,
            Architecture::SiameseDescriptor => Head::Distance,
        }
    }

    /// Width of the descriptor [`MatchNet::embed`] gives, or `None` for a network that
    /// sees both patches at once (the two-channel ones) and so has none.
    pub fn descriptor_dim(self) -> Option<usize> {
        match self {
            Architecture::TwoChanClass | Architecture::TwoChanScore => None,
            Architecture::SiameseClass
            | Architecture::SiameseScore
            | Architecture::SiameseDescriptor => Some(BRANCH_FEATURES),
        }
    }
}

impl std::fmt::Display for Architecture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Architecture {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Architecture::ALL
            .iter()
            .copied()
            .find(|a| a.name() == s)
            .ok_or_else(|| Error::UnknownArchitecture(s.to_string()))
    }
}

/// A 'valid' convolution (5x5, or 3x3 in [`Stages::Five3x3`]) followed by ReLU and 2x2
/// max-pooling, and, where the network
/// asks for it ([`ModelConfig::batch_norm`]), batch normalisation of the pooled maps.
///
/// The normalisation comes after the pooling, not between convolution and ReLU as usual,
/// so that the stage's first three operations stay one fused kernel
/// ([`crate::kernels::conv_relu_pool`]); normalised activations feed the next stage either way.
#[derive(Module, Debug)]
pub struct ConvStage {
    conv: Conv2d,
    pool: MaxPool2d,
    activation: Relu,
    norm: Option<BatchNorm>,
}

impl ConvStage {
    fn new(
        channels_in: usize,
        channels_out: usize,
        kernel: usize,
        batch_norm: bool,
        init: Draw,
        device: &Device,
    ) -> ConvStage {
        ConvStage {
            conv: init.conv(channels_in, channels_out, kernel, device),
            pool: MaxPool2dConfig::new([POOL, POOL]).init(),
            activation: Relu::new(),
            norm: batch_norm.then(|| BatchNormConfig::new(channels_out).init(device)),
        }
    }

    /// The convolution (for the ONNX export).
    pub(crate) fn conv(&self) -> &Conv2d {
        &self.conv
    }

    /// The batch normalisation after the pooling, if any (for the ONNX export).
    pub(crate) fn norm(&self) -> Option<&BatchNorm> {
        self.norm.as_ref()
    }

    /// Convolution, ReLU and pooling: `[B, C_in, H, W]` -> `[B, C_out, (H - 4) / 2, (W - 4) / 2]`.
    fn pooled(&self, x: Tensor<4>) -> Tensor<4> {
        crate::kernels::conv_relu_pool(&self.conv, x, |x| {
            self.pool
                .forward(self.activation.forward(self.conv.forward(x)))
        })
    }

    /// `[B, C_in, H, W]` -> `[B, C_out, (H - 4) / 2, (W - 4) / 2]`.
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = self.pooled(x);
        match &self.norm {
            // Training normalises with the batch's statistics (and updates the running
            // ones); validation, inference and the export with the running ones.
            Some(norm) if x.device().is_autodiff() && norm.training.is_enabled() => {
                normalise_training(norm, x)
            }
            Some(norm) => crate::kernels::batch_norm(norm, x),
            None => x,
        }
    }

    /// [`ConvStage::forward`] with training's arithmetic on any device: the pooled maps
    /// normalised with the batch's own statistics, which come back too (mean and biased
    /// variance a channel, `[C_out]` each, as burn's running statistics average them);
    /// `None` for a stage without normalisation.
    fn forward_batch_statistics(
        &self,
        x: Tensor<4>,
    ) -> (Tensor<4>, Option<(Tensor<1>, Tensor<1>)>) {
        let x = self.pooled(x);
        match &self.norm {
            Some(norm) => {
                let out = crate::kernels::batch_norm_train(
                    x,
                    norm.gamma.val(),
                    norm.beta.val(),
                    norm.epsilon,
                );
                (out.output, Some((out.mean, out.variance)))
            }
            None => (x, None),
        }
    }
}

/// burn's `BatchNorm::forward` in training mode with the normalisation itself in
/// [`crate::kernels::batch_norm_train`]: the module's forward pass cannot be given another
/// kernel, so its running-statistics update (momentum-weighted, the biased variance) is
/// repeated here, as burn-nn 0.22.1 writes it.
fn normalise_training(norm: &BatchNorm, x: Tensor<4>) -> Tensor<4> {
    let device = x.device();
    let out = crate::kernels::batch_norm_train(x, norm.gamma.val(), norm.beta.val(), norm.epsilon);
    let update = |running: &burn::module::RunningState<Tensor<1>>, batch: Tensor<1>| {
        let value = running
            .value_sync()
            .to_device(&device)
            .mul_scalar(1.0 - norm.momentum)
            .add(batch.detach().mul_scalar(norm.momentum));
        running.update(value.detach());
    };
    update(&norm.running_mean, out.mean);
    update(&norm.running_var, out.variance);
    out.output
}

/// Conv stages and a flatten: `[B, C, 96, 96]` through four stages, or `[B, C, 48, 48]`
/// through three (a central-surround stream), -> `[B, last * 2 * 2]`.
#[derive(Module, Debug)]
pub struct ConvTower {
    stages: Vec<ConvStage>,
}

impl ConvTower {
    /// A tower of `kernel` x `kernel` convolutions with `filters[i]` filters in stage `i`,
    /// reading `channels_in` channels.
    fn new(
        channels_in: usize,
        filters: &[usize],
        kernel: usize,
        build: Build,
        device: &Device,
    ) -> ConvTower {
        let mut stages = Vec::with_capacity(filters.len());
        let mut channels = channels_in;
        for &f in filters {
            stages.push(ConvStage::new(
                channels,
                f,
                kernel,
                build.batch_norm,
                build.init,
                device,
            ));
            channels = f;
        }
        ConvTower { stages }
    }

    /// The stages, first to last (for the ONNX export).
    pub(crate) fn stages(&self) -> &[ConvStage] {
        &self.stages
    }

    /// `[B, C, 96, 96]` (four stages) or `[B, C, 48, 48]` (three) -> `[B, F * 2 * 2]`
    /// with F the last stage's filters.
    fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        let x = self.stages.iter().fold(x, |x, stage| stage.forward(x));
        x.flatten(1, 3)
    }

    /// The batch statistics of `x: [B, C, H, W]` at each normalised stage, first to last
    /// (the stages normalising with them, as in training).
    fn batch_statistics(&self, x: Tensor<4>) -> Vec<(Tensor<1>, Tensor<1>)> {
        let mut found = Vec::new();
        let mut x = x;
        for stage in &self.stages {
            let (out, batch) = stage.forward_batch_statistics(x);
            found.extend(batch);
            x = out;
        }
        found
    }

    /// Adds the batch statistics of `x: [B, C, 96, 96]` at each normalised stage to
    /// `stats`, as one batch.
    fn add_batch_statistics(&self, x: Tensor<4>, stats: &mut BatchStatistics) -> Result<()> {
        let items = x.dims()[0];
        stats.add(self.batch_statistics(x), items)
    }

    /// Replaces each normalised stage's running statistics by the means of `stats`'
    /// batches.
    fn set_batch_statistics(&mut self, stats: &BatchStatistics) -> Result<()> {
        let mut means = stats.means()?.into_iter();
        self.take_batch_statistics(&mut means)?;
        match means.next() {
            Some(_) => Err(BatchStatistics::misfit()),
            None => Ok(()),
        }
    }

    /// Replaces each normalised stage's running statistics by the next of `means`
    /// (a mean and a variance a stage), leaving the rest for another tower.
    fn take_batch_statistics(
        &mut self,
        means: &mut impl Iterator<Item = (Tensor<1>, Tensor<1>)>,
    ) -> Result<()> {
        for stage in &mut self.stages {
            if let Some(norm) = &mut stage.norm {
                let (mean, variance) = means.next().ok_or_else(BatchStatistics::misfit)?;
                // Another width, or another network's tower with as many stages.
                if mean.dims() != norm.gamma.dims() || variance.dims() != norm.gamma.dims() {
                    return Err(BatchStatistics::misfit());
                }
                norm.running_mean = RunningState::new(mean);
                norm.running_var = RunningState::new(variance);
            }
        }
        Ok(())
    }
}

/// Per-channel batch statistics of a network's normalised conv stages, summed over the
/// batches seen ([`MatchNet::add_batch_statistics`]), each batch weighing its number of
/// items (so a short last batch counts for what it holds): what replaces the running
/// statistics of weights they were not gathered under ([`MatchNet::with_batch_statistics`]),
/// as stochastic weight averaging recomputes them for its averaged weights.
#[derive(Debug, Default)]
pub struct BatchStatistics {
    /// For each normalised stage, first to last: the sums of the batches' means and of
    /// their variances times the batches' sizes, `[C]` each.
    sums: Vec<(Tensor<1>, Tensor<1>)>,
    batches: usize,
    items: usize,
}

impl BatchStatistics {
    /// Batches added so far.
    pub fn batches(&self) -> usize {
        self.batches
    }

    /// Adds one batch of `items` items' statistics (a mean and a variance a stage).
    fn add(&mut self, batch: Vec<(Tensor<1>, Tensor<1>)>, items: usize) -> Result<()> {
        if self.batches > 0 && batch.len() != self.sums.len() {
            return Err(BatchStatistics::misfit());
        }
        let weight = items as f64;
        let batch = batch
            .into_iter()
            .map(|(m, v)| (m.mul_scalar(weight), v.mul_scalar(weight)));
        if self.batches == 0 {
            self.sums = batch.collect();
        } else {
            let sums = std::mem::take(&mut self.sums);
            self.sums = sums
                .into_iter()
                .zip(batch)
                .map(|((m, v), (bm, bv))| (m + bm, v + bv))
                .collect();
        }
        self.batches += 1;
        self.items += items;
        Ok(())
    }

    /// The mean a stage of the batches' means and of their variances, each batch
    /// weighing its size.
    fn means(&self) -> Result<Vec<(Tensor<1>, Tensor<1>)>> {
        if self.items == 0 {
            return Err(Error::Config(
                "no batch was seen to recompute the normalisation's statistics from".into(),
            ));
        }
        let n = self.items as f64;
        Ok(self
            .sums
            .iter()
            .map(|(m, v)| (m.clone().div_scalar(n), v.clone().div_scalar(n)))
            .collect())
    }

    fn misfit() -> Error {
        Error::Config("the batch statistics do not fit this network's normalised stages".into())
    }
}

/// A fully connected layer with ReLU and dropout: a hidden FC layer of the paper.
#[derive(Module, Debug)]
pub struct HiddenFc {
    linear: Linear,
    activation: Relu,
    dropout: Dropout,
}

impl HiddenFc {
    fn new(inputs: usize, outputs: usize, dropout: f64, init: Draw, device: &Device) -> HiddenFc {
        HiddenFc {
            linear: init.linear(inputs, outputs, device),
            activation: Relu::new(),
            dropout: DropoutConfig::new(dropout).init(),
        }
    }

    /// The linear layer (for the ONNX export; ReLU follows it, dropout is inference's
    /// identity).
    pub(crate) fn linear(&self) -> &Linear {
        &self.linear
    }

    /// `[B, inputs]` -> `[B, outputs]`.
    fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.dropout
            .forward(self.activation.forward(self.linear.forward(x)))
    }
}

/// Conv16-MP-Conv32-MP-Conv32-MP-Conv16-MP-FC64-FC32-FC(2|1) on the two patches stacked as
/// two channels; or, reading [`Input::CentralSurround`], two streams of
/// Conv16-MP-Conv32-MP-Conv32-MP (the fovea's `tower`, the `surround`'s) into the same FC
/// layers; or, with [`Stages::Five3x3`], five 3x3 stages Conv16-Conv32-Conv64-Conv64-Conv64
/// (each followed by max-pooling) into them.
#[derive(Module, Debug)]
pub struct TwoChannel {
    tower: ConvTower,
    surround: Option<ConvTower>,
    fc1: HiddenFc,
    fc2: HiddenFc,
    output: Linear,
}

/// Filters of the two-channel network's conv stages.
pub const TWO_CHAN_FILTERS: [usize; 4] = [16, 32, 32, 16];
/// Widths of its hidden FC layers.
pub const TWO_CHAN_FC: [usize; 2] = [64, 32];

impl TwoChannel {
    fn new(head: Head, build: Build, device: &Device) -> TwoChannel {
        let (dropout, init) = (build.dropout, build.init);
        let (tower, surround, flat) = match (build.input, build.stages) {
            (Input::Whole, Stages::Four5x5) => {
                let filters = widened(TWO_CHAN_FILTERS, build.width);
                let tower = ConvTower::new(2, &filters, KERNEL, build, device);
                (tower, None, filters[3] * FINAL_MAP * FINAL_MAP)
            }
            // A 1x1 final map (see `Stages::Five3x3`).
            (Input::Whole, Stages::Five3x3) => {
                let filters = widened(DEEP_FILTERS, build.width);
                let tower = ConvTower::new(2, &filters, DEEP_KERNEL, build, device);
                (tower, None, filters[4])
            }
            // `check_stages` refuses five stages here; the streams keep their three.
            (Input::CentralSurround, _) => {
                let filters = widened(STREAM_FILTERS, build.width);
                let fovea = ConvTower::new(2, &filters, KERNEL, build, device);
                let surround = ConvTower::new(2, &filters, KERNEL, build, device);
                (
                    fovea,
                    Some(surround),
                    2 * filters[2] * FINAL_MAP * FINAL_MAP,
                )
            }
        };
        TwoChannel {
            tower,
            surround,
            fc1: HiddenFc::new(flat, TWO_CHAN_FC[0], dropout, init, device),
            fc2: HiddenFc::new(TWO_CHAN_FC[0], TWO_CHAN_FC[1], dropout, init, device),
            output: init.linear(TWO_CHAN_FC[1], head.outputs(), device),
        }
    }

    // The layers, for the ONNX export.
    pub(crate) fn tower(&self) -> &ConvTower {
        &self.tower
    }
    pub(crate) fn fc1(&self) -> &HiddenFc {
        &self.fc1
    }
    pub(crate) fn fc2(&self) -> &HiddenFc {
        &self.fc2
    }
    pub(crate) fn output(&self) -> &Linear {
        &self.output
    }
    /// The surround's stream of a central-surround network (whose `tower` is the fovea's).
    pub(crate) fn surround(&self) -> Option<&ConvTower> {
        self.surround.as_ref()
    }

    /// Each tower with what it reads of `x: [B, 2, 96, 96]` (the pair as two channels), in
    /// the one order the features and the batch statistics follow: the whole pair for
    /// the one tower, or the fovea `[B, 2, 48, 48]` for `tower` and then the surround for
    /// `surround`.
    fn streams(&self, x: Tensor<4>) -> Vec<(&ConvTower, Tensor<4>)> {
        match &self.surround {
            None => vec![(&self.tower, x)],
            Some(stream) => vec![(&self.tower, fovea(x.clone())), (stream, surround(x))],
        }
    }

    /// `x: [B, 2, 96, 96]` -> the FC layers' input `[B, flat]`: the tower's features, or
    /// the fovea's and the surround's side by side.
    fn features(&self, x: Tensor<4>) -> Tensor<2> {
        // One tower's features come out of the concatenation as they went in (a [B, 64]
        // copy beside the convolutions).
        let parts = self
            .streams(x)
            .into_iter()
            .map(|(tower, x)| tower.forward(x))
            .collect();
        Tensor::cat(parts, 1)
    }

    /// `a, b: [B, 1, 96, 96]` -> logits `[B, 2|1]`.
    fn forward(&self, a: Tensor<4>, b: Tensor<4>) -> Tensor<2> {
        let x = self.features(Tensor::cat(vec![a, b], 1));
        self.output.forward(self.fc2.forward(self.fc1.forward(x)))
    }

    /// Adds the batch statistics of `x: [B, 2, 96, 96]` at every normalised stage of its
    /// towers (the fovea's, then the surround's) to `stats`, as one batch.
    fn add_batch_statistics(&self, x: Tensor<4>, stats: &mut BatchStatistics) -> Result<()> {
        let items = x.dims()[0];
        let found = self
            .streams(x)
            .into_iter()
            .flat_map(|(tower, x)| tower.batch_statistics(x))
            .collect();
        stats.add(found, items)
    }

    /// [`ConvTower::set_batch_statistics`] for each tower, in
    /// [`TwoChannel::add_batch_statistics`]' order.
    fn set_batch_statistics(&mut self, stats: &BatchStatistics) -> Result<()> {
        let mut means = stats.means()?.into_iter();
        self.tower.take_batch_statistics(&mut means)?;
        if let Some(stream) = &mut self.surround {
            stream.take_batch_statistics(&mut means)?;
        }
        match means.next() {
            Some(_) => Err(BatchStatistics::misfit()),
            None => Ok(()),
        }
    }
}

/// One siamese branch: Conv16-MP-Conv32-MP-Conv64-MP-Conv32-MP-FC96-FC96, sigmoid output.
///
/// The second FC96 is the branch's output layer (the paper: "the output activation is
/// sigmoid"), so it gets no ReLU and no dropout; the first FC96 is hidden and gets both.
#[derive(Module, Debug)]
pub struct Branch {
    tower: ConvTower,
    fc1: HiddenFc,
    output: Linear,
}

/// Filters of the siamese branch's conv stages.
pub const BRANCH_FILTERS: [usize; 4] = [16, 32, 64, 32];
/// Width of the branch's FC layers and of its output feature vector.
pub const BRANCH_FEATURES: usize = 96;
/// Width of the decision network's hidden FC layer.
pub const DECISION_HIDDEN: usize = 64;

impl Branch {
    fn new(build: Build, device: &Device) -> Branch {
        let filters = widened(BRANCH_FILTERS, build.width);
        let flat = filters[3] * FINAL_MAP * FINAL_MAP;
        Branch {
            tower: ConvTower::new(1, &filters, KERNEL, build, device),
            fc1: HiddenFc::new(flat, BRANCH_FEATURES, build.dropout, build.init, device),
            output: build.init.linear(BRANCH_FEATURES, BRANCH_FEATURES, device),
        }
    }

    // The layers, for the ONNX export.
    pub(crate) fn tower(&self) -> &ConvTower {
        &self.tower
    }
    pub(crate) fn fc1(&self) -> &HiddenFc {
        &self.fc1
    }
    pub(crate) fn output(&self) -> &Linear {
        &self.output
    }

    /// `[B, 1, 96, 96]` -> the output layer's values `[B, 96]`, before the sigmoid.
    fn pre_activation(&self, x: Tensor<4>) -> Tensor<2> {
        self.output.forward(self.fc1.forward(self.tower.forward(x)))
    }

    /// `[B, 1, 96, 96]` -> features `[B, 96]` in (0, 1).
    fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        sigmoid(self.pre_activation(x))
    }
}

/// `[B, D]` -> the rows scaled to unit length (a zero row stays zero).
fn l2_normalise(x: Tensor<2>) -> Tensor<2> {
    let norm = (x.clone() * x.clone())
        .sum_dim(1)
        .add_scalar(NORM_EPSILON)
        .sqrt();
    x / norm
}

/// Euclidean distances of the rows of `a` and `b`, `[B, D]` -> `[B, 1]`.
fn row_distance(a: Tensor<2>, b: Tensor<2>) -> Tensor<2> {
    let diff = a - b;
    (diff.clone() * diff)
        .sum_dim(1)
        .add_scalar(NORM_EPSILON)
        .sqrt()
}

/// The siamese branch as a descriptor: Conv16-MP-Conv32-MP-Conv64-MP-Conv32-MP-FC96-FC96,
/// the last layer linear and L2-normalised (no sigmoid: a unit vector uses the whole sphere).
#[derive(Module, Debug)]
pub struct Descriptor {
    branch: Branch,
}

impl Descriptor {
    fn new(build: Build, device: &Device) -> Descriptor {
        Descriptor {
            branch: Branch::new(build, device),
        }
    }

    /// The branch (for the ONNX export).
    pub(crate) fn branch(&self) -> &Branch {
        &self.branch
    }

    /// `[B, 1, 96, 96]` -> unit descriptors `[B, 96]`.
    fn embed(&self, x: Tensor<4>) -> Tensor<2> {
        l2_normalise(self.branch.pre_activation(x))
    }

    /// `a, b: [B, 1, 96, 96]` -> descriptor distances `[B, 1]` in [0, 2].
    fn forward(&self, a: Tensor<4>, b: Tensor<4>) -> Tensor<2> {
        // One pass over 2B patches, as in [`Siamese::forward`].
        let batch = a.dims()[0];
        let d = self.embed(Tensor::cat(vec![a, b], 0));
        row_distance(d.clone().narrow(0, 0, batch), d.narrow(0, batch, batch))
    }

    /// [`MatchNet::forward_both_orders`]: the distance is symmetric, so the swapped rows
    /// repeat the given ones.
    fn forward_both_orders(&self, a: Tensor<4>, b: Tensor<4>) -> Tensor<2> {
        let d = self.forward(a, b);
        Tensor::cat(vec![d.clone(), d], 0)
    }
}

/// Two weight-shared branches, concatenated (192) into FC64-FC(2|1).
#[derive(Module, Debug)]
pub struct Siamese {
    branch: Branch,
    fc1: HiddenFc,
    output: Linear,
    /// Not a parameter (nor in model.bpk: config.json's model.pair_features says it): how
    /// fc1's input is made of the two branch outputs.
    #[module(skip)]
    pair_features: PairFeatures,
}

impl Siamese {
    fn new(head: Head, build: Build, device: &Device) -> Siamese {
        let (dropout, init) = (build.dropout, build.init);
        Siamese {
            branch: Branch::new(build, device),
            fc1: HiddenFc::new(2 * BRANCH_FEATURES, DECISION_HIDDEN, dropout, init, device),
            output: init.linear(DECISION_HIDDEN, head.outputs(), device),
            pair_features: build.pair_features,
        }
    }

    /// How fc1's input is made of the two branch outputs.
    pub(crate) fn pair_features(&self) -> PairFeatures {
        self.pair_features
    }

    // The layers, for the ONNX export.
    pub(crate) fn branch(&self) -> &Branch {
        &self.branch
    }
    pub(crate) fn fc1(&self) -> &HiddenFc {
        &self.fc1
    }
    pub(crate) fn output(&self) -> &Linear {
        &self.output
    }

    /// `a, b: [B, 1, 96, 96]` -> logits `[B, 2|1]`.
    fn forward(&self, a: Tensor<4>, b: Tensor<4>) -> Tensor<2> {
        // Both patches go through the one branch in a single batch of 2B, so the shared
        // weights are shared by construction and the convolutions run on bigger batches.
        let batch = a.dims()[0];
        let features = self.branch.forward(Tensor::cat(vec![a, b], 0));
        let fa = features.clone().narrow(0, 0, batch);
        let fb = features.narrow(0, batch, batch);
        let x = self.pair_features().combine(fa, fb);
        self.output.forward(self.fc1.forward(x))
    }

    /// [`MatchNet::forward_both_orders`]: each patch through the branch once, its
    /// features fed to the decision layers in both orders.
    fn forward_both_orders(&self, a: Tensor<4>, b: Tensor<4>) -> Tensor<2> {
        let batch = a.dims()[0];
        let features = self.branch.forward(Tensor::cat(vec![a, b], 0));
        let fa = features.clone().narrow(0, 0, batch);
        let fb = features.narrow(0, batch, batch);
        let features = self.pair_features();
        let x = Tensor::cat(
            vec![
                features.combine(fa.clone(), fb.clone()),
                features.combine(fb, fa),
            ],
            0,
        );
        self.output.forward(self.fc1.forward(x))
    }
}

/// One of the four networks. One variant per architecture; the class and score variants of
/// a family share their module type and differ in the output width.
#[derive(Module, Debug)]
pub enum MatchNet {
    TwoChanClass(TwoChannel),
    TwoChanScore(TwoChannel),
    SiameseClass(Siamese),
    SiameseScore(Siamese),
    SiameseDescriptor(Descriptor),
}

/// Builds a [`MatchNet`].
#[derive(Config, Debug, PartialEq)]
pub struct ModelConfig {
    /// Which network.
    pub architecture: Architecture,
    /// Dropout probability after every hidden FC layer.
    #[config(default = 0.5)]
    pub dropout: f64,
    /// How the weights start (runs saved before this option existed read as `Default`).
    #[config(default = "Init::Default")]
    pub init: Init,
    /// Every conv stage's filters times this (1, the paper's networks, to [`MAX_WIDTH`]);
    /// the FC layers keep their widths, so a descriptor keeps its 96 dimensions. Runs
    /// saved before this option existed read as 1.
    #[config(default = 1)]
    pub width: usize,
    /// Batch normalisation after every conv stage's pooling (not in the paper; runs saved
    /// before this option existed read as without).
    #[config(default = false)]
    pub batch_norm: bool,
    /// What a two-channel network's conv layers see (runs saved before this option
    /// existed read as the whole patches).
    #[config(default = "Input::Whole")]
    pub input: Input,
    /// A two-channel network's conv tower (runs saved before this option existed read
    /// as the paper's four stages of 5x5). Only the two-channel networks on the whole
    /// patches build [`Stages::Five3x3`]; the others keep their towers whatever this says,
    /// which is why training and loading refuse that combination ([`check_stages`]).
    #[config(default = "Stages::Four5x5")]
    pub stages: Stages,
    /// What a siamese classifier's FC layers read of its two branch outputs (runs saved
    /// before this option existed read as the paper's concatenation). Only the siamese
    /// classifiers build [`PairFeatures::DiffProduct`]; training and loading refuse it on
    /// the other networks ([`check_pair_features`]).
    #[config(default = "PairFeatures::Concat")]
    pub pair_features: PairFeatures,
}

impl ModelConfig {
    /// A run's saved `"model"` object with the fields added since runs were first saved
    /// filled in as those runs trained: burn's initialisation, width 1, no batch
    /// normalisation, the whole patches, the paper's four conv stages, the branch outputs
    /// concatenated. burn's `Config` derive gives serde no defaults, so without this a
    /// run saved before a field existed would not load or resume.
    pub fn with_saved_defaults(saved: &serde_json::Value) -> serde_json::Value {
        let mut value = saved.clone();
        if let serde_json::Value::Object(fields) = &mut value {
            let defaults = [
                ("init", serde_json::to_value(Init::Default).ok()),
                ("width", Some(serde_json::Value::from(1))),
                ("batch_norm", Some(serde_json::Value::from(false))),
                ("input", serde_json::to_value(Input::Whole).ok()),
                ("stages", serde_json::to_value(Stages::Four5x5).ok()),
                (
                    "pair_features",
                    serde_json::to_value(PairFeatures::Concat).ok(),
                ),
            ];
            for (key, default) in defaults {
                if let (false, Some(default)) = (fields.contains_key(key), default) {
                    fields.insert(key.into(), default);
                }
            }
        }
        value
    }
}

/// What every layer of one network is built with: [`ModelConfig`]'s settings, the
/// initialisation resolved for its architecture.
#[derive(Debug, Clone, Copy)]
struct Build {
    init: Draw,
    dropout: f64,
    width: usize,
    batch_norm: bool,
    input: Input,
    stages: Stages,
    pair_features: PairFeatures,
}

impl ModelConfig {
    /// A freshly initialised network on `device`, its weights drawn as `init` says.
    pub fn init(&self, device: &Device) -> MatchNet {
        let head = self.architecture.head();
        let b = Build {
            init: self.init.draw(self.architecture),
            dropout: self.dropout,
            width: self.width,
            batch_norm: self.batch_norm,
            input: self.input,
            stages: self.stages,
            pair_features: self.pair_features,
        };
        match self.architecture {
            Architecture::TwoChanClass => MatchNet::TwoChanClass(TwoChannel::new(head, b, device)),
            Architecture::TwoChanScore => MatchNet::TwoChanScore(TwoChannel::new(head, b, device)),
            Architecture::SiameseClass => MatchNet::SiameseClass(Siamese::new(head, b, device)),
            Architecture::SiameseScore => MatchNet::SiameseScore(Siamese::new(head, b, device)),
            Architecture::SiameseDescriptor => {
                MatchNet::SiameseDescriptor(Descriptor::new(b, device))
            }
        }
    }
}

impl MatchNet {
    /// Which architecture this is.
    pub fn architecture(&self) -> Architecture {
        match self {
            MatchNet::TwoChanClass(_) => Architecture::TwoChanClass,
            MatchNet::TwoChanScore(_) => Architecture::TwoChanScore,
            MatchNet::SiameseClass(_) => Architecture::SiameseClass,
            MatchNet::SiameseScore(_) => Architecture::SiameseScore,
            MatchNet::SiameseDescriptor(_) => Architecture::SiameseDescriptor,
        }
    }

    /// How a siamese classifier's fc1 reads its branch outputs; the concatenation for the
    /// networks without such a head (which [`check_pair_features`] holds them to).
    pub fn pair_features(&self) -> PairFeatures {
        match self {
            MatchNet::SiameseClass(n) | MatchNet::SiameseScore(n) => n.pair_features(),
            MatchNet::TwoChanClass(_)
            | MatchNet::TwoChanScore(_)
            | MatchNet::SiameseDescriptor(_) => PairFeatures::Concat,
        }
    }

    /// `a, b: [B, 1, 96, 96]` (grey values in [0, 1]) -> output-layer logits `[B, 2]` (class)
    /// or `[B, 1]` (score), before the softmax / sigmoid; for the descriptor network the
    /// descriptors' distances `[B, 1]`.
    pub fn forward(&self, a: Tensor<4>, b: Tensor<4>) -> Tensor<2> {
        match self {
            MatchNet::TwoChanClass(net) | MatchNet::TwoChanScore(net) => net.forward(a, b),
            MatchNet::SiameseClass(net) | MatchNet::SiameseScore(net) => net.forward(a, b),
            MatchNet::SiameseDescriptor(net) => net.forward(a, b),
        }
    }

    /// `a, b: [B, 1, 96, 96]` -> `forward`'s output for the pairs as given and then swapped,
    /// `[2B, 2|1]`: rows `B..2B` are `forward(b, a)`. The same values as
    /// `forward(cat(a, b), cat(b, a))` (dropout masks aside), at half the branch work for
    /// the siamese networks, which pass each patch through their branch once for both
    /// orders (training with [`crate::training::SwapBatching::Together`]).
    pub fn forward_both_orders(&self, a: Tensor<4>, b: Tensor<4>) -> Tensor<2> {
        match self {
            MatchNet::TwoChanClass(net) | MatchNet::TwoChanScore(net) => net.forward(
                Tensor::cat(vec![a.clone(), b.clone()], 0),
                Tensor::cat(vec![b, a], 0),
            ),
            MatchNet::SiameseClass(net) | MatchNet::SiameseScore(net) => {
                net.forward_both_orders(a, b)
            }
            MatchNet::SiameseDescriptor(net) => net.forward_both_orders(a, b),
        }
    }

    /// `forward`'s output `[B, 2|1]` -> match probability `[B]`: softmax's element 1, the
    /// sigmoid, or [`distance_to_probability`] of the distance.
    pub fn match_probability(&self, logits: Tensor<2>) -> Tensor<1> {
        self.match_probability_at(logits, DEFAULT_DECISION_DISTANCE)
    }

    /// [`MatchNet::match_probability`] with the descriptor network's one half at distance
    /// `decision` ([`distance_to_probability_at`]); the other heads do not use it.
    pub fn match_probability_at(&self, logits: Tensor<2>, decision: f32) -> Tensor<1> {
        match self.architecture().head() {
            Head::Class => softmax(logits, 1).narrow(1, 1, 1).flatten(0, 1),
            Head::Score => sigmoid(logits).flatten(0, 1),
            Head::Distance => sigmoid(
                logits
                    .neg()
                    .add_scalar(decision)
                    .mul_scalar(DISTANCE_SHARPNESS),
            )
            .flatten(0, 1),
        }
    }

    /// Adds the batch statistics of the pairs `a, b: [B, 1, 96, 96]` at every normalised
    /// conv stage to `stats`, each stage normalising with them as in training: the tower
    /// sees what it sees in `forward`, both patches as two channels (two-channel networks;
    /// their fovea and surround for the central-surround towers, in that order) or as one
    /// batch of `2B` (the siamese branch). Nothing is added for a network without
    /// normalisation but the batch's count.
    pub fn add_batch_statistics(
        &self,
        a: Tensor<4>,
        b: Tensor<4>,
        stats: &mut BatchStatistics,
    ) -> Result<()> {
        match self {
            MatchNet::TwoChanClass(net) | MatchNet::TwoChanScore(net) => {
                net.add_batch_statistics(Tensor::cat(vec![a, b], 1), stats)
            }
            MatchNet::SiameseClass(net) | MatchNet::SiameseScore(net) => net
                .branch
                .tower
                .add_batch_statistics(Tensor::cat(vec![a, b], 0), stats),
            MatchNet::SiameseDescriptor(net) => net
                .branch
                .tower
                .add_batch_statistics(Tensor::cat(vec![a, b], 0), stats),
        }
    }

    /// [`MatchNet::add_batch_statistics`] for the pairs `a, b` and their swaps, as
    /// [`MatchNet::forward_both_orders`] computes them (training with swaps batched
    /// together): the two-channel tower sees both orders, the siamese branch each patch
    /// once.
    pub fn add_batch_statistics_both_orders(
        &self,
        a: Tensor<4>,
        b: Tensor<4>,
        stats: &mut BatchStatistics,
    ) -> Result<()> {
        match self {
            MatchNet::TwoChanClass(_) | MatchNet::TwoChanScore(_) => self.add_batch_statistics(
                Tensor::cat(vec![a.clone(), b.clone()], 0),
                Tensor::cat(vec![b, a], 0),
                stats,
            ),
            MatchNet::SiameseClass(_)
            | MatchNet::SiameseScore(_)
            | MatchNet::SiameseDescriptor(_) => self.add_batch_statistics(a, b, stats),
        }
    }

    /// This network with every normalised stage's running statistics replaced by the means
    /// of `stats`' batches (gathered under these weights by
    /// [`MatchNet::add_batch_statistics`]); an error if no batch was added or the
    /// statistics are another network's.
    pub fn with_batch_statistics(mut self, stats: &BatchStatistics) -> Result<MatchNet> {
        match &mut self {
            MatchNet::TwoChanClass(net) | MatchNet::TwoChanScore(net) => {
                net.set_batch_statistics(stats)?
            }
            MatchNet::SiameseClass(net) | MatchNet::SiameseScore(net) => {
                net.branch.tower.set_batch_statistics(stats)?
            }
            MatchNet::SiameseDescriptor(net) => net.branch.tower.set_batch_statistics(stats)?,
        }
        Ok(self)
    }

    /// `x: [B, 1, 96, 96]` -> one unit descriptor a patch `[B, 96]`: the descriptor
    /// network's output, or a siamese network's branch features (its sigmoid outputs,
    /// L2-normalised). `None` for the two-channel networks, which see both patches at once
    /// and have no per-patch descriptor.
    pub fn embed(&self, x: Tensor<4>) -> Option<Tensor<2>> {
        match self {
            MatchNet::TwoChanClass(_) | MatchNet::TwoChanScore(_) => None,
            MatchNet::SiameseClass(net) | MatchNet::SiameseScore(net) => {
                Some(l2_normalise(net.branch.forward(x)))
            }
            MatchNet::SiameseDescriptor(net) => Some(net.embed(x)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Module;

    fn params(architecture: Architecture) -> usize {
        ModelConfig::new(architecture)
            .init(&Device::flex())
            .num_params()
    }

    /// Parameters of a 5x5 conv layer: weights plus one bias per filter.
    fn conv(cin: usize, cout: usize) -> usize {
        cin * cout * 25 + cout
    }

    /// Parameters of an FC layer.
    fn fc(inputs: usize, outputs: usize) -> usize {
        inputs * outputs + outputs
    }

    #[test]
    fn two_channel_parameter_counts() {
        // Conv(2->16) 2*16*25+16 = 816, Conv(16->32) 16*32*25+32 = 12832,
        // Conv(32->32) 32*32*25+32 = 25632, Conv(32->16) 32*16*25+16 = 12816;
        // flatten 16*2*2 = 64; FC64 64*64+64 = 4160; FC32 64*32+32 = 2080.
        // Shared body: 816+12832+25632+12816+4160+2080 = 58336.
        assert_eq!(
            conv(2, 16) + conv(16, 32) + conv(32, 32) + conv(32, 16) + fc(64, 64) + fc(64, 32),
            58336
        );
        // Class head FC2: 32*2+2 = 66 -> 58402. Score head FC1: 32*1+1 = 33 -> 58369.
        assert_eq!(params(Architecture::TwoChanClass), 58402);
        assert_eq!(params(Architecture::TwoChanScore), 58369);
    }

    #[test]
    fn siamese_parameter_counts() {
        // Branch: Conv(1->16) 1*16*25+16 = 416, Conv(16->32) 12832, Conv(32->64)
        // 32*64*25+64 = 51264, Conv(64->32) 64*32*25+32 = 51232; flatten 32*2*2 = 128;
        // FC96 128*96+96 = 12384; FC96 96*96+96 = 9312. Branch total 137440, counted once
        // because both inputs share it.
        assert_eq!(
            conv(1, 16) + conv(16, 32) + conv(32, 64) + conv(64, 32) + fc(128, 96) + fc(96, 96),
            137440
        );
        // Decision: FC64 192*64+64 = 12352; FC2 64*2+2 = 130, or FC1 64+1 = 65.
        // Class: 137440+12352+130 = 149922. Score: 137440+12352+65 = 149857.
        assert_eq!(params(Architecture::SiameseClass), 149922);
        assert_eq!(params(Architecture::SiameseScore), 149857);
    }

    #[test]
    fn width_multiplies_the_conv_filters_only() {
        // Width 2: Conv(2->32) 2*32*25+32 = 1632, Conv(32->64) 32*64*25+64 = 51264,
        // Conv(64->64) 64*64*25+64 = 102464, Conv(64->32) 64*32*25+32 = 51232; flatten
        // 32*2*2 = 128; FC64 128*64+64 = 8256; FC32 2080; class FC2 66.
        // 1632+51264+102464+51232+8256+2080+66 = 216994.
        let net = ModelConfig::new(Architecture::TwoChanClass)
            .with_width(2)
            .init(&Device::flex());
        assert_eq!(net.num_params(), 216994);
        // The descriptor keeps its 96 dimensions: Conv(1->32) 832, Conv(32->64) 51264,
        // Conv(64->128) 64*128*25+128 = 204928, Conv(128->64) 128*64*25+64 = 204864;
        // flatten 64*4 = 256; FC96 256*96+96 = 24672; FC96 9312. Total 495872.
        let net = ModelConfig::new(Architecture::SiameseDescriptor)
            .with_width(2)
            .init(&Device::flex());
        assert_eq!(net.num_params(), 495872);
        let x = Tensor::<4>::zeros([3, 1, INPUT_SIZE, INPUT_SIZE], &Device::flex());
        let embedded = net.embed(x).map(|d| d.dims());
        assert_eq!(embedded, Some([3, BRANCH_FEATURES]));
    }

    /// Training mode's normalisation through the kernel leaves the module as burn's own
    /// forward pass would: the same output and the same running statistics, twice over
    /// (the second update starts from the first's).
    #[test]
    fn training_normalisation_updates_the_running_statistics_as_burn_does() {
        let device = Device::flex().autodiff();
        device.seed(4);
        let theirs = BatchNormConfig::new(3).init(&device);
        let ours = theirs.clone();
        for step in 0..2 {
            let x = Tensor::<4>::random(
                [2, 3, 4, 4],
                burn::tensor::Distribution::Normal(step as f64, 3.0),
                &device,
            );
            let a = normalise_training(&ours, x.clone()).into_data();
            let b = theirs.forward(x).into_data();
            a.assert_approx_eq::<f32>(&b, burn::tensor::Tolerance::absolute(1e-5));
            for (o, t) in [
                (&ours.running_mean, &theirs.running_mean),
                (&ours.running_var, &theirs.running_var),
            ] {
                o.value().into_data().assert_approx_eq::<f32>(
                    &t.value().into_data(),
                    burn::tensor::Tolerance::absolute(1e-5),
                );
            }
        }
    }

    #[test]
    fn central_surround_has_two_three_stage_streams() {
        // Each stream: Conv(2->16) 816, Conv(16->32) 12832, Conv(32->32) 25632 = 39280, so
        // 78560 for two; flatten 2 * 32 * 2 * 2 = 256; FC64 256*64+64 = 16448; FC32 2080;
        // class FC2 66. 78560+16448+2080+66 = 97154.
        assert_eq!(
            2 * (conv(2, 16) + conv(16, 32) + conv(32, 32)) + fc(256, 64) + fc(64, 32) + fc(32, 2),
            97154
        );
        let device = Device::flex();
        let net = ModelConfig::new(Architecture::TwoChanClass)
            .with_input(Input::CentralSurround)
            .init(&device);
        assert_eq!(net.num_params(), 97154);
        let x = Tensor::<4>::zeros([3, 1, INPUT_SIZE, INPUT_SIZE], &device);
        assert_eq!(net.forward(x.clone(), x).dims(), [3, 2]);
    }

    #[test]
    fn fovea_and_surround_are_the_centre_and_the_2x2_means() {
        // x[r][c] = 96 r + c on one 96x96 plane.
        let values: Vec<f32> = (0..96 * 96).map(|i| i as f32).collect();
        let x = Tensor::<4>::from_data(TensorData::new(values, [1, 1, 96, 96]), &Device::flex());
        let at = |t: &Tensor<4>, r: usize, c: usize| -> f32 {
            t.clone()
                .narrow(2, r, 1)
                .narrow(3, c, 1)
                .into_data()
                .iter::<f32>()
                .next()
                .unwrap_or(f32::NAN)
        };
        let f = fovea(x.clone());
        assert_eq!(f.dims(), [1, 1, 48, 48]);
        // Rows and columns 24 to 71: (0, 0) is 96 * 24 + 24 = 2328, (47, 47) 96 * 71 + 71
        // = 6887.
        assert_eq!(at(&f, 0, 0), 2328.0);
        assert_eq!(at(&f, 47, 47), 6887.0);
        let s = surround(x);
        assert_eq!(s.dims(), [1, 1, 48, 48]);
        // The mean of (2i, 2j), (2i, 2j+1), (2i+1, 2j), (2i+1, 2j+1) is
        // 96 (2i + 0.5) + 2j + 0.5 = 192 i + 2 j + 48.5: 48.5 at (0, 0), 244.5 at (1, 2).
        assert_eq!(at(&s, 0, 0), 48.5);
        assert_eq!(at(&s, 1, 2), 244.5);
    }

    #[test]
    fn the_five_stage_tower_has_five_3x3_stages_down_to_one_pixel() {
        // 3x3 convs: Conv(2->16) 2*16*9+16 = 304, Conv(16->32) 4640, Conv(32->64) 18496,
        // Conv(64->64) 36928 twice = 97296; flatten 64 * 1 * 1 = 64; FC64 4160; FC32 2080;
        // class FC2 66. 97296 + 4160 + 2080 + 66 = 103602.
        let device = Device::flex();
        let net = ModelConfig::new(Architecture::TwoChanClass)
            .with_stages(Stages::Five3x3)
            .init(&device);
        assert_eq!(net.num_params(), 103602);
        let x = Tensor::<4>::zeros([3, 1, INPUT_SIZE, INPUT_SIZE], &device);
        assert_eq!(net.forward(x.clone(), x).dims(), [3, 2]);
    }

    #[test]
    fn towers_are_saved_by_their_names() {
        for t in Stages::ALL {
            let saved = serde_json::to_value(t).ok();
            assert_eq!(saved, Some(serde_json::Value::from(t.name())));
            assert_eq!(saved.and_then(|v| serde_json::from_value(v).ok()), Some(t));
        }
    }

    #[test]
    fn only_the_two_channel_networks_on_whole_patches_have_five_stages() {
        for a in Architecture::ALL {
            assert!(check_stages(a, Input::Whole, Stages::Four5x5).is_ok());
            assert!(check_stages(a, Input::CentralSurround, Stages::Four5x5).is_ok());
            let two_channel = matches!(a, Architecture::TwoChanClass | Architecture::TwoChanScore);
            let err = check_stages(a, Input::Whole, Stages::Five3x3).err();
            assert_eq!(err.is_none(), two_channel, "{a}");
            if let Some(e) = err {
                assert!(e.to_string().contains(a.name()), "{e}");
            }
            let e = check_stages(a, Input::CentralSurround, Stages::Five3x3).err();
            assert!(
                e.is_some_and(|e| e.to_string().contains("central-surround")),
                "{a}"
            );
        }
    }

    #[test]
    fn only_the_two_channel_networks_read_central_surround() {
        for a in Architecture::ALL {
            assert!(check_input(a, Input::Whole).is_ok());
            let two_channel = matches!(a, Architecture::TwoChanClass | Architecture::TwoChanScore);
            let err = check_input(a, Input::CentralSurround).err();
            assert_eq!(err.is_none(), two_channel, "{a}");
            if let Some(e) = err {
                assert!(e.to_string().contains(a.name()), "{e}");
            }
        }
    }

    /// Three uniform random patches `[3, 1, 96, 96]`, drawn from `seed`.
    fn random_patches(device: &Device, seed: u64) -> Tensor<4> {
        device.seed(seed);
        Tensor::<4>::random(
            [3, 1, INPUT_SIZE, INPUT_SIZE],
            burn::tensor::Distribution::Uniform(0.0, 1.0),
            device,
        )
    }

    #[test]
    fn pair_features_combine_as_written() {
        let device = Device::flex();
        let row = |v: [f32; 2]| Tensor::<2>::from_floats([v], &device);
        let (fa, fb) = (row([1.0, -2.0]), row([3.0, 1.0]));
        let of = |f: PairFeatures| -> Vec<f32> {
            f.combine(fa.clone(), fb.clone())
                .into_data()
                .try_to_vec()
                .unwrap()
        };
        // [fa, fb]; [|1 - 3|, |-2 - 1|, 1 * 3, -2 * 1].
        assert_eq!(of(PairFeatures::Concat), vec![1.0, -2.0, 3.0, 1.0]);
        assert_eq!(of(PairFeatures::DiffProduct), vec![2.0, 3.0, 3.0, -2.0]);
        for f in PairFeatures::ALL {
            let saved = serde_json::to_value(f).ok();
            assert_eq!(saved, Some(serde_json::Value::from(f.name())));
            assert_eq!(saved.and_then(|v| serde_json::from_value(v).ok()), Some(f));
        }
    }

    #[test]
    fn a_diff_product_siamese_classifier_scores_both_orders_alike() {
        let device = Device::flex();
        let (a, b) = (random_patches(&device, 1), random_patches(&device, 2));
        for architecture in [Architecture::SiameseClass, Architecture::SiameseScore] {
            for features in PairFeatures::ALL {
                let mut config = ModelConfig::new(architecture);
                config.pair_features = features;
                let net = config.init(&device);
                let score = |x: &Tensor<4>, y: &Tensor<4>| -> Vec<f32> {
                    net.forward(x.clone(), y.clone())
                        .into_data()
                        .try_to_vec()
                        .unwrap()
                };
                // |fa - fb| and fa * fb are the same numbers in either order (a - b is
                // exactly -(b - a) under round-to-nearest, and multiplication commutes),
                // given that the CPU kernels compute each patch's branch output alike
                // wherever it sits in the batch; the concatenation's scores differ, which
                // is what keeps the check from being empty.
                assert_eq!(
                    score(&a, &b) == score(&b, &a),
                    features == PairFeatures::DiffProduct,
                    "{architecture} {features:?}"
                );
            }
        }
    }

    #[test]
    fn only_the_siamese_classifiers_combine_branch_outputs_otherwise() {
        for a in Architecture::ALL {
            assert!(check_pair_features(a, PairFeatures::Concat).is_ok());
            let classifier = matches!(a, Architecture::SiameseClass | Architecture::SiameseScore);
            let err = check_pair_features(a, PairFeatures::DiffProduct).err();
            assert_eq!(err.is_none(), classifier, "{a}");
            if let Some(e) = err {
                assert!(e.to_string().contains(a.name()), "{e}");
                assert!(e.to_string().contains("diff-product"), "{e}");
            }
        }
    }

    #[test]
    fn batch_norm_adds_four_values_a_channel() {
        let net = ModelConfig::new(Architecture::TwoChanClass)
            .with_batch_norm(true)
            .init(&Device::flex());
        // gamma, beta and the running mean and variance, a channel of every stage:
        // 4 * (16 + 32 + 32 + 16) = 384 values on top of 58402 (burn counts the running
        // statistics with the parameters). That scoring uses the running statistics is
        // tests/training.rs's (a pair scores alike alone and in a batch).
        assert_eq!(net.num_params(), 58402 + 384);
    }

    fn floats(t: Tensor<1>) -> Vec<f32> {
        t.into_data().iter::<f32>().collect()
    }

    #[test]
    fn batch_statistics_average_the_batches_means_and_variances() {
        let device = Device::flex();
        let t = |v: [f32; 2]| Tensor::<1>::from_floats(v, &device);
        let mut stats = BatchStatistics::default();
        assert!(stats.means().is_err(), "no batch, no statistics");
        stats.add(vec![(t([1.0, 2.0]), t([3.0, 4.0]))], 3).unwrap();
        stats.add(vec![(t([3.0, 6.0]), t([5.0, 8.0]))], 1).unwrap();
        assert_eq!(stats.batches(), 2);
        // Weighted by the batches' sizes, 3 and 1: (3 * 1 + 3) / 4 = 1.5, (3 * 2 + 6) / 4 =
        // 3; (3 * 3 + 5) / 4 = 3.5, (3 * 4 + 8) / 4 = 5.
        let means = stats.means().unwrap();
        let (mean, variance) = means[0].clone();
        assert_eq!(floats(mean), [1.5, 3.0]);
        assert_eq!(floats(variance), [3.5, 5.0]);
        // Another network's batch (two normalised stages, not one) is refused.
        let two = vec![(t([0.0; 2]), t([1.0; 2])), (t([0.0; 2]), t([1.0; 2]))];
        assert!(stats.add(two, 1).is_err());
    }

    /// `[4, 1, 96, 96]` of a fixed ramp, as one batch on `device`.
    fn patches(offset: f32, device: &Device) -> Tensor<4> {
        let values: Vec<f32> = (0..4 * 96 * 96)
            .map(|i| ((i as f32 * 0.37 + offset).sin() + 1.0) / 2.0)
            .collect();
        Tensor::from_data(TensorData::new(values, [4, 1, 96, 96]), device)
    }

    #[test]
    fn statistics_of_one_batch_make_inference_normalise_it_as_training_does() {
        let training = Device::flex().autodiff();
        let plain = Device::flex();
        for (architecture, input, stages) in [
            (Architecture::TwoChanClass, Input::Whole, 4),
            (Architecture::TwoChanScore, Input::CentralSurround, 6),
            (Architecture::SiameseScore, Input::Whole, 4),
            (Architecture::SiameseDescriptor, Input::Whole, 4),
        ] {
            // Each pair once, or in both orders as training with swaps batched together.
            for both in [false, true] {
                let run = |net: &MatchNet, a: Tensor<4>, b: Tensor<4>| -> Vec<f32> {
                    let out = match both {
                        false => net.forward(a, b),
                        true => net.forward_both_orders(a, b),
                    };
                    out.into_data().iter::<f32>().collect()
                };
                let net = ModelConfig::new(architecture)
                    .with_batch_norm(true)
                    .with_dropout(0.0)
                    .with_input(input)
                    .init(&training);
                // On the autodiff device each stage normalises with the batch's statistics.
                let expected = run(&net, patches(0.0, &training), patches(1.0, &training));
                let net = net.valid();
                let (a, b) = (patches(0.0, &plain), patches(1.0, &plain));
                let distance = |net: &MatchNet| {
                    run(net, a.clone(), b.clone())
                        .iter()
                        .zip(&expected)
                        .map(|(x, e)| (x - e).abs())
                        .fold(0.0f32, f32::max)
                };
                // The running statistics (one update from the initial 0 and 1) are not the
                // batch's, so inference scores otherwise...
                let before = distance(&net);
                let mut stats = BatchStatistics::default();
                match both {
                    false => net.add_batch_statistics(a.clone(), b.clone(), &mut stats),
                    true => net.add_batch_statistics_both_orders(a.clone(), b.clone(), &mut stats),
                }
                .unwrap();
                assert_eq!(
                    stats.sums.len(),
                    stages,
                    "{architecture:?}: one entry a stage"
                );
                let net = net.with_batch_statistics(&stats).unwrap();
                // ...until they are the batch's own.
                let after = distance(&net);
                assert!(after < 1e-4, "{architecture:?} {both}: {after}");
                assert!(
                    before > 100.0 * after.max(1e-6),
                    "{architecture:?} {both}: {before} {after}"
                );
            }
        }
    }

    #[test]
    fn statistics_fit_only_a_network_with_as_many_normalised_stages() {
        let plain = Device::flex();
        let normalised = ModelConfig::new(Architecture::TwoChanScore)
            .with_batch_norm(true)
            .init(&plain);
        let mut stats = BatchStatistics::default();
        normalised
            .add_batch_statistics(patches(0.0, &plain), patches(1.0, &plain), &mut stats)
            .unwrap();
        let bare = ModelConfig::new(Architecture::TwoChanScore).init(&plain);
        let err = bare
            .with_batch_statistics(&stats)
            .err()
            .map(|e| e.to_string());
        assert!(err.unwrap_or_default().contains("do not fit"));
        // As many stages, other widths (the siamese branch's, or twice the filters), and
        // more stages.
        for other in [
            ModelConfig::new(Architecture::SiameseScore),
            ModelConfig::new(Architecture::TwoChanScore).with_width(2),
            // Six stages whose first four have the whole input's widths.
            ModelConfig::new(Architecture::TwoChanScore).with_input(Input::CentralSurround),
        ] {
            let net = other.clone().with_batch_norm(true).init(&plain);
            let err = net
                .with_batch_statistics(&stats)
                .err()
                .map(|e| e.to_string());
            assert!(err.unwrap_or_default().contains("do not fit"), "{other:?}");
        }
    }

    #[test]
    fn a_model_saved_before_init_width_and_batch_norm_reads_as_it_trained() {
        let old = serde_json::json!({"architecture": "two-chan-score", "dropout": 0.5});
        let filled = ModelConfig::with_saved_defaults(&old);
        let config: ModelConfig = serde_json::from_value(filled).unwrap();
        assert_eq!(config, ModelConfig::new(Architecture::TwoChanScore));
        // Saved values are kept.
        let new = serde_json::json!({"architecture": "two-chan-score", "dropout": 0.5,
            "init": "he", "width": 2, "batch_norm": true, "input": "central-surround",
            "stages": "five-3x3", "pair_features": "diff-product"});
        assert_eq!(ModelConfig::with_saved_defaults(&new), new);
    }

    #[test]
    fn widths_outside_one_to_eight_are_refused() {
        assert!(check_width(1).is_ok() && check_width(MAX_WIDTH).is_ok());
        for bad in [0, MAX_WIDTH + 1] {
            let message = check_width(bad).map_err(|e| e.to_string()).err();
            assert!(message.is_some_and(|m| m.contains(&format!("got {bad}"))));
        }
    }

    #[test]
    fn descriptor_network_is_the_siamese_branch() {
        // The branch alone: 137440 (see above), no decision layers.
        assert_eq!(params(Architecture::SiameseDescriptor), 137440);
    }

    #[test]
    fn distance_to_probability_is_one_half_at_half_the_margin() {
        assert_eq!(distance_to_probability(CONTRASTIVE_MARGIN / 2.0), 0.5);
        // d = 0: sigmoid(8 * 0.5) = sigmoid(4) = 1 / (1 + e^-4) = 0.98201.
        assert!((distance_to_probability(0.0) - 0.98201).abs() < 1e-5);
        // d = 2 (opposite unit vectors): sigmoid(-12) = 6.144e-6.
        assert!((distance_to_probability(2.0) - 6.144e-6).abs() < 1e-8);
    }

    #[test]
    fn descriptors_are_unit_vectors_and_forward_is_their_distance() {
        let device = Device::flex();
        let net = ModelConfig::new(Architecture::SiameseDescriptor).init(&device);
        let a = Tensor::<4>::random(
            [4, 1, INPUT_SIZE, INPUT_SIZE],
            burn::tensor::Distribution::Uniform(0.0, 1.0),
            &device,
        );
        let b = a.clone().flip([3]);
        let ea: Vec<f32> = net
            .embed(a.clone())
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap();
        let eb: Vec<f32> = net
            .embed(b.clone())
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap();
        let d: Vec<f32> = net.forward(a, b).into_data().try_to_vec().unwrap();
        for i in 0..4 {
            let (x, y) = (&ea[i * 96..(i + 1) * 96], &eb[i * 96..(i + 1) * 96]);
            let norm: f32 = x.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((norm - 1.0).abs() < 1e-5, "{norm}");
            let dist: f32 = x
                .iter()
                .zip(y)
                .map(|(p, q)| (p - q) * (p - q))
                .sum::<f32>()
                .sqrt();
            assert!((dist - d[i]).abs() < 1e-5, "{dist} {}", d[i]);
        }
        // The two-channel networks have no descriptor.
        let two = ModelConfig::new(Architecture::TwoChanClass).init(&device);
        assert!(two.embed(Tensor::zeros([1, 1, 96, 96], &device)).is_none());
    }

    #[test]
    fn both_orders_are_forward_on_the_pairs_and_on_their_swaps() {
        let device = Device::flex();
        let (a, b) = (random_patches(&device, 1), random_patches(&device, 2));
        for architecture in Architecture::ALL {
            // Without autodiff dropout is off, so the two must agree to rounding.
            let net = ModelConfig::new(architecture).init(&device);
            let both: Vec<f32> = net
                .forward_both_orders(a.clone(), b.clone())
                .into_data()
                .try_to_vec()
                .unwrap();
            let mut apart: Vec<f32> = net
                .forward(a.clone(), b.clone())
                .into_data()
                .try_to_vec()
                .unwrap();
            apart.extend(
                net.forward(b.clone(), a.clone())
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap(),
            );
            assert_eq!(
                both.len(),
                6 * architecture.head().outputs(),
                "{architecture}"
            );
            for (x, y) in both.iter().zip(&apart) {
                assert!(
                    (x - y).abs() < 1e-5,
                    "{architecture}: {both:?} against {apart:?}"
                );
            }
            // The swapped rows differ from the given ones (else the check would be empty)
            // except for the descriptor, whose distance is symmetric.
            let half = both.len() / 2;
            assert_eq!(
                both[..half] == both[half..],
                architecture == Architecture::SiameseDescriptor,
                "{architecture}"
            );
        }
    }

    #[test]
    fn output_shapes_and_probabilities() {
        let device = Device::flex();
        for architecture in Architecture::ALL {
            let net = ModelConfig::new(architecture).init(&device);
            let a = Tensor::<4>::zeros([3, 1, INPUT_SIZE, INPUT_SIZE], &device);
            let b = Tensor::<4>::ones([3, 1, INPUT_SIZE, INPUT_SIZE], &device);
            let logits = net.forward(a, b);
            assert_eq!(logits.dims(), [3, architecture.head().outputs()]);
            let p: Vec<f32> = net
                .match_probability(logits)
                .into_data()
                .try_to_vec()
                .unwrap();
            assert_eq!(p.len(), 3);
            assert!(p.iter().all(|&x| (0.0..=1.0).contains(&x)), "{p:?}");
        }
    }

    #[test]
    fn he_weights_fill_their_bound_and_start_biases_at_zero() {
        let device = Device::flex();
        // Conv 1->16, 5x5: fan_in 25, bound sqrt(2) * sqrt(3 / 25) = sqrt(6) / 5 = 0.48990.
        // FC 192->64: fan_in 192, bound sqrt(6 / 192) = 0.17678. Uniform draws of 400 and
        // 12,288 weights come within a few percent of their bound.
        let conv = Draw::He.conv(1, 16, KERNEL, &device);
        let linear = Draw::He.linear(192, 64, &device);
        for (weights, bias, bound) in [
            (
                conv.weight
                    .val()
                    .into_data()
                    .iter::<f32>()
                    .collect::<Vec<f32>>(),
                conv.bias
                    .map(|b| b.val().into_data().iter::<f32>().collect::<Vec<f32>>()),
                0.48990_f32,
            ),
            (
                linear
                    .weight
                    .val()
                    .into_data()
                    .iter::<f32>()
                    .collect::<Vec<f32>>(),
                linear
                    .bias
                    .map(|b| b.val().into_data().iter::<f32>().collect::<Vec<f32>>()),
                0.17678,
            ),
        ] {
            let max = weights.iter().fold(0.0_f32, |m, w| m.max(w.abs()));
            assert!(
                max <= bound * 1.0001 && max > bound * 0.95,
                "{max} vs {bound}"
            );
            assert!(bias.unwrap().iter().all(|&b| b == 0.0));
        }
        // The default's bound is 1 / sqrt(fan_in): 0.2 for the conv, sqrt(6) = 2.449 x less.
        let default = Draw::Burn.conv(1, 16, KERNEL, &device);
        let max = default
            .weight
            .val()
            .into_data()
            .iter::<f32>()
            .fold(0.0_f32, |m, w| m.max(w.abs()));
        assert!(max <= 0.2001 && max > 0.19, "{max}");
        assert_eq!("he".parse::<Init>().unwrap(), Init::He);
    }

    #[test]
    fn siamese_he_draws_he_for_the_siamese_classifiers_only() {
        let draws: Vec<Draw> = Architecture::ALL
            .iter()
            .map(|&a| Init::SiameseHe.draw(a))
            .collect();
        // ALL: two-chan-class, two-chan-score, siamese-class, siamese-score, descriptor.
        assert_eq!(
            draws,
            [Draw::Burn, Draw::Burn, Draw::He, Draw::He, Draw::Burn]
        );
        assert_eq!("siamese-he".parse::<Init>().unwrap(), Init::SiameseHe);
        // Through ModelConfig: He's zero biases in the siamese branch's first convolution,
        // burn's nonzero ones (uniform in +-1/sqrt(25) = +-0.2) in the two-channel tower's.
        let first_bias = |a: Architecture| {
            let config = ModelConfig {
                init: Init::SiameseHe,
                ..ModelConfig::new(a)
            };
            let conv = match config.init(&Device::flex()) {
                MatchNet::SiameseClass(n) | MatchNet::SiameseScore(n) => {
                    n.branch.tower.stages[0].conv.clone()
                }
                MatchNet::TwoChanClass(n) | MatchNet::TwoChanScore(n) => {
                    n.tower.stages[0].conv.clone()
                }
                MatchNet::SiameseDescriptor(n) => n.branch().tower.stages[0].conv.clone(),
            };
            conv.bias
                .map(|b| b.val().into_data().iter::<f32>().collect::<Vec<f32>>())
                .unwrap_or_default()
        };
        assert!(first_bias(Architecture::SiameseClass)
            .iter()
            .all(|&b| b == 0.0));
        assert!(first_bias(Architecture::SiameseScore)
            .iter()
            .all(|&b| b == 0.0));
        assert!(first_bias(Architecture::TwoChanClass)
            .iter()
            .any(|&b| b != 0.0));
        assert!(first_bias(Architecture::SiameseDescriptor)
            .iter()
            .any(|&b| b != 0.0));
    }

    #[test]
    fn names_round_trip() {
        for architecture in Architecture::ALL {
            let parsed: Architecture = architecture.name().parse().unwrap();
            assert_eq!(parsed, architecture);
        }
        assert!("three-chan".parse::<Architecture>().is_err());
    }
}
