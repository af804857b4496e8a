//! `sonarmatch index`: a searchable index of a descriptor file.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use sonarmatch::core::descriptors::DescriptorSet;
use sonarmatch::core::io;
use sonarmatch::core::retrieval::{self, HnswParams, IndexKind};

/// Build an index of descriptors (from `sonarmatch embed`) for `sonarmatch retrieve`.
///
/// `exact` compares a query with every gallery descriptor: always right, and fast enough
/// up to about 10^5 descriptors. `hnsw` builds a navigable small-world graph (hnsw_rs):
/// approximate, with query times that grow with the log of the gallery; BENCHMARKS.md has
/// its recall@10 against exact search at 10^4 to 10^6 descriptors. It needs a build with
/// the `hnsw` feature (`cargo install --path crates/sonarmatch-cli --features hnsw`). The
/// index is a folder (manifest, a copy of the gallery, the graph), written whole or not at
/// all; it records the descriptors' model, so that queries from another model are refused.
///
/// Examples:
///   sonarmatch index --descriptors gallery.desc --out gallery.index
///   sonarmatch index --descriptors gallery.desc --out gallery.index --kind hnsw --m 24   # --features hnsw
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The gallery: a descriptor file from `sonarmatch embed`.
    #[arg(long, value_name = "FILE.desc")]
    pub descriptors: PathBuf,
    /// The index folder to write (replaced whole if it holds an older index).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// exact: every descriptor compared; hnsw: approximate graph search (in a build with
    /// the `hnsw` feature).
    #[arg(long, value_enum, default_value_t = Kind::Exact)]
    pub kind: Kind,
    /// hnsw: neighbours kept per node and layer (2-256; more is slower and more exact).
    #[arg(long, default_value_t = HnswParams::default().max_connections)]
    pub m: usize,
    /// hnsw: candidates explored while inserting.
    #[arg(long, default_value_t = HnswParams::default().ef_construction)]
    pub ef_construction: usize,
    /// hnsw: candidates explored while searching (at least the k asked for).
    #[arg(long, default_value_t = HnswParams::default().ef_search)]
    pub ef_search: usize,
}

/// `--kind`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Kind {
    Exact,
    Hnsw,
}

impl From<Kind> for IndexKind {
    fn from(k: Kind) -> IndexKind {
        match k {
            Kind::Exact => IndexKind::Exact,
            Kind::Hnsw => IndexKind::Hnsw,
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    io::refuse_output_over_input(&args.out, &[&args.descriptors])?;
    let params = HnswParams {
        max_connections: args.m,
        ef_construction: args.ef_construction,
        ef_search: args.ef_search,
    }
    .check()?;
    let gallery = DescriptorSet::read(&args.descriptors)?;
    let started = Instant::now();
    let manifest = retrieval::build(&gallery, args.kind.into(), params, &args.out)
        .with_context(|| format!("building the index {}", args.out.display()))?;
    eprintln!(
        "indexed {} descriptors of {} ({} wide) into {} ({}, {:.1} s)",
        manifest.count,
        manifest.model.name,
        manifest.model.dim,
        args.out.display(),
        manifest.kind.name(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
