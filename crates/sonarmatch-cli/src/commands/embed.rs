//! `sonarmatch embed`: one descriptor a patch, for nearest-neighbour search.

use std::path::PathBuf;

use anyhow::{bail, Context};
use sonarmatch::core::data::image_io;
use sonarmatch::core::descriptors;
use sonarmatch::core::io;
use sonarmatch::core::pairs::format;

use crate::reporter::Terminal;

/// Describe every patch of a pair file or an image folder with one vector, written as a
/// descriptor file for `sonarmatch index`, `retrieve` and `evaluate --descriptors`.
///
/// Descriptors come from a siamese network's branch (siamese-class, siamese-score; its
/// sigmoid features scaled to unit length), from the descriptor network trained for it
/// (`sonarmatch train --model siamese-descriptor`), or, as the classic baseline, from the
/// mean of a patch's keypoint descriptors (`sift-mean`, `orb-mean:20`, ...). Two-channel
/// networks see both patches at once and have none.
///
/// The output is a safetensors file (tensor `descriptors`, F32 [N, D], unit rows; the
/// model's name, weights SHA-256 and width, and every patch's source, class and box in
/// its metadata), readable with `safetensors.numpy.load_file`.
///
/// Examples:
///   sonarmatch embed --model runs/desc --pairs d/test.pairs --out d-test.desc
///   sonarmatch embed --model sift-mean --images crops/ --out crops.desc --csv crops.csv
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A siamese network's run directory, a tuned keypoint run, or a keypoint mean
    /// descriptor: sift-mean, surf-mean, orb-mean, akaze-mean (NAME-mean:THRESHOLD).
    /// `mirrored:` before any of these describes each patch with its mirror image (the two
    /// summed, to unit length): on the real data's unseen classes a higher mAP for the
    /// descriptor network on every seed measured, a lower one on its training classes. A
    /// run trained with `--model best-descriptor`, `--test-views mirrored` or `--test-views
    /// mirrored-both-orders` does so by itself (and `mirrored:` before it is refused; one
    /// patch has no order).
    #[arg(long, value_name = "RUN_DIR|NAME-mean")]
    pub model: String,
    /// Describe the distinct patches of this pair file (with their classes).
    #[arg(
        long,
        value_name = "FILE.pairs",
        conflicts_with = "images",
        required_unless_present = "images"
    )]
    pub pairs: Option<PathBuf>,
    /// Describe every 96x96 .png under this folder; an image in a sub-folder takes the
    /// folder's name as its class (`background` for none).
    #[arg(long, value_name = "DIR")]
    pub images: Option<PathBuf>,
    /// The descriptor file to write.
    #[arg(long, value_name = "OUT.desc")]
    pub out: PathBuf,
    /// Also write the descriptors as CSV, one row a patch in the file's order, values
    /// only (the HPatches submission layout).
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Replace --out and --csv if they exist.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    for out in std::iter::once(&args.out).chain(&args.csv) {
        if out.is_dir() {
            bail!("{}: is a folder, not a file to write", out.display());
        }
        if out.exists() && !args.force {
            bail!("{}: exists; pass --force to replace it", out.display());
        }
        let input = args.pairs.as_ref().or(args.images.as_ref());
        let inputs =
            io::inputs_with_scorers(&input.into_iter().collect::<Vec<_>>(), &[&args.model]);
        io::refuse_output_over_input(out, &inputs)?;
    }
    if args.csv.as_ref() == Some(&args.out) {
        bail!("--csv and --out name the same file");
    }
    let describer =
        sonarmatch::describer(&args.model).with_context(|| format!("--model {}", args.model))?;
    let (patches, info, source) = match (&args.pairs, &args.images) {
        (Some(path), _) => {
            let bytes = io::read_bytes(path)?;
            let set = format::from_bytes(&bytes, path)?;
            let source = serde_json::json!({
                "pairs": path.display().to_string(),
                "pairs_sha256": descriptors::DescriptorModel::id_of(&bytes),
                "meta": set.meta,
            });
            (set.patches, set.patch_info, source)
        }
        (None, Some(dir)) => {
            let (patches, info) = image_io::read_patch_folder(dir)?;
            (
                patches,
                info,
                serde_json::json!({"images": dir.display().to_string()}),
            )
        }
        (None, None) => bail!("give --pairs or --images"),
    };
    let refs: Vec<&_> = patches.iter().collect();
    let set = descriptors::embed(describer.as_ref(), &refs, info, source, &Terminal)
        .with_context(|| format!("describing the patches with --model {}", args.model))?;
    // Both files are one output: neither replaces an old one unless both were written.
    let bytes = set.to_bytes()?;
    let csv = args.csv.as_ref().map(|path| (path, set.to_csv()));
    let mut files = vec![(args.out.as_path(), bytes.as_slice())];
    files.extend(
        csv.as_ref()
            .map(|(path, text)| (path.as_path(), text.as_bytes())),
    );
    io::write_files_atomic(&files)?;
    eprintln!(
        "wrote {} descriptors of {} ({} wide) to {}{}",
        set.len(),
        set.model.name,
        set.model.dim,
        args.out.display(),
        args.csv
            .as_ref()
            .map(|c| format!(" and {}", c.display()))
            .unwrap_or_default()
    );
    Ok(())
}
