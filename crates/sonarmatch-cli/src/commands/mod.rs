//! The command line: one module a subcommand, each with its clap `Args` and a `run` that
//! turns those arguments into the core's validated configs.

use clap::{Parser, Subcommand};

mod inspect;
mod pairs;
mod synth;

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
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Synth(args) => synth::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Pairs(args) => pairs::run(args),
    }
}
