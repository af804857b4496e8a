//! sonarmatch-nets: the four patch-matching CNNs of Valdenegro-Toro (2017), section III-B,
//! their training loop and their [`Scorer`](sonarmatch_core::Scorer), on burn 0.22.
//!
//! - [`model`]: the networks (`two-chan-class`, `two-chan-score`, `siamese-class`,
//!   `siamese-score`) as one [`MatchNet`] module.
//! - [`data`]: u8 patch pairs to f32 `[B, 1, 96, 96]` tensors in [0, 1].
//! - [`average`]: the moving average of the weights that `--weight-average` trains with.
//! - [`schedule`]: the learning rate over a run (constant or cosine decay).
//! - [`training`]: Adam, swapped pairs, early stopping on validation AUC, checkpoints, resume.
//! - [`fit`]: a network behind the workspace's one `Fit` interface ([`NetworkSpec`]).
//! - [`inference`]: [`Matcher`], a trained run directory loaded as a scorer.
//! - [`mc_dropout`]: [`McDropout`], a network scored with its dropout on, several passes
//!   averaged.
//! - [`onnx`]: a trained network as an ONNX model, for inference outside sonarmatch.
//! - [`run_dir`]: what a run directory holds and how it is checked.
//! - [`kernels`]: the hand-written convolution (forward and backward) that flex runs.
//! - [`device`]: the CPU (flex) and optional GPU (wgpu) backends.

pub mod augment;
pub mod average;
pub mod data;
pub mod device;
pub mod error;
pub mod fit;
pub mod inference;
pub mod kernels;
pub mod mc_dropout;
pub mod metrics;
pub mod model;
pub mod onnx;
pub mod plot;
pub mod run_dir;
pub mod schedule;
pub mod training;

/// burn's backend random stream (initial weights, dropout masks) is one per process, and
/// [`train`] and [`McDropout`] seed it and then draw from it: two of them at once, in two
/// threads, would re-seed and draw from each other's stream, so neither would be
/// reproducible. Each holds this lock from its seeding to its last draw.
static BACKEND_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds the backend's random stream for the caller (see [`BACKEND_RNG`]). A thread that
/// panicked while holding it leaves the stream no worse than re-seeded.
pub(crate) fn backend_rng() -> std::sync::MutexGuard<'static, ()> {
    BACKEND_RNG.lock().unwrap_or_else(|e| e.into_inner())
}

pub use device::DeviceKind;
pub use error::{Error, Result};
pub use fit::{NetworkFit, NetworkSpec};
pub use inference::Matcher;
pub use mc_dropout::McDropout;
pub use model::{Architecture, MatchNet, ModelConfig};
pub use schedule::LrSchedule;
pub use training::{
    train, Loss, NormStatistics, SwapBatching, TrainOptions, TrainingConfig, TrainingSummary,
};
