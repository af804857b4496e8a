//! `sonarmatch train`: train one of the paper's four networks on a pair file.

use std::path::PathBuf;

use anyhow::Context;
use sonarmatch_core::pairs::format;
use sonarmatch_nets::model::{Architecture, Init, ModelConfig};
use sonarmatch_nets::training::{DataConfig, TrainOptions, TrainingConfig};
use sonarmatch_nets::DeviceKind;

/// Train a matching network (Adam, every pair also swapped, early stopping on validation
/// AUC) and write a run directory that `score`, `evaluate` and `--scorer` accept.
///
/// Input patches are scaled to [0, 1] (grey value / 255). The run directory receives
/// config.json, model.bpk (weights of the epoch with the best validation AUC), log.csv
/// (one row an epoch), loss.png (train loss blue, validation loss orange) and a checkpoint
/// after every epoch, so that `--resume` continues a killed run from its last complete epoch.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Network: two-chan-class, two-chan-score, siamese-class or siamese-score
    /// (the paper's section III-B).
    #[arg(long)]
    pub model: String,
    /// Training pairs (a `.pairs` file from `sonarmatch pairs`).
    #[arg(long)]
    pub train: PathBuf,
    /// Validation pairs, for early stopping and for choosing the epoch kept.
    #[arg(long)]
    pub val: PathBuf,
    /// Run directory to create (or to continue with --resume).
    #[arg(long)]
    pub out: PathBuf,
    /// Most epochs to train (the paper trains 5).
    #[arg(long, default_value_t = 5)]
    pub epochs: usize,
    /// Pairs per batch (the paper's 128).
    #[arg(long, default_value_t = 128)]
    pub batch: usize,
    /// Adam's learning rate. The paper states 0.1, the author's code of the time uses
    /// Adam's default 1e-3, which PROTOCOL.md adopts.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Stop after this many epochs without a better validation AUC (default: train every
    /// epoch; the best one is kept either way).
    #[arg(long)]
    pub patience: Option<usize>,
    /// Seed of the initial weights, the per-epoch shuffles and the dropout masks.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Backend: cpu (burn's pure-Rust flex) or wgpu (GPU; needs a build with
    /// `--features wgpu`).
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Initial weights: default (burn's, as PyTorch's: Kaiming uniform) or glorot
    /// (Glorot-uniform weights and zero biases, as Keras in 2017).
    #[arg(long, default_value = "default")]
    pub init: String,
    /// Continue the run in --out from its last complete epoch (same settings required).
    #[arg(long)]
    pub resume: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let architecture: Architecture = args.model.parse()?;
    let device: DeviceKind = args.device.parse()?;
    sonarmatch_core::io::refuse_output_over_input(&args.out, &[&args.train, &args.val])?;
    let train_set = format::read(&args.train)?;
    let val_set = format::read(&args.val)?;
    let data = DataConfig::new(
        args.train.display().to_string(),
        args.val.display().to_string(),
        train_set.len(),
        val_set.len(),
    );
    let init: Init = args.init.parse()?;
    let config = TrainingConfig::paper(ModelConfig::new(architecture).with_init(init), data)
        .with_epochs(args.epochs)
        .with_batch_size(args.batch)
        .with_learning_rate(args.lr)
        .with_patience(args.patience)
        .with_seed(args.seed)
        .with_device(device);
    eprintln!(
        "training {architecture} on {} pairs ({} with swaps), validating on {}, {} on {device}",
        train_set.len(),
        2 * train_set.len(),
        val_set.len(),
        args.out.display()
    );
    let options = TrainOptions {
        resume: args.resume,
        stop_after: None,
    };
    let summary = sonarmatch_nets::train(&config, &train_set, &val_set, &args.out, &options)
        .with_context(|| format!("training into {}", args.out.display()))?;
    let stop = if summary.stopped_early {
        " (stopped early)"
    } else {
        ""
    };
    println!(
        "best epoch {} of {}{stop}: validation AUC {:.4}; weights in {}",
        summary.best_epoch,
        summary.history.len(),
        summary.best_val_auc,
        args.out.join("model.bpk").display()
    );
    Ok(())
}
