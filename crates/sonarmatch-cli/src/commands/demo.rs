//! `sonarmatch demo`: the whole pipeline on built-in synthetic sonar.

use std::path::PathBuf;

use sonarmatch::core::synth::{self, SynthConfig};
use sonarmatch::nets::model::Init;
use sonarmatch::nets::DeviceKind;

use super::reproduce;
use crate::reporter::Terminal;

/// Run the whole pipeline on built-in synthetic sonar, in minutes, and print the headline
/// table.
///
/// Writes synthetic frames to OUT/data (kept if already there), then runs
/// `reproduce --quick` on them into OUT/report: pairs, the four keypoint matchers, the four
/// learned baselines, the four networks and the descriptor network (not in the paper: its
/// future work, also measured for retrieval), evaluated like the paper. Nothing is
/// downloaded. Run it again and finished steps are kept.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "sonarmatch-demo")]
    out: PathBuf,
    /// Synthetic frames to generate.
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Seed for the data and every step.
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Network training epochs.
    #[arg(long, default_value_t = 2)]
    epochs: usize,
    /// Use at most this many training, validation and test pairs each (default: the quick
    /// budget's 2,500 (6,000 for the descriptor network) / 400 / 1,000), for a smoke test
    /// in seconds.
    #[arg(long, value_name = "N")]
    max_pairs: Option<usize>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let data = args.out.join("data");
    if !data.join(synth::ANNOTATIONS_DIR).is_dir() {
        let config = SynthConfig {
            frames: args.frames,
            seed: args.seed,
            // A demo killed while writing frames is rerun over its own partial output.
            overwrite: true,
            ..SynthConfig::default()
        };
        let summary = synth::generate(&config, &data, &Terminal)?;
        eprintln!("{}", super::synth::describe(&summary, &data));
    }
    let repro = reproduce::Args {
        data,
        out: args.out.join("report"),
        quick: true,
        seed: args.seed,
        steps: None,
        seeds: 1,
        epochs: Some(args.epochs),
        batch: None,
        patience: None,
        max_train_pairs: args.max_pairs,
        descriptor_train_pairs: None,
        max_val_pairs: args.max_pairs,
        max_test_pairs: args.max_pairs,
        lr: 1e-3,
        device: DeviceKind::Cpu,
        // The siamese classifiers start He-initialised: with burn's default weights they
        // stayed constant at this budget on 2 seeds of 3 (BENCHMARKS.md).
        init: Init::SiameseHe,
        swap_batching: None,
        augment: Default::default(),
        weight_average: None,
        hard_negative_weight: None,
        dropout: None,
        title: "sonarmatch demo: the paper's experiment on synthetic sonar".into(),
    };
    let (plan, steps) = reproduce::plan(&repro)?;
    reproduce::execute(&plan, &steps, &repro.title)
}
