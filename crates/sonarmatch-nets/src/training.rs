//! Training one network on a pair set: Adam, batch 128, every pair also swapped, shuffled
//! each epoch from the seed, early stopping on validation AUC, a checkpoint each epoch.
//!
//! Determinism: the initial weights, the shuffle of epoch `e` and the dropout masks of epoch
//! `e` all come from `seed` alone (the backend RNG is re-seeded at each epoch's start), so a
//! run resumed after epoch `e` continues exactly as if never stopped, on the same backend and
//! thread count (see the README for where bit-identity is not promised).

use std::path::Path;
use std::time::Instant;

use burn::nn::loss::{BinaryCrossEntropyLossConfig, CrossEntropyLoss};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Bytes;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sonarmatch_core::io::{read_bytes, write_atomic, write_bytes_atomic, write_json_atomic};
use sonarmatch_core::pairs::{PairKind, PairSet};
use sonarmatch_core::progress::Reporter;
use sonarmatch_core::{Patch, TestViews};

use crate::augment::AugmentConfig;
use crate::average::WeightAverage;
use crate::data::{PairBatcher, PairItem};
use crate::device::DeviceKind;
use crate::metrics;
use crate::model::{
    Architecture, BatchStatistics, Head, MatchNet, ModelConfig, PairFeatures, CONTRASTIVE_MARGIN,
    DEFAULT_DECISION_DISTANCE,
};
use crate::run_dir::{self, CheckpointState, EpochRecord, PLAIN_FORMAT_VERSION, SCORER_KIND};
use crate::schedule::LrSchedule;
use crate::{plot, Error, Result};

/// Adam's epsilon: PyTorch's default, so the two sides of the benchmark optimise alike
/// (burn's own default is 1e-5).
pub const ADAM_EPSILON: f32 = 1e-8;

/// The paper's weight of every training pair in the loss, `obj-obj-` ones included
/// ([`TrainingConfig::hard_negative_weight`]).
pub const PAPER_HARD_NEGATIVE_WEIGHT: f64 = 1.0;

/// Checks a weight for [`TrainingConfig::hard_negative_weight`]: positive and finite as
/// the f32 the loss computes in (1e39 would be infinite there, 1e-46 zero).
///
/// # Errors
/// Naming the value.
pub fn check_hard_negative_weight(weight: f64) -> Result<()> {
    let as_f32 = weight as f32;
    if as_f32.is_finite() && as_f32 > 0.0 {
        Ok(())
    } else {
        Err(Error::Config(format!(
            "hard-negative weight must be positive and finite (as an f32), got {weight}"
        )))
    }
}

/// Where the data came from and how it was fed, recorded in `config.json`.
#[derive(Config, Debug, PartialEq)]
pub struct DataConfig {
    /// The training pair file.
    pub train: String,
    /// The validation pair file.
    pub val: String,
    /// Pairs in the training file (before swapping).
    pub train_pairs: usize,
    /// Pairs in the validation file.
    pub val_pairs: usize,
    /// Each training pair (A, B) is also used as (B, A).
    #[config(default = true)]
    pub swap_pairs: bool,
    /// Where a pair's swapped copy goes: anywhere in the shuffle, or in its pair's batch.
    #[config(default = "SwapBatching::Apart")]
    pub swap_batching: SwapBatching,
    /// How grey values become network input.
    #[config(default = "\"v / 255 in [0, 1], no mean subtraction\".to_string()")]
    pub input_scaling: String,
    /// Changes made to each training patch (none by default, as in the paper).
    #[config(default = "AugmentConfig::none()")]
    pub augment: AugmentConfig,
    /// A hash of what the network is fed: both pair sets' patches and pairs, and the swap
    /// setting ([`data_fingerprint`]). Set by [`train`]; `--resume` refuses a run whose
    /// data changed under the same file names. `None` in runs written before it existed.
    pub fingerprint: Option<String>,
}

/// What a network is trained to minimise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Loss {
    /// The paper's: softmax cross-entropy for the class heads, sigmoid binary cross-entropy
    /// for the score heads ([`loss`]); the descriptor network's contrastive loss. Runs
    /// saved before the option trained with it.
    #[default]
    Paper,
    /// The hinge loss `max(0, 1 - y m)` with `y` +1 for a match and -1 for none, on the
    /// margin `m`: the score head's logit, or the class head's match logit less its
    /// no-match logit ([`hinge_loss`]). Pairs beyond the margin cost nothing, where
    /// cross-entropy keeps pushing every pair. The match probability is still the
    /// logits' sigmoid or softmax, which ranks pairs by the margin. log.csv's train_loss
    /// (and loss.png's training curve) is then the hinge loss while val_loss stays the
    /// log-loss of the match probabilities. Not for the descriptor network: its
    /// contrastive loss is a hinge on the non-matches already.
    Hinge,
}

impl Loss {
    /// Every loss, in `--help` order.
    pub const ALL: [Loss; 2] = [Loss::Paper, Loss::Hinge];

    /// The command-line and config.json name.
    pub fn name(self) -> &'static str {
        match self {
            Loss::Paper => "paper",
            Loss::Hinge => "hinge",
        }
    }
}

/// Where the swapped copy (B, A) of a training pair (A, B) is batched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwapBatching {
    /// Every pair and every swapped pair an item of its own, shuffled apart (the recipe of
    /// every committed real-data report).
    #[default]
    Apart,
    /// Each batch holds half a batch of pairs and the same pairs swapped: the same number
    /// of items an epoch and a step. The siamese networks then pass each patch through
    /// their branch once for both orders ([`crate::model::MatchNet::forward_both_orders`]),
    /// half the branch work, most of a siamese training step; the two-channel networks
    /// compute as much as apart. Augmentation, when on, changes each patch once for both
    /// orders. For the descriptor network, whose distance is symmetric, a batch then holds
    /// half as many different pairs as apart.
    Together,
    /// Together for the two siamese classifiers (`siamese-class`, `siamese-score`), where
    /// the two orders differ and share the branch, apart for the others: what the quick
    /// budget and the demo train with. On the demo's seed 42 together halved the siamese
    /// classifiers' training time, while it made two-chan-class constant and cost the
    /// descriptor network 0.085 AUC (BENCHMARKS.md, the demo).
    SiameseTogether,
}

impl SwapBatching {
    /// Every batching, in `--help` order.
    pub const ALL: [SwapBatching; 3] = [
        SwapBatching::Apart,
        SwapBatching::Together,
        SwapBatching::SiameseTogether,
    ];

    /// The command-line and config.json name.
    pub fn name(self) -> &'static str {
        match self {
            SwapBatching::Apart => "apart",
            SwapBatching::Together => "together",
            SwapBatching::SiameseTogether => "siamese-together",
        }
    }

    /// The batching a run's saved `config.json` records; runs written before the setting
    /// existed batched apart.
    ///
    /// # Errors
    /// The recorded value, when it names no batching.
    pub fn of_saved_config(saved: &serde_json::Value) -> std::result::Result<SwapBatching, String> {
        match saved.pointer("/data/swap_batching") {
            None => Ok(SwapBatching::Apart),
            Some(v) => serde_json::from_value(v.clone())
                .map_err(|e| format!("/data/swap_batching {v} is not a swap batching ({e})")),
        }
    }

    /// Whether a batch of `batch_size` items can be half pairs and half their swaps.
    pub fn splits_batch(batch_size: usize) -> bool {
        batch_size >= 2 && batch_size.is_multiple_of(2)
    }

    /// Whether `architecture` batches its swaps together under this setting.
    pub fn together_for(self, architecture: Architecture) -> bool {
        match (self, architecture) {
            (SwapBatching::Apart, _) => false,
            (SwapBatching::Together, _) => true,
            (
                SwapBatching::SiameseTogether,
                Architecture::SiameseClass | Architecture::SiameseScore,
            ) => true,
            (
                SwapBatching::SiameseTogether,
                Architecture::TwoChanClass
                | Architecture::TwoChanScore
                | Architecture::SiameseDescriptor,
            ) => false,
        }
    }
}

/// Which statistics a batch-normalised network ([`ModelConfig::batch_norm`]) normalises
/// with once trained: in validation, in the kept epoch's `model.bpk`, wherever the run is
/// loaded or exported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormStatistics {
    /// burn's running statistics: each stage's exponential average (momentum 0.1) of the
    /// training batches' statistics, so mostly those of the last ten or so steps' raw
    /// weights; under a weight average ([`TrainingConfig::weight_average`]) they are
    /// averaged with the weights (the average of that average over the steps), not
    /// gathered under the averaged weights. Runs saved before this option had these.
    #[default]
    Running,
    /// After every epoch, the means of the batch statistics of the epoch's first batches,
    /// until [`NORM_STATISTICS_ITEMS`] training items (the batch that reaches it whole),
    /// under the weights validation sees (the moving average, where there is one), as
    /// stochastic weight averaging recomputes them for its averaged weights. The items are
    /// as they are, unaugmented, as inference sees its pairs.
    Recomputed,
}

impl NormStatistics {
    /// Every choice, in `--help` order.
    pub const ALL: [NormStatistics; 2] = [NormStatistics::Running, NormStatistics::Recomputed];

    /// The command-line and config.json name.
    pub fn name(self) -> &'static str {
        match self {
            NormStatistics::Running => "running",
            NormStatistics::Recomputed => "recomputed",
        }
    }
}

/// Training items (a pair in one order) whose batch statistics replace the running ones
/// under [`NormStatistics::Recomputed`]: 64 batches at the paper's 128, about a tenth of
/// the real data's 86,720 items an epoch; the pass runs the conv towers forward only, so
/// it costs at most a thirtieth of the epoch. Even the last stage's 2x2 maps then give
/// each channel's mean and variance tens of thousands of values.
pub const NORM_STATISTICS_ITEMS: usize = 8192;

/// The pairs of training items (pair index, swapped) as they are, each swapped one with its
/// patches in the other order.
pub fn pair_items<'a>(set: &'a PairSet, items: &[(usize, bool)]) -> Vec<PairItem<'a>> {
    items
        .iter()
        .map(|&(i, swapped)| {
            let (a, b) = set.patches_of(i);
            let (a, b) = if swapped { (b, a) } else { (a, b) };
            PairItem {
                a,
                b,
                label: set.pairs[i].label,
            }
        })
        .collect()
}

/// `model` with its normalised stages' running statistics recomputed under its own weights
/// from the items of `batches` (pair index, swapped), in order, until
/// [`NORM_STATISTICS_ITEMS`] items have been seen ([`NormStatistics::Recomputed`]); with
/// `together`, each batch is its first half and that half swapped, and the towers see what
/// training's [`MatchNet::forward_both_orders`] shows them.
fn recompute_norm_statistics(
    model: MatchNet,
    train_set: &PairSet,
    batches: &[Vec<(usize, bool)>],
    together: bool,
    device: &Device,
) -> Result<MatchNet> {
    let batcher = PairBatcher::new(device.clone());
    let mut stats = BatchStatistics::default();
    let mut seen = 0usize;
    for items in batches {
        if seen >= NORM_STATISTICS_ITEMS {
            break;
        }
        seen += items.len();
        if together {
            let given = pair_items(train_set, &items[..items.len() / 2]);
            let batch = batcher.batch(&given);
            model.add_batch_statistics_both_orders(batch.a, batch.b, &mut stats)?;
        } else {
            let batch = batcher.batch(&pair_items(train_set, items));
            model.add_batch_statistics(batch.a, batch.b, &mut stats)?;
        }
    }
    model.with_batch_statistics(&stats)
}

/// 64-bit FNV-1a, in two lanes with different offset bases: a fingerprint that changes
/// with any byte, not a cryptographic hash (it guards against mistakes, not attackers).
struct Fnv2 {
    lanes: [u64; 2],
}

impl Fnv2 {
    const PRIME: u64 = 0x0000_0100_0000_01B3;

    fn new() -> Fnv2 {
        // FNV's offset basis, and the same with its halves swapped for the second lane.
        Fnv2 {
            lanes: [0xCBF2_9CE4_8422_2325, 0x8422_2325_CBF2_9CE4],
        }
    }

    fn bytes(&mut self, bytes: &[u8]) {
        for lane in &mut self.lanes {
            for &b in bytes {
                *lane ^= u64::from(b);
                *lane = lane.wrapping_mul(Self::PRIME);
            }
        }
    }

    fn hex(&self) -> String {
        format!("{:016x}{:016x}", self.lanes[0], self.lanes[1])
    }
}

/// The fingerprint of the data a run is fed: every patch and pair (indices, label, kind) of
/// the training and validation sets, with their sizes, and whether pairs are also swapped.
pub fn data_fingerprint(train: &PairSet, val: &PairSet, swap_pairs: bool) -> String {
    let mut h = Fnv2::new();
    for set in [train, val] {
        h.bytes(&(set.patches.len() as u64).to_le_bytes());
        for patch in &set.patches {
            h.bytes(patch.pixels());
        }
        h.bytes(&(set.pairs.len() as u64).to_le_bytes());
        for p in &set.pairs {
            h.bytes(&p.a.to_le_bytes());
            h.bytes(&p.b.to_le_bytes());
            h.bytes(&[u8::from(p.label), p.kind as u8]);
        }
    }
    h.bytes(&[u8::from(swap_pairs)]);
    h.hex()
}

/// Everything that defines a training run: saved as the run directory's `config.json`.
#[derive(Config, Debug)]
pub struct TrainingConfig {
    /// Always `"network"`: tells `sonarmatch::load` which family reads this directory.
    #[config(default = "SCORER_KIND.to_string()")]
    pub scorer_kind: String,
    /// Run-directory format version.
    #[config(default = "PLAIN_FORMAT_VERSION")]
    pub format_version: u32,
    /// The sonarmatch version that trained it.
    #[config(default = "env!(\"CARGO_PKG_VERSION\").to_string()")]
    pub sonarmatch_version: String,
    /// The network.
    pub model: ModelConfig,
    /// Adam's settings.
    pub optimizer: AdamConfig,
    /// The data.
    pub data: DataConfig,
    /// Most epochs to train.
    #[config(default = 5)]
    pub epochs: usize,
    /// Pairs a batch.
    #[config(default = 128)]
    pub batch_size: usize,
    /// Adam's learning rate (of the first step, under a decaying `lr_schedule`).
    #[config(default = 1e-3)]
    pub learning_rate: f64,
    /// How the learning rate moves over the run's steps: constant (the paper's, and runs
    /// saved before this option) or cosine decay towards zero, which it would reach a step
    /// after the last epoch's last step.
    #[config(default = "LrSchedule::Constant")]
    pub lr_schedule: LrSchedule,
    /// Stop after this many epochs without a better validation AUC; `None` trains all epochs
    /// (the best epoch is kept either way).
    pub patience: Option<usize>,
    /// Seed of the initial weights, the shuffles and the dropout masks.
    #[config(default = 42)]
    pub seed: u64,
    /// The backend trained on.
    #[config(default = "DeviceKind::Cpu")]
    pub device: DeviceKind,
    /// Decay of the moving average of the weights that validation, the kept epoch and
    /// `model.bpk` use ([`crate::average`]); `None` uses the raw weights (the paper's, and
    /// runs saved before this option existed).
    #[config(default = "None")]
    pub weight_average: Option<f64>,
    /// The views of each pair the trained network scores wherever it is loaded
    /// ([`Matcher::load`](crate::Matcher::load) reports it, `sonarmatch::load` applies it):
    /// plain, mirrored as well (the `best` preset), or mirrored and in both orders (not for
    /// the descriptor network, symmetric already). Training and validation always see the
    /// pairs as they are.
    #[config(default = "TestViews::Plain")]
    pub test_views: TestViews,
    /// Fresh starts allowed when the first epoch ends collapsed: every validation pair at
    /// one score, or a validation AUC within two standard errors of chance
    /// ([`metrics::chance_auc_margin`]); such a network seldom recovers. Each restart draws new
    /// weights, shuffles and dropout from a seed derived from `seed` and the restart's number
    /// ([`restart_seed`]), so a run stays a function of its config; the last start is kept,
    /// with a warning, even where an earlier one validated better. 0 (the paper's, and runs
    /// saved before this option existed) keeps a collapsed run and warns.
    #[config(default = 0)]
    pub collapse_restarts: u32,
    /// Weight in the training loss of each `obj-obj-` pair (two objects of different
    /// classes), the others weighing 1; 1 is the paper's. A network that can tell objects
    /// from background but not yet one class from another is best off calling every pair of
    /// two objects a match while such pairs are mostly matches (Algorithm 1 draws two
    /// `obj-obj+` for each `obj-obj-`); weighing the `obj-obj-` pairs up to the `obj-obj+`
    /// pairs' total takes that prior away ([`hard_negative_weights`]); in the demo it
    /// overshot (no pair of two objects called a match) and 1.5 met the two halfway. Where
    /// it is not 1, log.csv's train_loss is the weighted mean, val_loss stays unweighted.
    #[config(default = "PAPER_HARD_NEGATIVE_WEIGHT")]
    pub hard_negative_weight: f64,
    /// The statistics a batch-normalised network keeps ([`NormStatistics`]); recomputing
    /// them needs a network with batch normalisation.
    #[config(default = "NormStatistics::Running")]
    pub norm_statistics: NormStatistics,
    /// What training minimises ([`Loss`]); the paper's by default.
    #[config(default = "Loss::Paper")]
    pub loss: Loss,
}

impl TrainingConfig {
    /// The paper's Adam (PyTorch's epsilon) for `model` on `data`, other settings default.
    pub fn paper(model: ModelConfig, data: DataConfig) -> TrainingConfig {
        TrainingConfig::new(model, AdamConfig::new().with_epsilon(ADAM_EPSILON), data)
    }

    pub(crate) fn validate(&self) -> Result<()> {
        if self.epochs == 0 {
            return Err(Error::Config("epochs must be at least 1".into()));
        }
        if self.batch_size == 0 {
            return Err(Error::Config("batch size must be at least 1".into()));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(Error::Config(format!(
                "learning rate must be positive, got {}",
                self.learning_rate
            )));
        }
        if self.patience == Some(0) {
            return Err(Error::Config("patience must be at least 1".into()));
        }
        self.data.augment.validate()?;
        if let Some(decay) = self.weight_average {
            crate::average::check_decay(decay)?;
        }
        if self
            .data
            .swap_batching
            .together_for(self.model.architecture)
        {
            let name = self.data.swap_batching.name();
            if !self.data.swap_pairs {
                return Err(Error::Config(format!(
                    "swap batching {name} needs swapped pairs to batch with"
                )));
            }
            if !SwapBatching::splits_batch(self.batch_size) {
                return Err(Error::Config(format!(
                    "swap batching {name} needs an even batch size (half pairs, half their \
                     swaps), got {}",
                    self.batch_size
                )));
            }
        }
        check_hard_negative_weight(self.hard_negative_weight)?;
        if self.norm_statistics == NormStatistics::Recomputed && !self.model.batch_norm {
            return Err(Error::Config(format!(
                "norm statistics {}: the {} network has no batch normalisation whose \
                 statistics could be recomputed (model.batch_norm; `train --batch-norm`)",
                self.norm_statistics.name(),
                self.model.architecture.name()
            )));
        }
        if self.loss == Loss::Hinge && self.model.architecture.head() == Head::Distance {
            return Err(Error::Config(format!(
                "loss {}: the {} network is trained on its descriptors' distance with the \
                 contrastive loss, a hinge on the non-matches already; the hinge loss is for \
                 the class and score heads",
                self.loss.name(),
                self.model.architecture.name()
            )));
        }
        crate::model::check_dropout(self.model.dropout)?;
        crate::model::check_width(self.model.width)?;
        crate::model::check_input(self.model.architecture, self.model.input)?;
        crate::model::check_stages(self.model.architecture, self.model.input, self.model.stages)?;
        crate::model::check_pair_features(self.model.architecture, self.model.pair_features)?;
        if self.test_views.both_orders() && self.model.pair_features == PairFeatures::DiffProduct {
            return Err(Error::Config(format!(
                "test views {}: pair features {} score a pair the same in both orders (it \
                 would score every pair twice for nothing); use {}",
                self.test_views.name(),
                self.model.pair_features.name(),
                TestViews::Mirrored.name()
            )));
        }
        if self.test_views.both_orders() && self.model.architecture.head() == Head::Distance {
            return Err(Error::Config(format!(
                "test views {}: the {} network's distance is the same in both orders (it \
                 would score every pair twice for nothing); use {}",
                self.test_views.name(),
                self.model.architecture.name(),
                TestViews::Mirrored.name()
            )));
        }
        Ok(())
    }
}

/// How [`train`] behaves, as opposed to what it trains (not saved).
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Continue from the run directory's last complete epoch instead of refusing it.
    pub resume: bool,
    /// Stop after this many epochs of *this call* (tests simulate a kill with it).
    pub stop_after: Option<usize>,
    /// Pairs whose AUC is logged after every epoch (`watch_auc` in log.csv), for studying
    /// selection (issue 13): say, the test pairs. Never used to choose the epoch kept or to
    /// stop, so watching the test pairs does not leak them into the model.
    pub watch: Option<std::sync::Arc<PairSet>>,
}

/// What a finished [`train`] call reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Every epoch trained, resumed ones included.
    pub history: Vec<EpochRecord>,
    /// The epoch whose weights `model.bpk` holds.
    pub best_epoch: usize,
    pub best_val_auc: f64,
    /// True when early stopping ended the run before `epochs`.
    pub stopped_early: bool,
    /// The first epoch this call trained (1-based; > 1 after a resume).
    pub first_epoch: usize,
    /// Fresh starts after a collapsed first epoch (`collapse_restarts`), this call's and a
    /// resumed run's together.
    #[serde(default)]
    pub restarts: u32,
    /// The descriptor network's decision distance, written to `decision.json` once the run
    /// has ended; `None` for the other networks and for a run stopped before its end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decision: Option<run_dir::Decision>,
}

/// The training items of one epoch, in order: pair indices with a swap flag.
///
/// Every pair appears once as given and, when `swap` is set, once swapped; the whole list is
/// shuffled by a ChaCha8 stream that depends only on `seed` and `epoch` (0-based).
pub fn epoch_order(pairs: usize, swap: bool, seed: u64, epoch: usize) -> Vec<(usize, bool)> {
    let mut order: Vec<(usize, bool)> = (0..pairs)
        .flat_map(|i| {
            let swapped = swap.then_some((i, true));
            std::iter::once((i, false)).chain(swapped)
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(epoch as u64);
    order.shuffle(&mut rng);
    order
}

/// The batches of one epoch, each a list of (pair index, swapped) items.
///
/// Apart (or no swaps): [`epoch_order`] cut into batches of `batch_size`. Together (where
/// [`SwapBatching::together_for`] the network): the pairs shuffled by the same stream, cut
/// into groups of `batch_size / 2`, each batch a group as given and then the same group
/// swapped.
pub fn epoch_batches(
    pairs: usize,
    swap: bool,
    together: bool,
    batch_size: usize,
    seed: u64,
    epoch: usize,
) -> Vec<Vec<(usize, bool)>> {
    let batch_size = batch_size.max(1);
    if !swap || !together {
        return epoch_order(pairs, swap, seed, epoch)
            .chunks(batch_size)
            .map(<[_]>::to_vec)
            .collect();
    }
    let order = epoch_order(pairs, false, seed, epoch);
    order
        .chunks((batch_size / 2).max(1))
        .map(|group| {
            let swapped = group.iter().map(|&(i, _)| (i, true));
            group.iter().copied().chain(swapped).collect()
        })
        .collect()
}

/// Mixed into an epoch's backend seed to seed its augmentation stream, so that the
/// augmentation draws are not the dropout masks' (the shuffle has its own seeding).
const AUGMENT_STREAM: u64 = 0xA5A5_5A5A_C3C3_3C3C;

/// The backend seed of epoch `epoch` (0-based) of a run seeded `seed`; epoch "-1" (the weight
/// initialisation) uses `seed` itself.
fn epoch_seed(seed: u64, epoch: usize) -> u64 {
    // A large odd constant (2^64 / golden ratio) spreads consecutive epochs apart.
    const SPREAD: u64 = 0x9E37_79B9_7F4A_7C15;
    seed.wrapping_add(SPREAD.wrapping_mul(epoch as u64 + 1))
}

/// The seed a run trains from after `restarts` fresh starts: `seed` itself before any, so
/// that runs without a restart are what they were before restarts existed.
pub fn restart_seed(seed: u64, restarts: u32) -> u64 {
    // Another large odd constant than `epoch_seed`'s, so that no restart's seed is an epoch's
    // and neighbouring training seeds (`reproduce --seeds`) do not meet either.
    const SPREAD: u64 = 0xD1B5_4A32_D192_ED03;
    seed.wrapping_add(SPREAD.wrapping_mul(u64::from(restarts)))
}

/// The one score every pair got, when at least two pairs all got the same (to within a
/// millionth): a network collapsed to a constant. `None` for varied scores, fewer than
/// two, or any that is not a number (a fault of its own, not this one).
fn constant_score(scores: &[f32]) -> Option<f32> {
    let first = *scores.first()?;
    if scores.len() < 2 || scores.iter().any(|s| s.is_nan()) {
        return None;
    }
    let (lo, hi) = scores
        .iter()
        .fold((first, first), |(lo, hi), &s| (lo.min(s), hi.max(s)));
    (hi - lo <= 1e-6).then_some(first)
}

/// Why validation scores `scores` (AUC `auc` against `labels`) say a network has collapsed:
/// every pair at one score, or an AUC within two standard errors of chance
/// ([`metrics::chance_auc_margin`]). `None` for a network that ranks the pairs.
fn collapse_reason(scores: &[f32], labels: &[bool], auc: f64) -> Option<String> {
    if let Some(score) = constant_score(scores) {
        return Some(format!(
            "all {} validation pairs score {score:.4} (validation AUC {auc:.4})",
            scores.len()
        ));
    }
    let margin = metrics::chance_auc_margin(labels)?;
    (auc < 0.5 + margin).then(|| {
        format!("validation AUC {auc:.4} is within two standard errors ({margin:.4}) of chance")
    })
}

/// Match probabilities of every pair of `set` under `model` (inference mode), in batches.
pub fn predict(model: &MatchNet, set: &PairSet, batch_size: usize, device: &Device) -> Vec<f32> {
    over_batches(set, batch_size, device, |batcher, items| {
        probabilities(model, batcher, items, DEFAULT_DECISION_DISTANCE)
    })
}

/// `per_batch` of every pair of `set`, `batch_size` pairs at a time, concatenated.
fn over_batches(
    set: &PairSet,
    batch_size: usize,
    device: &Device,
    per_batch: impl Fn(&PairBatcher, &[PairItem<'_>]) -> Vec<f32>,
) -> Vec<f32> {
    let batcher = PairBatcher::new(device.clone());
    let mut out = Vec::with_capacity(set.len());
    for chunk in set.pairs.chunks(batch_size.max(1)) {
        let items: Vec<PairItem<'_>> = chunk
            .iter()
            .map(|p| PairItem {
                a: &set.patches[p.a as usize],
                b: &set.patches[p.b as usize],
                label: p.label,
            })
            .collect();
        out.extend(per_batch(&batcher, &items));
    }
    out
}

/// Match probabilities of one batch of items, a descriptor network's one half at distance
/// `decision`.
pub(crate) fn probabilities(
    model: &MatchNet,
    batcher: &PairBatcher,
    items: &[PairItem<'_>],
    decision: f32,
) -> Vec<f32> {
    let batch = batcher.batch(items);
    let p = model.match_probability_at(model.forward(batch.a, batch.b), decision);
    p.into_data().iter::<f32>().collect()
}

/// The descriptor distances of every pair of `set` under a descriptor network `model`
/// (inference mode): its forward output, in batches.
pub fn distances(model: &MatchNet, set: &PairSet, batch_size: usize, device: &Device) -> Vec<f32> {
    over_batches(set, batch_size, device, |batcher, items| {
        let batch = batcher.batch(items);
        model
            .forward(batch.a, batch.b)
            .into_data()
            .iter::<f32>()
            .collect()
    })
}

/// The distance below which pairs are best called matches: of the midpoints between
/// consecutive distinct `distances`, the one with the most pairs right (a match below, a
/// non-match at or above), the closest to half the margin among equals; with it, that
/// accuracy over all pairs (a pair with a distance that is not finite counts as wrong).
/// `None` with fewer than two distinct finite distances.
pub fn choose_decision_distance(distances: &[f32], labels: &[bool]) -> Option<(f32, f64)> {
    debug_assert_eq!(distances.len(), labels.len());
    let mut order: Vec<(f32, bool)> = distances
        .iter()
        .copied()
        .zip(labels.iter().copied())
        .filter(|(d, _)| d.is_finite())
        .collect();
    if order.is_empty() {
        return None;
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    // A threshold below every distance calls every pair a non-match.
    let mut right = order.iter().filter(|(_, label)| !label).count() as i64;
    let mut best: Option<(f32, i64)> = None;
    let mut i = 0;
    while i < order.len() {
        // Moving the threshold past every pair at this distance.
        let d = order[i].0;
        while i < order.len() && order[i].0 == d {
            right += if order[i].1 { 1 } else { -1 };
            i += 1;
        }
        let Some(&(next, _)) = order.get(i) else {
            break;
        };
        let t = d + (next - d) / 2.0;
        // Two neighbouring floats have no midpoint between them: t would be one of them.
        if t <= d || t >= next {
            continue;
        }
        let closer = |a: f32, b: f32| {
            (a - DEFAULT_DECISION_DISTANCE).abs() < (b - DEFAULT_DECISION_DISTANCE).abs()
        };
        if best.is_none_or(|(bt, br)| right > br || (right == br && closer(t, bt))) {
            best = Some((t, right));
        }
    }
    best.map(|(t, r)| (t, r as f64 / distances.len() as f64))
}

/// The training loss of a batch: softmax cross-entropy (class) or sigmoid binary
/// cross-entropy (score), both computed from logits, which is the same function as the
/// paper's softmax/sigmoid output followed by its loss, without the overflow; for the
/// descriptor network the contrastive loss of Hadsell, Chopra and LeCun (2006) on the
/// distances `d`: the mean of `y d^2 + (1 - y) max(0, m - d)^2` with `m` the margin.
///
/// With `weights` (one a pair, `[B]`), each pair's loss counts by its weight in a weighted
/// mean, `sum(w l) / sum(w)`; without, the plain mean (burn's own losses, so that unweighted
/// runs compute what they always did).
pub fn loss(
    head: Head,
    logits: Tensor<2>,
    labels: Tensor<1, Int>,
    weights: Option<Tensor<1>>,
    device: &Device,
) -> Tensor<1> {
    let Some(weights) = weights else {
        return unweighted_loss(head, logits, labels, device);
    };
    let per_pair = match head {
        // -log softmax(logits)[label]
        Head::Class => burn::tensor::activation::log_softmax(logits, 1)
            .gather(1, labels.unsqueeze_dim(1))
            .flatten(0, 1)
            .neg(),
        // -(y log s(x) + (1 - y) log(1 - s(x))) = softplus(x) - y x, with softplus(x) =
        // max(x, 0) + ln(1 + e^-|x|) so that no exponential overflows.
        Head::Score => {
            let x = logits.flatten(0, 1);
            let softplus = x.clone().clamp_min(0.0) + x.clone().abs().neg().exp().log1p();
            softplus - labels.float() * x
        }
        Head::Distance => contrastive_per_pair(logits.flatten(0, 1), labels.float()),
    };
    weighted_mean(per_pair, weights)
}

/// `per_pair, weights: [B]` -> `sum(w l) / sum(w)`, `[1]`.
fn weighted_mean(per_pair: Tensor<1>, weights: Tensor<1>) -> Tensor<1> {
    (per_pair * weights.clone()).sum() / weights.sum()
}

/// The training loss of a batch under `objective`: the paper's ([`loss`]) or the hinge
/// loss ([`hinge_loss`]) on the class head's logit difference or the score head's logit,
/// weighted as [`loss`] weighs. The distance head keeps its contrastive loss under either
/// (a hinge on the non-matches already; [`TrainingConfig`]'s check refuses
/// [`Loss::Hinge`] for it).
pub fn objective_loss(
    objective: Loss,
    head: Head,
    logits: Tensor<2>,
    labels: Tensor<1, Int>,
    weights: Option<Tensor<1>>,
    device: &Device,
) -> Tensor<1> {
    match (objective, head) {
        (Loss::Paper, _) | (Loss::Hinge, Head::Distance) => {
            loss(head, logits, labels, weights, device)
        }
        (Loss::Hinge, Head::Class) => {
            let [batch, _] = logits.dims();
            let margin = logits.clone().slice([0..batch, 1..2]) - logits.slice([0..batch, 0..1]);
            hinge_loss(margin.flatten(0, 1), labels, weights)
        }
        (Loss::Hinge, Head::Score) => hinge_loss(logits.flatten(0, 1), labels, weights),
    }
}

/// `margin, labels: [B]` -> the mean hinge loss `[1]`, `max(0, 1 - y m)` with `y = 2 label
/// - 1`, so that a match costs nothing from margin 1 up and a non-match from -1 down;
/// with `weights`, their weighted mean as in [`loss`].
pub fn hinge_loss(
    margin: Tensor<1>,
    labels: Tensor<1, Int>,
    weights: Option<Tensor<1>>,
) -> Tensor<1> {
    let sign = labels.float().mul_scalar(2.0).sub_scalar(1.0);
    let per_pair = (sign * margin).neg().add_scalar(1.0).clamp_min(0.0);
    match weights {
        None => per_pair.mean(),
        Some(w) => weighted_mean(per_pair, w),
    }
}

/// The weight of each item of a batch in the loss: `weight` for an `obj-obj-` pair, 1 for
/// every other (see [`TrainingConfig::hard_negative_weight`]).
pub fn hard_negative_weights(kinds: &[PairKind], weight: f64) -> Vec<f32> {
    kinds
        .iter()
        .map(|&kind| match kind {
            PairKind::ObjObjNeg => weight as f32,
            PairKind::ObjObjPos | PairKind::ObjBgNeg | PairKind::Unknown => 1.0,
        })
        .collect()
}

fn unweighted_loss(
    head: Head,
    logits: Tensor<2>,
    labels: Tensor<1, Int>,
    device: &Device,
) -> Tensor<1> {
    match head {
        Head::Class => CrossEntropyLoss::new(None, device).forward(logits, labels),
        Head::Score => BinaryCrossEntropyLossConfig::new()
            .with_logits(true)
            .init(device)
            .forward(logits, labels.unsqueeze_dim(1)),
        Head::Distance => contrastive_loss(logits.flatten(0, 1), labels.float()),
    }
}

/// `d, y: [B]` -> the mean contrastive loss `[1]` (see [`loss`]).
fn contrastive_loss(d: Tensor<1>, y: Tensor<1>) -> Tensor<1> {
    contrastive_per_pair(d, y).mean()
}

/// `d, y: [B]` -> each pair's contrastive loss `[B]`.
fn contrastive_per_pair(d: Tensor<1>, y: Tensor<1>) -> Tensor<1> {
    let pull = y.clone() * d.clone() * d.clone();
    let gap = d.neg().add_scalar(CONTRASTIVE_MARGIN).clamp_min(0.0);
    let push = y.neg().add_scalar(1.0) * gap.clone() * gap;
    pull + push
}

fn check_sets(train_set: &PairSet, val_set: &PairSet, config: &TrainingConfig) -> Result<()> {
    train_set.validate()?;
    val_set.validate()?;
    if train_set.is_empty() {
        return Err(Error::Config(format!(
            "the training pair file {} holds no pairs",
            config.data.train
        )));
    }
    let positives = val_set.positives();
    if positives == 0 || positives == val_set.len() {
        return Err(Error::Config(format!(
            "the validation pair file {} needs both matches and non-matches for its AUC \
             (it has {positives} matches of {})",
            config.data.val,
            val_set.len()
        )));
    }
    Ok(())
}

/// Refuses to resume a run under different settings, which would silently mix two runs.
fn check_resumable(saved: &serde_json::Value, config: &TrainingConfig, dir: &Path) -> Result<()> {
    // Through text, as config.json was written: `to_value` would widen Adam's f32 betas to
    // f64 (0.9 -> 0.8999999761581421) and no saved run could ever resume.
    let now: serde_json::Value = serde_json::to_string(config)
        .and_then(|text| serde_json::from_str(&text))
        .map_err(|e| Error::Config(format!("cannot serialise the config: {e}")))?;
    let none = serde_json::to_value(AugmentConfig::none()).ok();
    let plain = serde_json::to_value(TestViews::Plain).ok();
    let constant = serde_json::to_value(LrSchedule::Constant).ok();
    let no_restarts = serde_json::Value::from(0);
    let unweighted = serde_json::Value::from(PAPER_HARD_NEGATIVE_WEIGHT);
    let running = serde_json::to_value(NormStatistics::Running).ok();
    let paper_loss = serde_json::to_value(Loss::Paper).ok();
    for key in [
        "/model",
        "/optimizer",
        "/batch_size",
        "/learning_rate",
        "/lr_schedule",
        "/seed",
        "/data/train",
        "/data/swap_pairs",
        "/data/augment",
        "/weight_average",
        "/test_views",
        "/collapse_restarts",
        "/hard_negative_weight",
        "/norm_statistics",
        "/loss",
    ] {
        // Runs written before augmentation, the weight average, the test views, the
        // restarts, the hard-negative weight, the schedule, recomputed normalisation
        // statistics or the loss option existed had none (and scored pairs as they are,
        // every pair weighing 1, at a constant rate, normalising with burn's running
        // statistics, with the paper's loss).
        // Runs written before the initialisation, width, batch-normalisation or input
        // options started from burn's weights, at width 1, without normalisation, on the
        // whole patches.
        let saved_model;
        let saved_value = match (saved.pointer(key), key) {
            (Some(model), "/model") => {
                saved_model = ModelConfig::with_saved_defaults(model);
                Some(&saved_model)
            }
            (None, "/data/augment") => none.as_ref(),
            (None, "/weight_average") => Some(&serde_json::Value::Null),
            (None, "/lr_schedule") => constant.as_ref(),
            (None, "/test_views") => plain.as_ref(),
            (None, "/collapse_restarts") => Some(&no_restarts),
            (None, "/hard_negative_weight") => Some(&unweighted),
            (None, "/norm_statistics") => running.as_ref(),
            (None, "/loss") => paper_loss.as_ref(),
            (v, _) => v,
        };
        if saved_value != now.pointer(key) {
            return Err(Error::run_dir(
                dir.join(run_dir::CONFIG_FILE),
                format!(
                    "cannot resume: {key} was {} and is now {}",
                    saved_value.unwrap_or(&serde_json::Value::Null),
                    now.pointer(key).unwrap_or(&serde_json::Value::Null)
                ),
            ));
        }
    }
    // A decaying rate is a function of the run's length: more epochs would have taken
    // higher rates in the epochs already trained.
    let saved_epochs = saved.pointer("/epochs").and_then(serde_json::Value::as_u64);
    if config.lr_schedule.depends_on_length() && saved_epochs != Some(config.epochs as u64) {
        return Err(Error::run_dir(
            dir.join(run_dir::CONFIG_FILE),
            format!(
                "cannot resume: /epochs was {} and is now {}, and the {} learning-rate \
                 schedule's rates depend on the run's length",
                saved_epochs.map_or_else(|| "missing".to_string(), |e| e.to_string()),
                config.epochs,
                config.lr_schedule.name()
            ),
        ));
    }
    // What counts is whether this network batches its swaps together: siamese-together
    // trains two-chan-class as apart does, so either resumes the other.
    let saved_batching = SwapBatching::of_saved_config(saved)
        .map_err(|e| Error::run_dir(dir.join(run_dir::CONFIG_FILE), e))?;
    let architecture = config.model.architecture;
    if saved_batching.together_for(architecture)
        != config.data.swap_batching.together_for(architecture)
    {
        return Err(Error::run_dir(
            dir.join(run_dir::CONFIG_FILE),
            format!(
                "cannot resume: /data/swap_batching was {} and is now {}, which batch \
                 {architecture}'s swapped pairs differently",
                saved_batching.name(),
                config.data.swap_batching.name()
            ),
        ));
    }
    // Runs written before the fingerprint existed have none to compare.
    let saved_print = saved.pointer("/data/fingerprint").and_then(|v| v.as_str());
    if let (Some(saved_print), Some(now_print)) = (saved_print, &config.data.fingerprint) {
        if saved_print != now_print {
            return Err(Error::run_dir(
                dir.join(run_dir::CONFIG_FILE),
                format!(
                    "cannot resume: the training data changed (fingerprint {saved_print}, now \
                     {now_print}): {} or {} holds other pairs than the run was started on",
                    config.data.train, config.data.val
                ),
            ));
        }
    }
    Ok(())
}

fn write_log(history: &[EpochRecord], path: &Path) -> Result<()> {
    // The watched AUC's column only where some epoch has one (a run resumed with --watch
    // leaves it empty for the epochs before).
    let watched = history.iter().any(|r| r.watch_auc.is_some());
    write_atomic(path, |w| {
        writeln!(
            w,
            "epoch,train_loss,train_accuracy,val_loss,val_accuracy,val_auc,train_items,train_pairs_per_s,seconds{}",
            if watched { ",watch_auc" } else { "" }
        )?;
        for r in history {
            write!(
                w,
                "{},{:.6},{:.6},{:.6},{:.6},{:.6},{},{:.1},{:.1}",
                r.epoch,
                r.train_loss,
                r.train_accuracy,
                r.val_loss,
                r.val_accuracy,
                r.val_auc,
                r.train_items,
                r.train_pairs_per_s,
                r.seconds
            )?;
            match (watched, r.watch_auc) {
                (true, Some(a)) => writeln!(w, ",{a:.6}")?,
                (true, None) => writeln!(w, ",")?,
                (false, _) => writeln!(w)?,
            }
        }
        Ok(())
    })?;
    Ok(())
}

fn optimizer_to_bytes(optim: &ModuleOptimizer, path: &Path) -> Result<Vec<u8>> {
    let bytes = optim.into_bytes().map_err(|e| Error::weights(path, e))?;
    Ok(bytes.to_vec())
}

/// The state training resumes from.
struct Resumed {
    model: MatchNet,
    optim: ModuleOptimizer,
    state: CheckpointState,
}

fn load_checkpoint(
    dir: &Path,
    state: CheckpointState,
    model: MatchNet,
    optim: ModuleOptimizer,
) -> Result<Resumed> {
    let model = run_dir::load_weights(model, &run_dir::checkpoint_path(dir, &state.model_file))?;
    let optim_path = run_dir::checkpoint_path(dir, &state.optimizer_file);
    let bytes = Bytes::from_bytes_vec(read_bytes(&optim_path)?);
    let optim = optim
        .from_bytes(bytes)
        .map_err(|e| Error::weights(&optim_path, e))?;
    // A kill after the state's commit but before model.bpk was copied leaves model.bpk one
    // best epoch behind: the committed state says which weights it must hold.
    publish_best(dir, &state)?;
    prune_checkpoint(dir, &state)?;
    Ok(Resumed {
        model,
        optim,
        state,
    })
}

/// Copies the committed state's best weights to `model.bpk` (atomically). States written
/// before `best_file` existed wrote `model.bpk` themselves and are left as they are.
fn publish_best(dir: &Path, state: &CheckpointState) -> Result<()> {
    if state.best_file.is_empty() {
        return Ok(());
    }
    let best = run_dir::checkpoint_path(dir, &state.best_file);
    let bytes = read_bytes(&best)?;
    write_bytes_atomic(&dir.join(run_dir::WEIGHTS_FILE), &bytes)?;
    Ok(())
}

/// Removes the checkpoint files the committed state does not name: those of an epoch that
/// a kill interrupted before its commit, and those an earlier epoch left when killed right
/// after its commit. Only names of the checkpoint's own patterns are touched.
fn prune_checkpoint(dir: &Path, state: &CheckpointState) -> Result<()> {
    let folder = dir.join(run_dir::CHECKPOINT_DIR);
    let entries = std::fs::read_dir(&folder).map_err(|e| Error::io(&folder, e))?;
    let keep = state.files();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(&folder, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_checkpoint_file = |n: &str| {
            run_dir::CHECKPOINT_PREFIXES
                .iter()
                .any(|p| run_dir::checkpoint_file_epoch(n, p).is_some())
        };
        // A temporary file of a checkpoint file, left by the killed writer.
        let stale_temp = sonarmatch_core::io::stale_temp_base(&name)
            .is_some_and(|base| is_checkpoint_file(base) || base == run_dir::STATE_FILE);
        // (A directory entry's name is never empty, so the empty names of absent files
        // keep nothing.)
        if stale_temp || (is_checkpoint_file(&name) && !keep.contains(&name.as_str())) {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}

/// Trains `config.model` on `train_set`, selecting by AUC on `val_set`, into `out`.
///
/// `out` receives `config.json`, `model.bpk` (best epoch), `log.csv`, `loss.png`, the
/// checkpoint folder (see [`run_dir`]) and, for the descriptor network once the run ends,
/// `decision.json`. An `out` that already holds a checkpoint is refused
/// unless `options.resume` is set, in which case training continues after its last complete
/// epoch, provided the settings that shape the run are unchanged.
pub fn train(
    config: &TrainingConfig,
    train_set: &PairSet,
    val_set: &PairSet,
    out: &Path,
    options: &TrainOptions,
    reporter: &dyn Reporter,
) -> Result<TrainingSummary> {
    config.validate()?;
    check_sets(train_set, val_set, config)?;
    // The run seeds the backend's random stream and draws from it to its end.
    let _rng = crate::backend_rng();
    let mut config = config.clone();
    config.data.fingerprint = Some(data_fingerprint(train_set, val_set, config.data.swap_pairs));
    config.format_version = match (config.model.pair_features, config.weight_average) {
        (PairFeatures::DiffProduct, _) => run_dir::FORMAT_VERSION,
        (PairFeatures::Concat, Some(_)) => run_dir::WEIGHT_AVERAGE_FORMAT_VERSION,
        (PairFeatures::Concat, None) => run_dir::PLAIN_FORMAT_VERSION,
    };
    let config = &config;
    // A learned baseline's directory would lose its config.json to this run.
    sonarmatch_core::io::check_run_dir_kind(out, SCORER_KIND)?;
    let existing = run_dir::read_state(out)?;
    match (&existing, options.resume) {
        (Some(state), false) => {
            return Err(Error::run_dir(
                out,
                format!(
                    "already holds a run (checkpoint after epoch {}); pass --resume to continue \
                     it or choose another directory",
                    state.epoch
                ),
            ))
        }
        (Some(_), true) => check_resumable(&run_dir::read_config_json(out)?, config, out)?,
        (None, _) => {}
    }

    let device = config.device.training_device()?;
    let plain_device = config.device.device()?;
    // A resumed run's weights come from its checkpoint; its shuffles and dropout go on from
    // the seed its restarts came to.
    let mut seed = restart_seed(config.seed, existing.as_ref().map_or(0, |s| s.restarts));
    device.seed(seed);
    let model = config.model.init(&device);
    let optim = config.optimizer.init();
    let Resumed {
        mut model,
        mut optim,
        mut state,
    } = match existing {
        Some(state) => load_checkpoint(out, state, model, optim)?,
        None => Resumed {
            model,
            optim,
            state: CheckpointState {
                epoch: 0,
                model_file: String::new(),
                optimizer_file: String::new(),
                best_epoch: 0,
                best_val_auc: f64::NEG_INFINITY,
                best_file: String::new(),
                history: Vec::new(),
                average_file: String::new(),
                average_updates: 0,
                restarts: 0,
            },
        },
    };
    let mut average = match config.weight_average {
        None => None,
        Some(_) if state.epoch > 0 && state.average_file.is_empty() => {
            // check_resumable has compared the configs: only an edited state gets here, and
            // averaging afresh from the resumed weights would mix two kinds of epochs.
            return Err(Error::run_dir(
                run_dir::checkpoint_path(out, run_dir::STATE_FILE),
                "the run averages its weights but its checkpoint holds no average to resume",
            ));
        }
        Some(decay) if state.average_file.is_empty() => Some(WeightAverage::new(decay)?),
        Some(decay) => {
            let path = run_dir::checkpoint_path(out, &state.average_file);
            let saved = run_dir::load_weights(config.model.init(&plain_device), &path)?;
            Some(WeightAverage::resumed(
                decay,
                &saved,
                state.average_updates,
            )?)
        }
    };
    write_json_atomic(&out.join(run_dir::CONFIG_FILE), config)?;
    // A decision belongs to the weights of the run's end: a resumed run (more epochs, a
    // better epoch to come) chooses it again when it ends, and until then has none.
    run_dir::remove_decision(out)?;
    if !state.history.is_empty() {
        // log.csv and loss.png are written after the commit: a kill in between leaves them an
        // epoch behind the state, and a resume with no epoch left to train would keep them so.
        write_log(&state.history, &out.join(run_dir::LOG_FILE))?;
        plot::write(&state.history, &out.join(run_dir::PLOT_FILE))?;
    }

    let head = config.model.architecture.head();
    let together = config.data.swap_pairs
        && config
            .data
            .swap_batching
            .together_for(config.model.architecture);
    let batcher = PairBatcher::new(device.clone());
    // Weight 1 leaves the loss as it always was (the plain mean), bit for bit.
    let weighted = config.hard_negative_weight != PAPER_HARD_NEGATIVE_WEIGHT;
    if weighted
        && !train_set
            .pairs
            .iter()
            .any(|p| p.kind == PairKind::ObjObjNeg)
    {
        reporter.warn(&format!(
            "hard-negative weight {}: the training pairs hold no obj-obj- pair (pairs \
             imported without their kind are unknown), so it changes nothing",
            config.hard_negative_weight
        ));
    }
    let first_epoch = state.epoch + 1;
    // Every epoch has as many batches (the same pairs, reshuffled), so a step's number, and
    // with it its learning rate, follows from the epoch and the batch alone.
    let steps_per_epoch = epoch_batches(
        train_set.len(),
        config.data.swap_pairs,
        together,
        config.batch_size,
        seed,
        0,
    )
    .len();
    let total_steps = steps_per_epoch * config.epochs;
    let mut stopped_early = false;
    let (mut epoch, mut trained_now) = (state.epoch, 0usize);
    while epoch < config.epochs {
        if options.stop_after.is_some_and(|n| trained_now >= n) {
            break;
        }
        if let Some(patience) = config.patience {
            if state.epoch - state.best_epoch >= patience {
                stopped_early = true;
                break;
            }
        }
        let started = Instant::now();
        device.seed(epoch_seed(seed, epoch));
        let batches = epoch_batches(
            train_set.len(),
            config.data.swap_pairs,
            together,
            config.batch_size,
            seed,
            epoch,
        );
        let bar = reporter.progress(
            &format!("epoch {}/{}", epoch + 1, config.epochs),
            batches.len() as u64,
        );
        let (mut loss_sum, mut right, mut seen) = (0.0f64, 0usize, 0usize);
        let mut last_rate = config.learning_rate;
        // One augmentation stream an epoch, apart from the shuffle's and the dropout's.
        let augment = &config.data.augment;
        let mut augment_rng = ChaCha8Rng::seed_from_u64(epoch_seed(seed, epoch) ^ AUGMENT_STREAM);
        for (step, batch_items) in (epoch * steps_per_epoch..).zip(&batches) {
            // Together, the batch's second half is its first half swapped, which
            // `forward_both_orders` computes from the first half alone.
            let given = if together {
                &batch_items[..batch_items.len() / 2]
            } else {
                &batch_items[..]
            };
            let pairs = pair_items(train_set, given);
            let changed: Vec<(Patch, Patch)> = if augment.is_active() {
                pairs
                    .iter()
                    .map(|p| {
                        (
                            augment.apply(p.a, &mut augment_rng),
                            augment.apply(p.b, &mut augment_rng),
                        )
                    })
                    .collect()
            } else {
                Vec::new()
            };
            let items: Vec<PairItem<'_>> = pairs
                .iter()
                .enumerate()
                .map(|(k, &p)| match changed.get(k) {
                    Some((a, b)) => PairItem {
                        a,
                        b,
                        label: p.label,
                    },
                    None => p,
                })
                .collect();
            let batch = batcher.batch(&items);
            let (logits, labels) = if together {
                let labels = Tensor::cat(vec![batch.labels.clone(), batch.labels], 0);
                (model.forward_both_orders(batch.a, batch.b), labels)
            } else {
                (model.forward(batch.a, batch.b), batch.labels)
            };
            let probs: Vec<f32> = model
                .match_probability(logits.clone().detach())
                .into_data()
                .iter::<f32>()
                .collect();
            let weights = weighted.then(|| {
                let kinds: Vec<PairKind> = given
                    .iter()
                    .map(|&(i, _)| train_set.pairs[i].kind)
                    .collect();
                // Together, the second half is the first's swaps: the same kinds again.
                let kinds = if together {
                    [kinds.as_slice(), kinds.as_slice()].concat()
                } else {
                    kinds
                };
                let w = hard_negative_weights(&kinds, config.hard_negative_weight);
                let n = w.len();
                Tensor::<1>::from_data(TensorData::new(w, [n]), &device)
            });
            let batch_loss = objective_loss(config.loss, head, logits, labels, weights, &device);
            let grads = GradientsParams::from_grads(batch_loss.backward(), &model);
            let rate = config
                .lr_schedule
                .rate(config.learning_rate, step, total_steps);
            last_rate = rate;
            model = optim.step(rate, model, grads);
            if let Some(average) = &mut average {
                average.update(&model)?;
            }

            let value: f32 = batch_loss.into_scalar();
            // Both orders of a pair carry its label.
            let item_labels = items.iter().map(|item| item.label);
            let item_labels: Vec<bool> = if together {
                item_labels.clone().chain(item_labels).collect()
            } else {
                item_labels.collect()
            };
            loss_sum += f64::from(value) * item_labels.len() as f64;
            right += probs
                .iter()
                .zip(&item_labels)
                .filter(|(&p, &label)| (p > 0.5) == label)
                .count();
            seen += item_labels.len();
            let rate = seen as f64 / started.elapsed().as_secs_f64().max(1e-9);
            bar.set_status(&format!(
                "epoch {}/{} loss {:.4} acc {:.3} {:.0} pairs/s",
                epoch + 1,
                config.epochs,
                loss_sum / seen as f64,
                right as f64 / seen as f64,
                rate
            ));
            bar.inc(1);
        }
        drop(bar);
        let train_seconds = started.elapsed().as_secs_f64();

        // Validation, the kept epoch and model.bpk see the averaged weights, if any.
        let inference = match &average {
            Some(average) => average.apply(model.valid())?,
            None => model.valid(),
        };
        let inference = match config.norm_statistics {
            NormStatistics::Running => inference,
            NormStatistics::Recomputed => {
                recompute_norm_statistics(inference, train_set, &batches, together, &plain_device)?
            }
        };
        let val_probs = predict(&inference, val_set, config.batch_size, &plain_device);
        let val_labels: Vec<bool> = val_set.pairs.iter().map(|p| p.label).collect();
        let val_kinds: Vec<PairKind> = val_set.pairs.iter().map(|p| p.kind).collect();
        let val_auc = metrics::auc(&val_probs, &val_labels).unwrap_or(0.5);
        let constant = constant_score(&val_probs);
        // A first epoch that ends no better than chance has collapsed too, if less visibly:
        // on the demo, a two-channel network's probabilities all within a hair of 0.5
        // (validation AUC 0.51 after an epoch, 0.500 on the test pairs).
        let collapsed = collapse_reason(&val_probs, &val_labels, val_auc);
        // Only a first epoch restarts: later, the epochs kept so far would be lost.
        if let Some(why) = collapsed.as_ref().filter(|_| epoch == 0) {
            if state.restarts < config.collapse_restarts {
                state.restarts += 1;
                seed = restart_seed(config.seed, state.restarts);
                reporter.warn(&format!(
                    "epoch 1: {why}: the network has collapsed; restarting from new weights \
                     (restart {} of at most {}, seed {seed})",
                    state.restarts, config.collapse_restarts
                ));
                device.seed(seed);
                model = config.model.init(&device);
                optim = config.optimizer.init();
                average = config.weight_average.map(WeightAverage::new).transpose()?;
                continue;
            }
            if constant.is_none() {
                // The constant case has its own warning below.
                reporter.warn(&format!(
                    "epoch 1: {why}: the network has collapsed and is kept{}; it seldom \
                     recovers, another training seed usually trains",
                    match config.collapse_restarts {
                        0 => String::new(),
                        n => format!(" (no restart left of {n})"),
                    }
                ));
            }
        }
        if let Some(score) = constant {
            reporter.warn(&format!(
                "epoch {}: all {} validation pairs score {score:.4} (validation AUC \
                 {val_auc:.4}): the network has collapsed to a constant and ranks nothing; \
                 it seldom recovers, another training seed usually trains",
                epoch + 1,
                val_probs.len()
            ));
        }
        let watch_auc = match &options.watch {
            Some(set) => {
                let probs = predict(&inference, set, config.batch_size, &plain_device);
                let labels: Vec<bool> = set.pairs.iter().map(|p| p.label).collect();
                metrics::auc(&probs, &labels)
            }
            None => None,
        };
        let record = EpochRecord {
            epoch: epoch + 1,
            train_loss: loss_sum / seen.max(1) as f64,
            train_accuracy: right as f64 / seen.max(1) as f64,
            val_loss: metrics::log_loss(&val_probs, &val_labels),
            val_accuracy: metrics::accuracy(&val_probs, &val_labels),
            val_auc,
            train_items: seen,
            train_pairs_per_s: seen as f64 / train_seconds.max(1e-9),
            seconds: started.elapsed().as_secs_f64(),
            watch_auc,
            last_learning_rate: Some(last_rate),
        };
        let watched = record.watch_auc.map_or_else(String::new, |a| {
            format!(" | watched AUC {a:.4} (not used for selection)")
        });
        // The validation accuracy by kind of pair: which kind a network fails, if any.
        let by_kind: Vec<String> = metrics::kind_accuracies(&val_probs, &val_labels, &val_kinds)
            .into_iter()
            .map(|(kind, right, n)| format!("{kind} {:.2}", right as f64 / n as f64))
            .collect();
        let by_kind = if by_kind.is_empty() {
            String::new()
        } else {
            format!(" ({})", by_kind.join(", "))
        };
        reporter.info(&format!(
            "epoch {}/{}: train loss {:.4} acc {:.3} ({:.0} pairs/s) | val loss {:.4} acc {:.3}{by_kind} AUC {:.4}{watched} | {:.0} s",
            record.epoch,
            config.epochs,
            record.train_loss,
            record.train_accuracy,
            record.train_pairs_per_s,
            record.val_loss,
            record.val_accuracy,
            record.val_auc,
            record.seconds
        ));

        let previous = state.files().map(str::to_owned);
        // The best weights go to the checkpoint folder under their epoch's name, and reach
        // model.bpk only after the state naming them is committed (see `publish_best`).
        if val_auc > state.best_val_auc {
            state.best_val_auc = val_auc;
            state.best_epoch = epoch + 1;
            state.best_file = run_dir::checkpoint_file("best", epoch + 1);
            let best_path = run_dir::checkpoint_path(out, &state.best_file);
            run_dir::save_weights(&inference, &best_path)?;
        }
        state.epoch = epoch + 1;
        state.model_file = run_dir::checkpoint_file("model", state.epoch);
        state.optimizer_file = run_dir::checkpoint_file("optimizer", state.epoch);
        state.history.push(record);
        let model_path = run_dir::checkpoint_path(out, &state.model_file);
        run_dir::save_weights(&model, &model_path)?;
        let optim_path = run_dir::checkpoint_path(out, &state.optimizer_file);
        write_bytes_atomic(&optim_path, &optimizer_to_bytes(&optim, &optim_path)?)?;
        if let Some(average) = &average {
            state.average_file = run_dir::checkpoint_file("average", state.epoch);
            state.average_updates = average.updates();
            let average_path = run_dir::checkpoint_path(out, &state.average_file);
            run_dir::save_weights(&inference, &average_path)?;
        }
        run_dir::write_state(out, &state)?;
        publish_best(out, &state)?;
        // Only now, with the new checkpoint committed, is the previous one unneeded.
        let keep = state.files();
        for old in previous {
            if !old.is_empty() && !keep.contains(&old.as_str()) {
                let path = run_dir::checkpoint_path(out, &old);
                std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
            }
        }
        write_log(&state.history, &out.join(run_dir::LOG_FILE))?;
        plot::write(&state.history, &out.join(run_dir::PLOT_FILE))?;
        epoch += 1;
        trained_now += 1;
    }
    // The descriptor network's decision distance, from the weights kept, once the run has
    // ended (a stopped run decides at half the margin until it is resumed to its end).
    let ended = stopped_early || state.epoch >= config.epochs;
    let decision = if ended && head == Head::Distance {
        let path = out.join(run_dir::WEIGHTS_FILE);
        let kept = run_dir::load_weights(config.model.init(&plain_device), &path)?;
        let d = distances(&kept, val_set, config.batch_size, &plain_device);
        let labels: Vec<bool> = val_set.pairs.iter().map(|p| p.label).collect();
        let decision =
            choose_decision_distance(&d, &labels).map(|(t, accuracy)| run_dir::Decision {
                decision_distance: t,
                validation_pairs: labels.len(),
                validation_accuracy: accuracy,
            });
        if decision.is_none() {
            reporter.warn(&format!(
                "no decision distance: the {} validation pairs' distances do not differ, so \
                 the network decides at half the margin ({DEFAULT_DECISION_DISTANCE})",
                labels.len()
            ));
        }
        if let Some(decision) = &decision {
            run_dir::write_decision(out, decision)?;
            reporter.info(&format!(
                "decision distance {:.3} (validation accuracy {:.3}; half the margin is {})",
                decision.decision_distance, decision.validation_accuracy, DEFAULT_DECISION_DISTANCE
            ));
        }
        decision
    } else {
        None
    };
    Ok(TrainingSummary {
        history: state.history,
        best_epoch: state.best_epoch,
        best_val_auc: state.best_val_auc,
        stopped_early,
        first_epoch,
        restarts: state.restarts,
        decision,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tensor2(rows: &[[f32; 2]], device: &Device) -> Tensor<2> {
        let flat: Vec<f32> = rows.iter().flatten().copied().collect();
        Tensor::from_data(TensorData::new(flat, [rows.len(), 2]), device)
    }

    fn column(values: &[f32], device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(values.to_vec(), [values.len(), 1]), device)
    }

    fn ints(values: &[i64], device: &Device) -> Tensor<1, Int> {
        Tensor::from_data(TensorData::new(values.to_vec(), [values.len()]), device)
    }

    fn floats(values: &[f32], device: &Device) -> Tensor<1> {
        Tensor::from_data(TensorData::new(values.to_vec(), [values.len()]), device)
    }

    fn value(t: Tensor<1>) -> f32 {
        t.into_scalar()
    }

    #[test]
    fn weighted_losses_are_weighted_means_of_each_pairs_loss() {
        let device = Device::flex();
        // Class: logits (0, ln 3) are softmax (1/4, 3/4); label 1 costs -ln 3/4 = 0.287682,
        // label 0 costs ln 4 = 1.386294; weights 1 and 2: (0.287682 + 2 * 1.386294) / 3.
        let l3 = 3.0f32.ln();
        let class = loss(
            Head::Class,
            tensor2(&[[0.0, l3], [0.0, l3]], &device),
            ints(&[1, 0], &device),
            Some(floats(&[1.0, 2.0], &device)),
            &device,
        );
        assert!((value(class) - 1.020_09).abs() < 1e-5);
        // Score: logit 2 costs ln(1 + e^-2) = 0.126928 for a match, 2.126928 for none;
        // logits of +-100 cost 100 without overflow. Weights 3, 1, 1, 1.
        let score = loss(
            Head::Score,
            column(&[2.0, 2.0, 100.0, -100.0], &device),
            ints(&[1, 0, 0, 1], &device),
            Some(floats(&[3.0, 1.0, 1.0, 1.0], &device)),
            &device,
        );
        let want = (3.0 * 0.126_928 + 2.126_928 + 100.0 + 100.0) / 6.0;
        assert!((value(score) - want).abs() < 1e-4, "{want}");
        // Distance (margin 1): d = 0.5 costs 0.25 as a match and (1 - 0.5)^2 = 0.25 as
        // none, d = 0.2 as none (0.8)^2 = 0.64, d = 1.5 as none 0; weights 1, 1, 2, 4.
        let distance = loss(
            Head::Distance,
            column(&[0.5, 0.5, 0.2, 1.5], &device),
            ints(&[1, 0, 0, 0], &device),
            Some(floats(&[1.0, 1.0, 2.0, 4.0], &device)),
            &device,
        );
        assert!((value(distance) - (0.25 + 0.25 + 2.0 * 0.64) / 8.0).abs() < 1e-6);
    }

    #[test]
    fn hinge_losses_cost_pairs_inside_the_margin_only() {
        let device = Device::flex();
        // Score: a match at logit 2 is beyond the margin (0), one at 0.5 costs 0.5; a
        // non-match at -3 costs 0, one at 0.5 costs 1.5: mean 0.5, weights 1, 1, 1, 2
        // give (0.5 + 2 * 1.5) / 5 = 0.7.
        let logits = [2.0f32, 0.5, -3.0, 0.5];
        let labels = [1i64, 1, 0, 0];
        let plain = objective_loss(
            Loss::Hinge,
            Head::Score,
            column(&logits, &device),
            ints(&labels, &device),
            None,
            &device,
        );
        assert!((value(plain) - 0.5).abs() < 1e-6);
        let weighted = objective_loss(
            Loss::Hinge,
            Head::Score,
            column(&logits, &device),
            ints(&labels, &device),
            Some(floats(&[1.0, 1.0, 1.0, 2.0], &device)),
            &device,
        );
        assert!((value(weighted) - 0.7).abs() < 1e-6);
        // Class: the margin is logit 1 less logit 0. (1, 3) is +2: a match costs 0, a
        // non-match 3; (0.25, 0) is -0.25: a match costs 1.25. Mean (0 + 3 + 1.25) / 3.
        let class = objective_loss(
            Loss::Hinge,
            Head::Class,
            tensor2(&[[1.0, 3.0], [1.0, 3.0], [0.25, 0.0]], &device),
            ints(&[1, 0, 1], &device),
            None,
            &device,
        );
        assert!((value(class) - 4.25 / 3.0).abs() < 1e-6);
        // The paper's objective is `loss` itself.
        let paper = objective_loss(
            Loss::Paper,
            Head::Score,
            column(&[2.0], &device),
            ints(&[0], &device),
            None,
            &device,
        );
        assert!((value(paper) - 2.126_928).abs() < 1e-5);
    }

    #[test]
    fn unit_weights_give_the_unweighted_loss() {
        let device = Device::flex();
        let labels = [1i64, 0, 0, 1, 1];
        let ones = [1.0f32; 5];
        let class = [
            [0.3, -1.2],
            [2.0, 0.5],
            [-0.7, 0.1],
            [4.0, -3.0],
            [0.0, 0.0],
        ];
        let score = [0.4f32, -2.5, 7.0, -0.1, 1.3];
        let distance = [0.1f32, 0.9, 1.4, 0.3, 0.0];
        for (head, logits) in [
            (Head::Class, tensor2(&class, &device)),
            (Head::Score, column(&score, &device)),
            (Head::Distance, column(&distance, &device)),
        ] {
            let plain = value(loss(
                head,
                logits.clone(),
                ints(&labels, &device),
                None,
                &device,
            ));
            let weighted = value(loss(
                head,
                logits,
                ints(&labels, &device),
                Some(floats(&ones, &device)),
                &device,
            ));
            assert!(
                (plain - weighted).abs() < 1e-6,
                "{head:?}: {plain} {weighted}"
            );
        }
    }

    #[test]
    fn only_obj_obj_negatives_are_weighted() {
        let kinds = [
            PairKind::ObjObjPos,
            PairKind::ObjObjNeg,
            PairKind::ObjBgNeg,
            PairKind::Unknown,
            PairKind::ObjObjNeg,
        ];
        assert_eq!(
            hard_negative_weights(&kinds, 2.5),
            vec![1.0, 2.5, 1.0, 1.0, 2.5]
        );
    }

    #[test]
    fn a_constant_score_is_found_and_varied_scores_are_not() {
        assert_eq!(constant_score(&[0.98, 0.98, 0.98]), Some(0.98));
        // Within a millionth: float noise of a constant network.
        assert_eq!(constant_score(&[0.5, 0.500_000_5]), Some(0.5));
        assert_eq!(constant_score(&[0.5, 0.5001]), None);
        assert_eq!(constant_score(&[]), None);
        assert_eq!(constant_score(&[f32::NAN, f32::NAN]), None);
        assert_eq!(constant_score(&[0.5, f32::NAN, 0.5]), None);
        // One pair cannot tell a constant network from any other.
        assert_eq!(constant_score(&[0.7]), None);
    }

    fn config(augment: AugmentConfig) -> TrainingConfig {
        let mut data = DataConfig::new("t.pairs".into(), "v.pairs".into(), 10, 4);
        data.augment = augment;
        TrainingConfig::paper(
            ModelConfig::new(crate::model::Architecture::TwoChanClass),
            data,
        )
    }

    fn saved(config: &TrainingConfig) -> serde_json::Value {
        serde_json::from_str(&serde_json::to_string(config).unwrap()).unwrap()
    }

    #[test]
    fn resuming_reads_a_run_without_init_as_burns_default_init() {
        let dir = Path::new("run");
        let plain = config(AugmentConfig::none());
        let mut glorot = plain.clone();
        glorot.model.init = crate::model::Init::Glorot;
        // A config.json written before `--init` existed has no model.init: it started
        // from burn's weights, so it resumes under the default and not under another.
        let mut old = saved(&plain);
        old["model"].as_object_mut().unwrap().remove("init");
        check_resumable(&old, &plain, dir).unwrap();
        let e = check_resumable(&old, &glorot, dir).unwrap_err();
        assert!(e.to_string().contains("/model"), "{e}");
        check_resumable(&saved(&glorot), &glorot, dir).unwrap();
        // Nor had it a width or batch normalisation: width 1, none.
        for key in ["width", "batch_norm"] {
            old["model"].as_object_mut().unwrap().remove(key);
        }
        check_resumable(&old, &plain, dir).unwrap();
        let mut wide = plain.clone();
        wide.model.width = 2;
        let mut normalised = plain.clone();
        normalised.model.batch_norm = true;
        for other in [wide, normalised] {
            let e = check_resumable(&old, &other, dir).unwrap_err();
            assert!(e.to_string().contains("/model"), "{e}");
        }
        // Nor the tower or loss options: the paper's four stages and its loss.
        old["model"].as_object_mut().unwrap().remove("stages");
        old.as_object_mut().unwrap().remove("loss");
        check_resumable(&old, &plain, dir).unwrap();
        let mut deep = plain.clone();
        deep.model.stages = crate::model::Stages::Five3x3;
        let e = check_resumable(&old, &deep, dir).unwrap_err();
        assert!(e.to_string().contains("/model"), "{e}");
        let hinge = plain.clone().with_loss(Loss::Hinge);
        let e = check_resumable(&old, &hinge, dir).unwrap_err();
        assert!(e.to_string().contains("/loss"), "{e}");
        check_resumable(&saved(&hinge), &hinge, dir).unwrap();
    }

    #[test]
    fn resuming_reads_a_run_without_a_schedule_as_constant_and_a_cosine_one_at_its_length() {
        let dir = Path::new("run");
        let constant = config(AugmentConfig::none());
        let cosine = constant.clone().with_lr_schedule(LrSchedule::Cosine);
        // A config.json written before `--lr-schedule` existed trained at a constant rate.
        let mut old = saved(&constant);
        old.as_object_mut().unwrap().remove("lr_schedule");
        check_resumable(&old, &constant, dir).unwrap();
        let e = check_resumable(&old, &cosine, dir).unwrap_err();
        assert!(e.to_string().contains("/lr_schedule"), "{e}");
        // A constant run may go on for more epochs; a cosine one may not.
        check_resumable(&saved(&constant), &constant.clone().with_epochs(9), dir).unwrap();
        check_resumable(&saved(&cosine), &cosine, dir).unwrap();
        let e = check_resumable(&saved(&cosine), &cosine.clone().with_epochs(9), dir).unwrap_err();
        assert!(e.to_string().contains("/epochs was 5 and is now 9"), "{e}");
    }

    #[test]
    fn resuming_checks_the_augmentation_and_reads_old_runs_as_none() {
        let dir = Path::new("run");
        let plain = config(AugmentConfig::none());
        let flip = config(AugmentConfig::new().with_flip(true));
        check_resumable(&saved(&plain), &plain, dir).unwrap();
        let e = check_resumable(&saved(&plain), &flip, dir).unwrap_err();
        assert!(e.to_string().contains("/data/augment"), "{e}");
        // A config.json written before augmentation existed has no such key: it was none.
        let mut old = saved(&plain);
        old["data"].as_object_mut().unwrap().remove("augment");
        check_resumable(&old, &plain, dir).unwrap();
        assert!(check_resumable(&old, &flip, dir).is_err());
        // A shift and gain are saved without a speckle field, as before speckle existed:
        // they resume as the same shift and gain, and not with speckle.
        let shifted = AugmentConfig::new().with_shift(4).with_gain(0.2);
        let old = saved(&config(shifted.clone()));
        assert!(old["data"]["augment"].get("speckle").is_none());
        check_resumable(&old, &config(shifted.clone()), dir).unwrap();
        let e = check_resumable(&old, &config(shifted.with_speckle(Some(0.1))), dir).unwrap_err();
        assert!(e.to_string().contains("/data/augment"), "{e}");
    }

    #[test]
    fn resuming_compares_what_the_swap_batching_does_to_this_network() {
        let dir = Path::new("run");
        let with = |architecture: Architecture, batching: SwapBatching| {
            let mut c = config(AugmentConfig::none());
            c.model.architecture = architecture;
            c.data.swap_batching = batching;
            c
        };
        let two = |b| with(Architecture::TwoChanClass, b);
        let siamese = |b| with(Architecture::SiameseClass, b);
        // siamese-together batches two-chan-class apart: either resumes the other.
        let apart = saved(&two(SwapBatching::Apart));
        check_resumable(&apart, &two(SwapBatching::SiameseTogether), dir).unwrap();
        let e = check_resumable(&apart, &two(SwapBatching::Together), dir).unwrap_err();
        assert!(e.to_string().contains("/data/swap_batching"), "{e}");
        // Not so siamese-class.
        let apart = saved(&siamese(SwapBatching::Apart));
        let e = check_resumable(&apart, &siamese(SwapBatching::SiameseTogether), dir).unwrap_err();
        assert!(
            e.to_string()
                .contains("was apart and is now siamese-together"),
            "{e}"
        );
        // A config.json written before the setting existed batched apart.
        let mut old = apart;
        old["data"].as_object_mut().unwrap().remove("swap_batching");
        check_resumable(&old, &siamese(SwapBatching::Apart), dir).unwrap();
        assert!(check_resumable(&old, &siamese(SwapBatching::Together), dir).is_err());
        // An unknown value is refused by name.
        old["data"]["swap_batching"] = serde_json::json!("sideways");
        let e = check_resumable(&old, &siamese(SwapBatching::Apart), dir).unwrap_err();
        assert!(
            e.to_string()
                .contains("\"sideways\" is not a swap batching"),
            "{e}"
        );
    }

    #[test]
    fn epoch_order_swaps_every_pair_once_and_depends_on_seed_and_epoch() {
        let order = epoch_order(5, true, 7, 0);
        assert_eq!(order.len(), 10);
        let mut sorted = order.clone();
        sorted.sort();
        let expected: Vec<(usize, bool)> = (0..5).flat_map(|i| [(i, false), (i, true)]).collect();
        assert_eq!(sorted, expected);
        assert_eq!(order, epoch_order(5, true, 7, 0));
        assert_ne!(order, epoch_order(5, true, 7, 1));
        assert_ne!(order, epoch_order(5, true, 8, 0));
        assert_eq!(epoch_order(5, false, 7, 0).len(), 5);
    }

    #[test]
    fn siamese_together_batches_the_siamese_classifiers_together_only() {
        let together: Vec<Architecture> = Architecture::ALL
            .into_iter()
            .filter(|&a| SwapBatching::SiameseTogether.together_for(a))
            .collect();
        assert_eq!(
            together,
            [Architecture::SiameseClass, Architecture::SiameseScore]
        );
        assert!(Architecture::ALL.into_iter().all(
            |a| SwapBatching::Together.together_for(a) && !SwapBatching::Apart.together_for(a)
        ));
    }

    #[test]
    fn batches_apart_are_the_shuffle_cut_and_together_a_group_and_its_swaps() {
        let apart = epoch_batches(5, true, false, 4, 7, 0);
        let order = epoch_order(5, true, 7, 0);
        assert_eq!(apart.iter().map(Vec::len).collect::<Vec<_>>(), [4, 4, 2]);
        assert_eq!(apart.concat(), order);

        // 5 pairs in groups of 4 / 2 = 2: batches of 4, 4 and 2 items.
        let together = epoch_batches(5, true, true, 4, 7, 0);
        assert_eq!(together.iter().map(Vec::len).collect::<Vec<_>>(), [4, 4, 2]);
        let pairs: Vec<usize> = epoch_order(5, false, 7, 0)
            .iter()
            .map(|&(i, _)| i)
            .collect();
        let (p, q) = (pairs[0], pairs[1]);
        assert_eq!(together[0], [(p, false), (q, false), (p, true), (q, true)]);
        for batch in &together {
            let (given, swapped) = batch.split_at(batch.len() / 2);
            assert!(given.iter().all(|&(_, s)| !s));
            assert_eq!(
                swapped.to_vec(),
                given.iter().map(|&(i, _)| (i, true)).collect::<Vec<_>>()
            );
        }
        // Every pair once each way, as apart.
        let mut all = together.concat();
        all.sort();
        let mut sorted = order;
        sorted.sort();
        assert_eq!(all, sorted);
        // Without swaps there is nothing to batch together.
        assert_eq!(
            epoch_batches(5, false, true, 4, 7, 0),
            epoch_batches(5, false, false, 4, 7, 0)
        );
    }

    #[test]
    fn the_decision_distance_is_the_most_accurate_midpoint_nearest_half_the_margin() {
        // Distances 0.1 (match), 0.2 (match), 0.3 (non), 0.6 (match), 0.7 (non).
        // Midpoints: 0.15 -> 3 right (0.1; 0.3, 0.7), 0.25 -> 4, 0.45 -> 3, 0.65 -> 4.
        // 0.25 and 0.65 tie at 4/5; 0.65 is nearer half the margin (0.15 against 0.25).
        let d = [0.6, 0.1, 0.7, 0.3, 0.2];
        let y = [true, true, false, false, true];
        let (t, acc) = choose_decision_distance(&d, &y).unwrap();
        assert!((t - 0.65).abs() < 1e-6, "{t}");
        assert_eq!(acc, 0.8);
        // Everything below half the margin, matches nearer: between the classes.
        let (t, acc) =
            choose_decision_distance(&[0.05, 0.1, 0.3, 0.4], &[true, true, false, false]).unwrap();
        assert!((t - 0.2).abs() < 1e-6 && acc == 1.0, "{t} {acc}");
        // Ties in distance move together; one distinct distance gives no midpoint.
        assert_eq!(choose_decision_distance(&[0.3, 0.3], &[true, false]), None);
        assert_eq!(choose_decision_distance(&[], &[]), None);
        // A distance that is not finite counts as wrong: 0.1 and 0.3 right of three, 2/3.
        let (t, acc) =
            choose_decision_distance(&[0.1, f32::NAN, 0.3], &[true, true, false]).unwrap();
        assert!(
            (t - 0.2).abs() < 1e-6 && (acc - 2.0 / 3.0).abs() < 1e-12,
            "{t} {acc}"
        );
    }

    #[test]
    fn a_collapse_is_one_score_or_an_auc_within_chance() {
        let labels: Vec<bool> = (0..400).map(|i| i % 2 == 0).collect();
        // One score for all: collapsed whatever the AUC says (ties give 0.5).
        let why = collapse_reason(&[0.98; 400], &labels, 0.5).unwrap();
        assert!(
            why.contains("all 400 validation pairs score 0.9800"),
            "{why}"
        );
        // 200 and 200 pairs: chance reaches 0.5 + 0.0578 (metrics' hand-computed margin).
        let varied: Vec<f32> = (0..400).map(|i| i as f32 / 400.0).collect();
        let why = collapse_reason(&varied, &labels, 0.557).unwrap();
        assert!(why.contains("within two standard errors (0.0578)"), "{why}");
        assert!(collapse_reason(&varied, &labels, 0.559).is_none());
        // An AUC far below chance ranks the pairs backwards: collapsed too.
        assert!(collapse_reason(&varied, &labels, 0.2).is_some());
        // One class only: no chance level to compare with.
        assert!(collapse_reason(&varied, &[true; 400], 0.5).is_none());
    }

    #[test]
    fn a_run_keeps_its_seed_until_it_restarts_and_restarts_draw_apart() {
        assert_eq!(restart_seed(7, 0), 7);
        assert_eq!(restart_seed(7, 1), 7u64.wrapping_add(0xD1B5_4A32_D192_ED03));
        // 2 * 0xD1B5... wraps past 2^64: 0x1A36A9465A325DA06 - 2^64 = 0xA36A9465A325DA06.
        assert_eq!(restart_seed(7, 2), 7 + 0xA36A_9465_A325_DA06);
        let restarted = [restart_seed(7, 1), restart_seed(7, 2)];
        for other in [
            6,
            8,
            9,
            epoch_seed(7, 0),
            epoch_seed(7, 1),
            epoch_seed(8, 0),
        ] {
            assert!(!restarted.contains(&other), "{other}");
        }
    }

    #[test]
    fn epoch_seeds_differ() {
        assert_ne!(epoch_seed(1, 0), epoch_seed(1, 1));
        assert_ne!(epoch_seed(1, 0), 1);
    }
}
