//! `sonarmatch export`: a trained network as an ONNX model.

use std::path::PathBuf;

use anyhow::{bail, Context};
use sonarmatch::nets::{onnx, Matcher};

/// Export a trained network as an ONNX model, for ONNX Runtime, OpenCV's DNN module or
/// TensorRT on an onboard computer.
///
/// The graph uses only Conv, Relu, MaxPool, Flatten, Gemm, Concat and Sigmoid (opset 13;
/// a --batch-norm run, as `--model best` trains, adds a Mul and an Add a conv stage, its
/// normalisation folded into a scale and a shift; the descriptor network adds its
/// normalisation and distance, a run trained with
/// `--test-views mirrored` or `--model best` a MatMul that mirrors the patches and the mean
/// of both views' probabilities, one trained with `--test-views mirrored-both-orders` the
/// mean of four: each view also with `a` and `b` swapped; a `--input central-surround`
/// run two MatMuls that crop its fovea and an AveragePool that makes its surround, a
/// `--pair-features diff-product` run a Sub, an Abs and a Mul that make |fa - fb| and
/// fa * fb of its branch outputs).
/// Inputs `a` and `b`: float32 [N, 1, 96, 96] holding grey values 0 to 255 (the scaling to
/// 0-1 is inside the graph); N, the batch size, is dynamic. Output `match_probability`:
/// float32 [N, 1], the same probability `sonarmatch score` gives.
///
/// Examples:
///   sonarmatch export --model runs/2ch --out 2ch.onnx
///   sonarmatch export --model runs/2ch --out 2ch.onnx --force
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A trained network's run directory (what `sonarmatch train --out` wrote).
    #[arg(long, value_name = "RUN_DIR")]
    pub model: PathBuf,
    /// The ONNX file to write.
    #[arg(long, value_name = "OUT.onnx")]
    pub out: PathBuf,
    /// Replace --out if it exists.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !args.model.is_dir() {
        bail!(
            "{}: not a run directory; export takes a trained network's run directory (what \
             `sonarmatch train --out` writes), not a built-in matcher or a baseline",
            args.model.display()
        );
    }
    if args.out.exists() && !args.force {
        bail!("{}: exists; pass --force to replace it", args.out.display());
    }
    if args.out.is_dir() {
        bail!("{}: is a directory, not an ONNX file", args.out.display());
    }
    let model = args.model.to_string_lossy().into_owned();
    let inputs = sonarmatch::core::io::inputs_with_scorers::<&std::path::Path, _>(&[], &[&model]);
    sonarmatch::core::io::refuse_output_over_input(&args.out, &inputs)?;
    // --force replaces a file outside the run, never one of the run's own (its config,
    // weights or checkpoints); a new file inside it, such as RUN/model.onnx, is fine.
    if let (Ok(out), Ok(run)) = (
        std::fs::canonicalize(&args.out),
        std::fs::canonicalize(&args.model),
    ) {
        if out.starts_with(&run) {
            bail!(
                "{}: is a file of the run directory {}; export never replaces the run's own \
                 files, choose a new name",
                args.out.display(),
                args.model.display()
            );
        }
    }
    let matcher = Matcher::load(&args.model)
        .with_context(|| format!("loading the network in {}", args.model.display()))?;
    let bytes = matcher.to_onnx()?;
    sonarmatch::core::io::write_bytes_atomic(&args.out, &bytes)?;
    eprintln!(
        "wrote {} ({}, ONNX opset {}, {} KB): inputs {} and {} float32 [N, 1, 96, 96] with grey \
         values 0-255, output {} float32 [N, 1]",
        args.out.display(),
        matcher.architecture(),
        onnx::OPSET,
        bytes.len().div_ceil(1024),
        onnx::INPUT_A,
        onnx::INPUT_B,
        onnx::OUTPUT
    );
    let views = match matcher.test_views() {
        sonarmatch::core::TestViews::Plain => None,
        sonarmatch::core::TestViews::Mirrored => {
            Some("as given and mirrored left to right and averages the two probabilities")
        }
        sonarmatch::core::TestViews::MirroredBothOrders => Some(
            "as given and mirrored left to right, each in both orders, and averages the four \
             probabilities",
        ),
    };
    if let Some(views) = views {
        eprintln!(
            "the graph scores each pair {views}, as {} is scored (its config.json's \
             test_views)",
            args.model.display()
        );
    }
    Ok(())
}
