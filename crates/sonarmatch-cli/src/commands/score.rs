//! `sonarmatch score`: the match score of two images, or of every pair in a pair file.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use sonarmatch_core::data::image_io::read_gray;
use sonarmatch_core::io::write_atomic;
use sonarmatch_core::pairs::format;
use sonarmatch_core::Patch;

/// Pairs handed to the scorer at a time, so the progress bar moves and networks batch.
const CHUNK: usize = 1024;

/// Score patch pairs with a trained run directory or a built-in matcher.
///
/// With two images: prints their score (for a network, the match probability in [0, 1];
/// a match when above 0.5). Images of any size are resized to 96x96 grey.
/// With --pairs: scores every pair and writes `index,label,kind,score` rows to --out.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run directory from `sonarmatch train` or `sonarmatch baseline`, or a built-in
    /// matcher name (sift, surf, orb, akaze; opencv-sift, opencv-orb, opencv-akaze in
    /// a build with the `opencv` feature).
    #[arg(long)]
    pub model: String,
    /// Score every pair of this `.pairs` file instead of two images.
    #[arg(long, requires = "out", conflicts_with = "images")]
    pub pairs: Option<PathBuf>,
    /// CSV to write with --pairs.
    #[arg(long, requires = "pairs")]
    pub out: Option<PathBuf>,
    /// Two images, A and B.
    #[arg(num_args = 2, value_names = ["A", "B"])]
    pub images: Vec<PathBuf>,
}

fn read_patch(path: &Path) -> anyhow::Result<Patch> {
    Ok(Patch::from_image(&read_gray(path)?))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let scorer = crate::scorers::load(&args.model)?;
    match (&args.pairs, &args.out) {
        (Some(pairs), Some(out)) => {
            let inputs = sonarmatch_core::io::inputs_with_scorers(&[pairs], &[&args.model]);
            sonarmatch_core::io::refuse_output_over_input(out, &inputs)?;
            let set = format::read(pairs)?;
            let bar = sonarmatch_core::progress::bar(set.len() as u64, "scoring");
            let mut scores = Vec::with_capacity(set.len());
            for start in (0..set.len()).step_by(CHUNK) {
                let end = (start + CHUNK).min(set.len());
                let batch: Vec<_> = (start..end).map(|i| set.patches_of(i)).collect();
                scores.extend(scorer.score_batch(&batch)?);
                bar.inc((end - start) as u64);
            }
            bar.finish_and_clear();
            write_atomic(out, |w| {
                writeln!(w, "index,label,kind,score")?;
                for (i, (pair, score)) in set.pairs.iter().zip(&scores).enumerate() {
                    writeln!(w, "{i},{},{},{score}", u8::from(pair.label), pair.kind)?;
                }
                Ok(())
            })?;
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
