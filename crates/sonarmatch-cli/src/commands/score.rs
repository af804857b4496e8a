//! `sonarmatch score`: the match score of two images, or of every pair in a pair file.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use sonarmatch::core::data::image_io::read_gray;
use sonarmatch::core::pairs::format;
use sonarmatch::eval::{self, scores_csv, EvalOptions};
use sonarmatch::Patch;

use crate::reporter::Terminal;

/// Score patch pairs with a trained run directory or a built-in matcher.
///
/// With two images: prints their score (for a network, the match probability in [0, 1];
/// a match when above 0.5). Images of any size are resized to 96x96 grey.
/// With --pairs: scores every pair and writes `scorer,index,label,kind,score` rows to --out.
///
/// Examples:
///   sonarmatch score --model runs/2ch a.png b.png
///   sonarmatch score --model sift --pairs d/test.pairs --out scores.csv
#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, value_name = "RUN_DIR|MATCHER", help = crate::values::scorer_help())]
    pub model: String,
    /// Score every pair of this `.pairs` file instead of two images.
    #[arg(long, requires = "out", conflicts_with = "images")]
    pub pairs: Option<PathBuf>,
    /// CSV to write with --pairs.
    #[arg(long, requires = "pairs", value_name = "OUT.csv")]
    pub out: Option<PathBuf>,
    /// Two images, A and B.
    #[arg(num_args = 2, value_names = ["A", "B"])]
    pub images: Vec<PathBuf>,
    /// With --pairs: pairs handed to the scorer at once, as in `evaluate`. Larger batches
    /// make networks faster and use more memory; `mc-dropout:` draws its masks afresh for
    /// each batch.
    #[arg(long, value_name = "N", default_value_t = eval::DEFAULT_BATCH_SIZE,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub batch_size: usize,
}

fn read_patch(path: &Path) -> anyhow::Result<Patch> {
    Ok(Patch::from_image(&read_gray(path)?))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let scorer = sonarmatch::scorer(&args.model)?;
    match (&args.pairs, &args.out) {
        (Some(pairs), Some(out)) => {
            let inputs = sonarmatch::core::io::inputs_with_scorers(&[pairs], &[&args.model]);
            sonarmatch::core::io::refuse_output_over_input(out, &inputs)?;
            let set = format::read(pairs)?;
            let opts = EvalOptions {
                batch_size: args.batch_size,
                ..EvalOptions::default()
            };
            let scores = eval::score_pairs(scorer.as_ref(), &set, &opts, &Terminal)
                .with_context(|| format!("scoring {} with {}", pairs.display(), args.model))?;
            scores_csv::write(out, &set, &[(scorer.name().as_str(), &scores)])?;
            eprintln!(
                "scored {} pairs with {} into {}",
                set.len(),
                scorer.name(),
                out.display()
            );
        }
        _ => {
            if args.images.len() != 2 {
                bail!("give two images A and B, or --pairs FILE --out CSV");
            }
            let a = read_patch(&args.images[0])?;
            let b = read_patch(&args.images[1])?;
            let score = scorer
                .score(&a, &b)
                .with_context(|| format!("scoring with {}", scorer.name()))?;
            println!("{score:.6}");
        }
    }
    Ok(())
}
