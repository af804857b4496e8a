//! `sonarmatch retrieve`: the nearest gallery patches of query patches.

use std::path::PathBuf;

use anyhow::{bail, Context};
use sonarmatch::core::data::image_io;
use sonarmatch::core::descriptors::{self, DescriptorSet};
use sonarmatch::core::io;
use sonarmatch::core::pairs::PatchInfo;
use sonarmatch::core::retrieval::Index;

use crate::reporter::Terminal;

/// Find the k gallery patches nearest to each query, with their distances.
///
/// Queries are a descriptor file of the index's model (`--query FILE.desc`), or images
/// (`--query-image A.png ...`, 96x96) described on the spot by `--model`, which must be
/// the model the index was built with (checked by the model's id, a SHA-256 of its weights;
/// an index of `mirrored:` descriptors takes `--model mirrored:RUN`).
///
/// Prints a table; `--out` writes CSV with the columns
/// `query,query_source,rank,gallery_index,gallery_source,gallery_class,distance`
/// (distances are Euclidean between unit descriptors, 0 to 2).
///
/// Examples:
///   sonarmatch retrieve --index gallery.index --query queries.desc --k 5 --out hits.csv
///   sonarmatch retrieve --index gallery.index --model runs/desc --query-image valve.png
#[derive(Debug, clap::Args)]
pub struct Args {
    /// An index folder from `sonarmatch index`.
    #[arg(long, value_name = "DIR")]
    pub index: PathBuf,
    /// Query descriptors (from `sonarmatch embed` with the index's model).
    #[arg(
        long,
        value_name = "FILE.desc",
        required_unless_present = "query_image",
        conflicts_with = "query_image"
    )]
    pub query: Option<PathBuf>,
    /// Query images (96x96 PNG), described with --model.
    #[arg(long, value_name = "IMAGE.png", num_args = 1.., requires = "model")]
    pub query_image: Vec<PathBuf>,
    /// The model that describes --query-image: the index's own.
    #[arg(long, value_name = "RUN_DIR|NAME-mean", conflicts_with = "query")]
    pub model: Option<String>,
    /// Neighbours a query.
    #[arg(long, default_value_t = 10,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=10_000))]
    pub k: usize,
    /// Write every neighbour as CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub out: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(out) = &args.out {
        // The index's own files and the model's run files too: an output inside an input
        // folder is not caught by comparing it with the folder.
        let mut inputs: Vec<PathBuf> = vec![args.index.clone()];
        if let Ok(entries) = std::fs::read_dir(&args.index) {
            inputs.extend(entries.flatten().map(|e| e.path()));
        }
        inputs.extend(args.query.iter().cloned());
        inputs.extend(args.query_image.iter().cloned());
        inputs.extend(io::inputs_with_scorers::<PathBuf, _>(
            &[],
            args.model.as_slice(),
        ));
        io::refuse_output_over_input(out, &inputs)?;
    }
    let index = Index::open(&args.index)?;
    let queries = match (&args.query, &args.model) {
        (Some(path), _) => {
            let q = DescriptorSet::read(path)?;
            index
                .manifest
                .model
                .check_same(&q.model, &path.display().to_string())?;
            q
        }
        (None, Some(model)) => {
            let describer =
                sonarmatch::describer(model).with_context(|| format!("--model {model}"))?;
            index
                .manifest
                .model
                .check_same(&describer.model(), &format!("--model {model}"))?;
            let patches = args
                .query_image
                .iter()
                .map(|p| image_io::read_patch(p))
                .collect::<Result<Vec<_>, _>>()?;
            let info: Vec<PatchInfo> = args
                .query_image
                .iter()
                .map(|p| PatchInfo {
                    source: p.display().to_string(),
                    class: None,
                    bbox: None,
                    box_index: None,
                })
                .collect();
            let refs: Vec<&_> = patches.iter().collect();
            descriptors::embed(
                describer.as_ref(),
                &refs,
                info,
                serde_json::Value::Null,
                &Terminal,
            )?
        }
        (None, None) => bail!("give --query FILE.desc, or --query-image with --model"),
    };
    let hits = index.search(&queries.vectors, args.k)?;
    let gallery = &index.gallery.patch_info;
    for (q, found) in hits.iter().enumerate() {
        println!("query {q} ({}):", queries.patch_info[q].source);
        for (rank, n) in found.iter().enumerate() {
            let g = &gallery[n.index];
            println!(
                "  {:>3}. {:<40} {:<18} {:.4}",
                rank + 1,
                g.source,
                g.class.as_deref().unwrap_or("background"),
                n.distance
            );
        }
    }
    if let Some(out) = &args.out {
        io::write_atomic(out, |w| {
            let mut csv = csv::Writer::from_writer(w);
            csv.write_record(CSV_COLUMNS)
                .map_err(std::io::Error::other)?;
            for (q, found) in hits.iter().enumerate() {
                for (rank, n) in found.iter().enumerate() {
                    let g = &gallery[n.index];
                    csv.write_record([
                        q.to_string().as_str(),
                        &queries.patch_info[q].source,
                        &(rank + 1).to_string(),
                        &n.index.to_string(),
                        &g.source,
                        g.class.as_deref().unwrap_or("background"),
                        &n.distance.to_string(),
                    ])
                    .map_err(std::io::Error::other)?;
                }
            }
            csv.flush()
        })?;
        eprintln!(
            "wrote {} neighbours of {} queries to {}",
            hits.iter().map(Vec::len).sum::<usize>(),
            hits.len(),
            out.display()
        );
    }
    Ok(())
}

/// The columns of `--out`, one row a neighbour.
const CSV_COLUMNS: [&str; 7] = [
    "query",
    "query_source",
    "rank",
    "gallery_index",
    "gallery_source",
    "gallery_class",
    "distance",
];
