//! The command line: one module a subcommand, each with its clap `Args` and a `run` that
//! turns those arguments into the core's validated configs.

use clap::{Parser, Subcommand};

mod baseline;
mod demo;
mod embed;
mod evaluate;
mod export;
mod index;
mod inspect;
mod pairs;
mod reproduce;
mod retrieve;
mod score;
mod synth;
mod train;

/// Learn and measure sonar image patch matching.
///
/// sonarmatch reproduces "Improving Sonar Image Patch Matching via Deep Learning"
/// (Valdenegro-Toro, 2017): it cuts matching and non-matching 96x96 patch pairs from
/// box-labelled forward-looking sonar frames, trains the paper's CNNs and baselines, and
/// evaluates them all the same way.
///
/// Start with `sonarmatch demo`, which runs everything on built-in synthetic sonar.
#[derive(Debug, Parser)]
#[command(name = "sonarmatch", version, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Write synthetic forward-looking sonar frames with box labels (water-tank layout).
    Synth(synth::Args),
    /// Summarise a labelled data set: frames, classes, box sizes, and every problem found.
    Inspect(inspect::Args),
    /// Make patch pairs from labelled frames (Algorithm 1), or work with pair files.
    Pairs(pairs::Args),
    /// Train one of the paper's four networks (or the descriptor network) on a pair file.
    Train(train::Args),
    /// Score patch pairs with a trained model or a built-in matcher.
    Score(score::Args),
    /// Fit a learned baseline (random forest, SVM) or tune a keypoint matcher.
    Baseline(baseline::Args),
    /// Evaluate scorers on a pair file: ROC, AUC, FPR95, accuracy per pair kind.
    Evaluate(evaluate::Args),
    /// Export a trained network as an ONNX model for inference outside sonarmatch.
    Export(export::Args),
    /// Describe patches with one vector each (siamese networks, keypoint means).
    Embed(embed::Args),
    /// Build a search index (exact or HNSW) of a descriptor file.
    Index(index::Args),
    /// Find the nearest gallery patches of query patches in an index.
    Retrieve(retrieve::Args),
    /// Regenerate the paper's tables and figures on a labelled data set.
    Reproduce(reproduce::Args),
    /// Run the whole pipeline on built-in synthetic sonar and print the headline table.
    Demo(demo::Args),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Synth(args) => synth::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Pairs(args) => pairs::run(args),
        Command::Train(args) => train::run(args),
        Command::Score(args) => score::run(args),
        Command::Baseline(args) => baseline::run(args),
        Command::Evaluate(args) => evaluate::run(args),
        Command::Export(args) => export::run(args),
        Command::Embed(args) => embed::run(args),
        Command::Index(args) => index::run(args),
        Command::Retrieve(args) => retrieve::run(args),
        Command::Reproduce(args) => reproduce::run(args),
        Command::Demo(args) => demo::run(args),
    }
}
