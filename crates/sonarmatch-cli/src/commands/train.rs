//! `sonarmatch train`: train one of the paper's four networks, or the descriptor network,
//! on a pair file.

use std::path::PathBuf;

use anyhow::Context;
use sonarmatch::core::fit::{Fit, FitData, ParamGuard};
use sonarmatch::core::pairs::format;
use sonarmatch::core::TestViews;
use sonarmatch::nets::augment::AugmentConfig;
use sonarmatch::nets::model::{Init, Input, PairFeatures, Stages};
use sonarmatch::nets::{
    DeviceKind, Loss, LrSchedule, NormStatistics, SwapBatching, TrainingSummary,
};
use sonarmatch::FitSpec;

use crate::reporter::Terminal;
use crate::values::{self, ModelChoice};

/// Train a matching network (Adam, every pair also swapped unless --no-swap, early stopping
/// on validation AUC) and write a run directory that `score`, `evaluate` and `--scorer` accept.
///
/// Input patches are scaled to [0, 1] (grey value / 255). The run directory receives
/// config.json, model.bpk (weights of the epoch with the best validation AUC), log.csv
/// (one row an epoch), loss.png (training and validation loss) and a checkpoint after
/// every epoch, so that `--resume` continues a killed run from its last complete epoch.
///
/// Examples:
///   sonarmatch train --model two-chan-class --train d/train.pairs --val d/val.pairs --out runs/2ch
///   sonarmatch train --model best --train d/train.pairs --val d/val.pairs --out runs/best
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Network (the paper's section III-B), or `best`: the best recipe measured on the real
    /// data's unseen classes (two-chan-class --batch-norm, --epochs 1, --lr-schedule cosine,
    /// --weight-average 0.998, --test-views mirrored; 0.944 ± 0.010 AUC over nine seeds,
    /// docs/results/ablations.md), or `best-descriptor`: the same schedule on
    /// siamese-descriptor without dropout, whose runs also give descriptors (`embed`,
    /// `index`; 0.939 ± 0.013 over six seeds, S 0.975-0.979; three runs of each as one
    /// `ensemble:` scorer 0.952).
    /// Options given with a preset change its settings (`best` without the weight average
    /// is --model two-chan-class --batch-norm --epochs 1 --lr-schedule cosine --test-views
    /// mirrored).
    #[arg(long, value_parser = values::train_models())]
    pub model: ModelChoice,
    /// Training pairs (a `.pairs` file from `sonarmatch pairs`).
    #[arg(long, value_name = "FILE.pairs")]
    pub train: PathBuf,
    /// Validation pairs, for early stopping and for choosing the epoch kept.
    #[arg(long, value_name = "FILE.pairs")]
    pub val: PathBuf,
    /// Run directory to create (or to continue with --resume).
    #[arg(long, value_name = "RUN_DIR")]
    pub out: PathBuf,
    /// Most epochs to train [default: 5, the paper's; 1 for the presets].
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Pairs per batch (the paper's 128).
    #[arg(long, default_value_t = 128)]
    pub batch: usize,
    /// Adam's learning rate. The paper states 0.1, the author's code of the time uses
    /// Adam's default 1e-3, which PROTOCOL.md adopts.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// How the learning rate moves over the run: constant (the paper's) or cosine (from
    /// --lr at the first step along a half cosine towards zero, reached a step after the
    /// last epoch's last step, whether or not --patience stops the run earlier; a cosine
    /// run resumes only with the same --epochs). On the real data's unseen classes cosine
    /// raised the descriptor recipe's AUC on five of six seeds (docs/results/ablations.md)
    /// [default: constant; cosine for the presets].
    #[arg(long, value_parser = values::lr_schedules())]
    pub lr_schedule: Option<LrSchedule>,
    /// Stop after this many epochs without a better validation AUC (default: train every
    /// epoch; the best one is kept either way).
    #[arg(long)]
    pub patience: Option<usize>,
    /// Seed of the initial weights, the per-epoch shuffles and the dropout masks.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Backend: cpu (burn's pure-Rust flex) or wgpu (GPU; needs a build with
    /// `--features wgpu`).
    #[arg(long, default_value = "cpu", value_parser = values::devices())]
    pub device: DeviceKind,
    /// Initial weights: default (burn's, as PyTorch's: Kaiming uniform
    /// with a = sqrt(5)), glorot (Glorot-uniform weights and zero biases, as Keras in 2017)
    /// he (He-uniform weights for ReLU, variance 2 / fan_in, and zero biases) or
    /// siamese-he (he for siamese-class and siamese-score, default for the others: the
    /// demo's).
    #[arg(long, default_value = "default", value_parser = values::inits())]
    pub init: Init,
    /// Where each pair's swapped copy is batched: apart (anywhere in the epoch's shuffle,
    /// the committed reports' recipe), together (in its pair's batch, so the siamese
    /// networks pass each patch through their branch once for both orders: half the work;
    /// needs an even --batch) or siamese-together (together for siamese-class and
    /// siamese-score, apart for the others: the demo's).
    #[arg(long, default_value = "apart", value_parser = values::swap_batchings())]
    pub swap_batching: SwapBatching,
    /// Train on each pair as given only, without its swapped copy (B, A): half the items
    /// an epoch. The paper swaps every pair so that an order-sensitive network learns both
    /// orders; siamese-descriptor's distance is symmetric, so without augmentation, dropout
    /// or batch normalisation a swapped copy repeats its pair's loss to the last bit.
    /// There is then nothing for a --swap-batching that batches swaps together.
    #[arg(long, overrides_with = "swap")]
    pub no_swap: bool,
    /// Train on each pair and its swapped copy (the paper's, and the default): undoes a
    /// --no-swap given before it.
    #[arg(long, overrides_with = "no_swap")]
    pub swap: bool,
    #[command(flatten)]
    pub augment: AugmentArgs,
    /// Validate, keep and publish a moving average of the weights rather than the last
    /// step's (Polyak averaging, bias-corrected; training itself is unchanged). Each step
    /// moves the average by about 1 - DECAY, so it spans about the last 1 / (1 - DECAY)
    /// steps (all so far, as a plain mean, until there are that many): 0.99 the last hundred
    /// or so of the real data's 678 steps an epoch, 0.998 most of the epoch. Off by default,
    /// as in the paper (0.998 for the presets).
    #[arg(long, value_name = "DECAY")]
    pub weight_average: Option<f64>,
    /// The views of each pair the trained network scores wherever the run is loaded
    /// (`score`, `evaluate`, ensembles, `embed`, `export`, Python): plain; mirrored (also
    /// both patches mirrored left to right, the two scores averaged, as `--scorer
    /// mirrored:RUN` does; on the real data's unseen classes it raised the descriptor
    /// network's AUC on each of six seeds, on its training classes it cost 0.009); or
    /// mirrored-both-orders (each of those in both orders too, four scores, as `--scorer
    /// mirrored:both-orders:RUN`: for the order-sensitive networks; on the unseen classes
    /// two-chan-class 0.900 against 0.893 mirrored and 0.862 plain over six seeds, on its
    /// training classes 0.945 against 0.951 plain; refused for siamese-descriptor,
    /// symmetric already). Training and validation (the epoch kept, the descriptor network's decision
    /// distance) see the pairs as they are [default: plain; mirrored for the presets].
    #[arg(long, value_parser = values::test_views())]
    pub test_views: Option<TestViews>,
    /// Start again from new weights (a seed derived from --seed) when the first epoch ends
    /// collapsed: every validation pair at one score, or a validation AUC within two
    /// standard errors of chance (0.058 on 200 matches and 200 non-matches); such a network
    /// seldom recovers. At most this many times; the last start is kept, with a warning, if
    /// it collapses too. The restarts are in checkpoint/state.json and a resumed run keeps
    /// them. 0 by default, as in the paper (2 in the demo and `reproduce --quick`, where one
    /// seed of five had two networks collapse).
    #[arg(long, value_name = "N")]
    pub collapse_restarts: Option<u32>,
    /// Weight of each obj-obj- training pair (two objects of different classes) in the
    /// loss, every other pair weighing 1. Algorithm 1 draws two obj-obj+ pairs for each
    /// obj-obj-, so a network that tells objects from background but not yet one class from
    /// another does best calling every two objects a match; 2 takes that prior away, and
    /// in the demo overshot (no pair of two objects called a match): 1.5 is the demo's.
    /// 1 by default, as in the paper.
    #[arg(long, value_name = "W")]
    pub hard_negative_weight: Option<f64>,
    /// What training minimises: paper (cross-entropy for the class and score networks, as
    /// the paper; the descriptor network's contrastive loss) or hinge (max(0, 1 - y m) on
    /// the margin m, the score logit or the class head's match logit less its no-match
    /// logit, y = +1 for a match and -1 for none: pairs beyond the margin cost nothing;
    /// refused for siamese-descriptor) [default: paper].
    #[arg(long, value_parser = values::losses())]
    pub loss: Option<Loss>,
    /// Dropout probability after every hidden FC layer, in [0, 1): the paper's 0.5 by
    /// default. Dropout slows learning for regularisation's sake; on a short budget (the
    /// demo's two epochs) it can cost more than it saves.
    #[arg(long, value_name = "P")]
    pub dropout: Option<f64>,
    /// Every conv stage's filters times N (1 to 8; the FC layers keep their widths): 2
    /// makes two-chan-class Conv32-Conv64-Conv64-Conv32, about 3.6 times the
    /// arithmetic. 1, the paper's networks, by default.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub width: usize,
    /// Batch normalisation after every conv stage's pooling (not in the paper; off by
    /// default, on in `best`), its statistics recomputed for the kept weights after every
    /// epoch unless --norm-statistics running. Refused by `mc-dropout:` scorers.
    #[arg(long)]
    pub batch_norm: bool,
    /// What a two-channel network's conv layers see: whole (both 96x96 patches as two
    /// channels, the paper's) or central-surround (two streams of three conv stages: both
    /// patches' central 48x48, and both whole patches averaged down to 48x48, as Zagoruyko
    /// and Komodakis's two-stream network; about a third of the convolutions). Refused for
    /// the siamese networks [default: whole].
    #[arg(long, value_parser = values::inputs())]
    pub input: Option<Input>,
    /// A two-channel network's conv tower: four-5x5 (the paper's four stages of 5x5
    /// convolutions) or five-3x3 (five stages of 3x3, Conv16-Conv32-Conv64-Conv64-Conv64,
    /// each followed by ReLU and 2x2 max-pooling down to a 1x1 map: deeper, with smaller
    /// kernels, about 60% of the arithmetic). Two-channel networks on the whole patches
    /// only [default: four-5x5].
    #[arg(long, value_parser = values::stages())]
    pub stages: Option<Stages>,
    /// What a siamese classifier's FC layers read of its two branch outputs fa and fb:
    /// concat ([fa, fb], the paper's) or diff-product ([|fa - fb|, fa * fb], element-wise:
    /// the same for a pair in either order, so a swapped copy is its pair's input again,
    /// in the same batch with --swap-batching siamese-together; not in the paper; both-orders
    /// test views are refused for it). siamese-class and siamese-score only [default: concat].
    #[arg(long, value_parser = values::pair_features())]
    pub pair_features: Option<PairFeatures>,
    /// The statistics a --batch-norm network normalises with once trained (validation,
    /// model.bpk, inference, export): running (burn's moving average of the training
    /// batches' statistics, mostly the last ten or so steps' raw weights', averaged with
    /// the weights under --weight-average) or recomputed (needs --batch-norm or `best`: after every
    /// epoch, from the epoch's first batches, unaugmented, until 8,192 training items (64
    /// batches of 128), under the weights validation sees: the weight average's, where
    /// there is one, as stochastic weight averaging does). On `best`'s schedule, six
    /// seeds, the real data's unseen classes: 0.950 ± 0.008 AUC recomputed, 0.922 ± 0.028
    /// running, 0.904 ± 0.019 without normalisation (docs/results/ablations.md) [default:
    /// recomputed with --batch-norm and in `best`].
    #[arg(long, value_parser = values::norm_statistics())]
    pub norm_statistics: Option<NormStatistics>,
    /// Diagnostic: after every epoch also log the AUC on these pairs (watch_auc in log.csv
    /// and on the terminal), e.g. the test pairs, to study how well the validation pairs
    /// pick the epoch. Never used to choose the epoch kept or to stop.
    #[arg(long, value_name = "FILE.pairs")]
    pub watch: Option<PathBuf>,
    /// Continue the run in --out from its last complete epoch (same settings required).
    #[arg(long)]
    pub resume: bool,
}

/// Training-time augmentation of each patch (none by default, as in the paper); the two
/// patches of a pair are changed independently, validation and test patches never.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct AugmentArgs {
    /// Mirror each training patch left-right with probability 1/2 (the sonar fan is
    /// symmetric about its centre line; vertical flips are not offered: range is not).
    #[arg(long)]
    pub augment_flip: bool,
    /// Shift each training patch by up to this many pixels in x and y (edges repeated).
    #[arg(long, default_value_t = 0, value_name = "PIXELS")]
    pub augment_shift: usize,
    /// Scale each training patch's grey values by a factor in [1 - G, 1 + G].
    #[arg(long, default_value_t = 0.0, value_name = "G")]
    pub augment_gain: f32,
    /// Multiply each pixel of each training patch by its own factor, uniform with mean 1
    /// and standard deviation S (at most 0.5): speckle, the grain of a coherent image,
    /// which differs from look to look.
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    pub augment_speckle: f32,
}

impl AugmentArgs {
    /// The library's (unchecked) augmentation settings.
    pub fn config(&self) -> AugmentConfig {
        AugmentConfig::new()
            .with_flip(self.augment_flip)
            .with_shift(self.augment_shift)
            .with_gain(self.augment_gain)
            .with_speckle((self.augment_speckle != 0.0).then_some(self.augment_speckle))
    }
}

/// The command line as the library's unchecked fit: the network's defaults or the
/// preset's settings, then every option given on top.
pub fn spec(args: &Args) -> FitSpec {
    let mut spec = match args.model {
        ModelChoice::Network(method) => FitSpec::defaults(method, args.seed),
        ModelChoice::Preset(preset) => preset.spec(args.seed),
    };
    if let FitSpec::Network(n) = &mut spec {
        n.config.model.init = args.init;
        n.config.data.augment = args.augment.config();
        n.config.data.swap_batching = args.swap_batching;
        if args.no_swap {
            n.config.data.swap_pairs = false;
        } else if args.swap {
            n.config.data.swap_pairs = true;
        }
        if let Some(epochs) = args.epochs {
            n.config.epochs = epochs;
        }
        n.config.batch_size = args.batch;
        n.config.learning_rate = args.lr;
        if let Some(schedule) = args.lr_schedule {
            n.config.lr_schedule = schedule;
        }
        n.config.patience = args.patience;
        if args.weight_average.is_some() {
            n.config.weight_average = args.weight_average;
        }
        if let Some(views) = args.test_views {
            n.config.test_views = views;
        }
        if let Some(restarts) = args.collapse_restarts {
            n.config.collapse_restarts = restarts;
        }
        if let Some(weight) = args.hard_negative_weight {
            n.config.hard_negative_weight = weight;
        }
        if let Some(objective) = args.loss {
            n.config.loss = objective;
        }
        if let Some(p) = args.dropout {
            n.config.model.dropout = p;
        }
        n.config.model.width = args.width;
        if let Some(input) = args.input {
            n.config.model.input = input;
        }
        if let Some(stages) = args.stages {
            n.config.model.stages = stages;
        }
        if let Some(features) = args.pair_features {
            n.config.model.pair_features = features;
        }
        // The flag adds normalisation; a preset that has it (`best`) keeps it.
        n.config.model.batch_norm |= args.batch_norm;
        // The library's default is burn's running statistics, which every run saved before
        // the option had; a batch-normalised run from the command line recomputes them
        // unless told otherwise (and `best` already does).
        n.config.norm_statistics = match args.norm_statistics {
            Some(statistics) => statistics,
            None if args.batch_norm => NormStatistics::Recomputed,
            None => n.config.norm_statistics,
        };
        n.config.device = args.device;
        n.options.resume = args.resume;
    }
    spec
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut spec = spec(&args);
    if let (Some(path), FitSpec::Network(n)) = (&args.watch, &mut spec) {
        n.options.watch = Some(std::sync::Arc::new(format::read(path)?));
    }
    // Validation (the epoch kept, the descriptor's decision distance) sees the pairs as
    // they are; a run that scores mirrored says so beside the figure.
    let views = match &spec {
        FitSpec::Network(n) => match n.config.test_views {
            TestViews::Plain => "",
            TestViews::Mirrored => {
                " (of the pairs as they are; the run scores each pair mirrored as well)"
            }
            TestViews::MirroredBothOrders => {
                " (of the pairs as they are; the run scores each pair mirrored and in both \
                 orders as well)"
            }
        },
        _ => "",
    };
    let fit = spec.check()?;
    let mut inputs = vec![&args.train, &args.val];
    inputs.extend(&args.watch);
    sonarmatch::core::io::refuse_output_over_input(&args.out, &inputs)?;
    let train_set = format::read(&args.train)?;
    let val_set = format::read(&args.val)?;
    let data = FitData {
        train: &train_set,
        val: Some(&val_set),
        train_path: Some(&args.train),
        val_path: Some(&args.val),
    };
    let report = fit
        .fit(&data, &args.out, &Terminal)
        .with_context(|| format!("training into {}", args.out.display()))?;
    let summary: TrainingSummary = serde_json::from_value(report.details["summary"].clone())
        .context("reading the training summary")?;
    let stop = if summary.stopped_early {
        " (stopped early)"
    } else {
        ""
    };
    println!(
        "best epoch {} of {}{stop}: validation AUC {:.4}{views}; weights in {}",
        summary.best_epoch,
        summary.history.len(),
        summary.best_val_auc,
        args.out
            .join(sonarmatch::nets::run_dir::WEIGHTS_FILE)
            .display()
    );
    Ok(())
}
