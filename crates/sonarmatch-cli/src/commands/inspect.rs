//! `sonarmatch inspect`: what a labelled data set holds, and what is wrong with it.

use std::path::PathBuf;

use sonarmatch::core::data::{crops, Dataset};

/// Summarise a labelled data set: frames, classes, boxes per class, box-size percentiles,
/// and every problem found (malformed XML and missing images stop it; boxes outside the
/// frame or of zero size are listed).
///
/// Example: sonarmatch inspect ../shared/data/watertank
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The data set folder (Images/ + BoxAnnotations/, or a crop set).
    dir: PathBuf,
}

fn percentile(sorted: &[f32], q: f64) -> f32 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if crops::is_crop_set(&args.dir) {
        let (set, problems) = crops::load_checked(&args.dir)?;
        let mut counts = std::collections::BTreeMap::<String, usize>::new();
        for c in &set.objects {
            *counts
                .entry(c.info.class.clone().unwrap_or_default())
                .or_default() += 1;
        }
        println!("{} ({})", args.dir.display(), crops::LAYOUT);
        println!("  objects     {}", set.objects.len());
        println!("  background  {}", set.backgrounds.len());
        for (c, n) in counts {
            println!("    {c:<18} {n}");
        }
        println!("  problems    {}", problems.len());
        problems.iter().for_each(|p| println!("    {p}"));
        return Ok(());
    }
    let (dataset, mut report) = Dataset::load(&args.dir, &crate::reporter::Terminal)?;
    report.warnings.extend(dataset.check_images());
    let counts = dataset.class_counts();
    let boxes: usize = counts.values().sum();
    println!("{} ({})", args.dir.display(), report.layout);
    println!("  frames      {}", dataset.frames.len());
    println!("  boxes       {boxes} in {} classes", counts.len());
    let empty = dataset
        .frames
        .iter()
        .filter(|f| f.objects.is_empty())
        .count();
    println!("  frames without boxes {empty}");
    let mut sizes: Vec<(String, u32, u32)> = dataset
        .frames
        .iter()
        .map(|f| (format!("{}x{}", f.width, f.height), f.width, f.height))
        .collect();
    sizes.sort();
    sizes.dedup();
    println!(
        "  frame sizes {}",
        sizes
            .iter()
            .map(|s| s.0.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!("  boxes per class:");
    for (c, n) in &counts {
        println!("    {c:<18} {n}");
    }
    let mut widths: Vec<f32> = Vec::with_capacity(boxes);
    let mut heights: Vec<f32> = Vec::with_capacity(boxes);
    for a in dataset.frames.iter().flat_map(|f| &f.objects) {
        widths.push(a.bbox.w);
        heights.push(a.bbox.h);
    }
    widths.sort_by(f32::total_cmp);
    heights.sort_by(f32::total_cmp);
    println!("  box size percentiles (w x h, px):");
    for q in [0.05, 0.25, 0.5, 0.75, 0.95] {
        println!(
            "    p{:<3} {:>5.0} x {:<5.0}",
            (q * 100.0) as u32,
            percentile(&widths, q),
            percentile(&heights, q)
        );
    }
    if report.warnings.is_empty() {
        println!("  problems    none");
    } else {
        println!("  problems    {}", report.warnings.len());
        for w in &report.warnings {
            println!("    {w}");
        }
    }
    Ok(())
}
