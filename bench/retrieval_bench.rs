//! Index build time, memory and query latency at gallery scale, exact search against the
//! HNSW graph, with the graph's recall@10 against exact search.
//!
//! ```text
//! cargo run --release -p sonarmatch-core --example retrieval_bench --features hnsw -- \
//!     --size 100000 --kind hnsw [--dim 96] [--queries 200] [--seed 1]
//! ```
//!
//! Descriptors are synthetic: unit vectors around 1,000 random centres (a clustered
//! gallery, as real descriptors are, rather than uniform noise, on which every index is
//! at its worst), seeded. One size and kind a process, so that the peak resident memory
//! (VmHWM, printed) is that of this index alone. Prints one JSON line. Build time is that
//! of `retrieval::build` into a temporary folder (graph construction and writing the
//! folder); query latency is one query at a time on one thread (median and 95th
//! percentile), the batch rate all queries at once on all threads; recall@10 is against an
//! exact search of the same queries.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sonarmatch_core::descriptors::{normalise, DescriptorModel, DescriptorSet};
use sonarmatch_core::pairs::PatchInfo;
use sonarmatch_core::retrieval::{
    self, exact_nearest, recall_against, HnswParams, Index, IndexKind,
};

fn arg(args: &[String], name: &str, default: &str) -> String {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
        .unwrap_or_else(|| default.to_string())
}

fn clustered(n: usize, dim: usize, centres: &[Vec<f32>], rng: &mut ChaCha8Rng) -> Vec<f32> {
    let mut out = Vec::with_capacity(n * dim);
    for _ in 0..n {
        let c = &centres[rng.random_range(0..centres.len())];
        let mut v: Vec<f32> = c.iter().map(|x| x + rng.random_range(-0.3..0.3)).collect();
        normalise(&mut v);
        out.extend(v);
    }
    out
}

fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let size: usize = arg(&args, "--size", "10000").parse()?;
    let dim: usize = arg(&args, "--dim", "96").parse()?;
    let queries: usize = arg(&args, "--queries", "200").parse()?;
    let seed: u64 = arg(&args, "--seed", "1").parse()?;
    let kind = match arg(&args, "--kind", "hnsw").as_str() {
        "exact" => IndexKind::Exact,
        "hnsw" => IndexKind::Hnsw,
        other => return Err(format!("--kind {other}: exact or hnsw").into()),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centres: Vec<Vec<f32>> = (0..1000)
        .map(|_| (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let gallery = DescriptorSet {
        model: DescriptorModel {
            name: "synthetic".into(),
            id: DescriptorModel::id_of(&seed.to_le_bytes()),
            dim,
        },
        vectors: clustered(size, dim, &centres, &mut rng),
        patch_info: (0..size)
            .map(|i| PatchInfo {
                source: format!("p{i}"),
                class: None,
                bbox: None,
                box_index: None,
            })
            .collect(),
        source: serde_json::Value::Null,
    };
    let query_rows = clustered(queries, dim, &centres, &mut rng);
    let rss_data = peak_rss_kib();
    let dir = std::env::temp_dir().join(format!("sm-retrieval-bench-{}", std::process::id()));
    let started = Instant::now();
    retrieval::build(&gallery, kind, HnswParams::default(), &dir)?;
    let build_s = started.elapsed().as_secs_f64();
    let index = Index::open(&dir)?;
    // Loading the graph is part of every `retrieve`: timed with the first batch.
    let started = Instant::now();
    let _ = index.search(&query_rows[..dim], 10)?;
    let first_query_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let _ = index.search(&query_rows, 10)?;
    let batch_s = started.elapsed().as_secs_f64();
    let (found, seconds) = index.search_timed(&query_rows, 10)?;
    let mut sorted = seconds.clone();
    sorted.sort_by(f64::total_cmp);
    let median_ms = sorted[sorted.len() / 2] * 1e3;
    let p95_ms = sorted[(sorted.len() * 95 / 100).min(sorted.len() - 1)] * 1e3;
    let exact: Vec<_> = query_rows
        .chunks_exact(dim)
        .map(|q| exact_nearest(&gallery.vectors, dim, q, 10))
        .collect();
    let recall = recall_against(&exact, &found);
    let bytes: u64 = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok()?.metadata().ok())
        .map(|m| m.len())
        .sum();
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "{}",
        serde_json::json!({
            "size": size, "dim": dim, "kind": kind.name(), "queries": queries,
            "build_s": build_s,
            "query_latency_ms_median": median_ms,
            "query_latency_ms_p95": p95_ms,
            "batch_queries_per_s": queries as f64 / batch_s,
            "first_search_s_with_load": first_query_s,
            "recall_at_10": recall,
            "index_bytes_on_disk": bytes,
            "peak_rss_mib": peak_rss_kib() as f64 / 1024.0,
            "rss_of_data_mib": rss_data as f64 / 1024.0,
        })
    );
    Ok(())
}
