//! `sonarmatch synth`: write the built-in synthetic sonar data set.

use std::path::PathBuf;

use anyhow::Context;

use crate::reporter::Terminal;
use sonarmatch::core::synth::{self, SynthConfig};

/// Write synthetic forward-looking sonar frames with box labels, in the water-tank layout
/// (DIR/Images/*.png and DIR/BoxAnnotations/*.xml), so that every other command can read them
/// with `--data DIR`. The frames model a sonar fan with range-dependent gain, speckle, and ten
/// classes of debris whose highlights and shadows change with pose; docs/synthetic-sonar.md
/// says what is modelled and what is not.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder to write into; created if missing. It must hold no files but synthetic frames
    /// of an earlier run (and those only with --overwrite).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Number of frames. The default (300 frames, 2 to 4 objects each) gives about 90
    /// objects a class: enough for the pairs and split D, written in seconds.
    #[arg(long, default_value_t = SynthConfig::default().frames, value_name = "N")]
    pub frames: usize,

    /// Seed of every random choice: the same seed writes byte-identical files.
    #[arg(long, default_value_t = SynthConfig::default().seed, value_name = "S")]
    pub seed: u64,

    /// Fewest labelled objects a frame tries to hold (a crowded frame may hold fewer).
    #[arg(long, default_value_t = SynthConfig::default().min_objects, value_name = "N")]
    pub min_objects: usize,

    /// Most labelled objects in a frame (at most 8).
    #[arg(long, default_value_t = SynthConfig::default().max_objects, value_name = "N")]
    pub max_objects: usize,

    /// Distinct instances of each class; each is seen in many poses and at many ranges, so
    /// fewer instances make same-class pairs look more alike.
    #[arg(long, default_value_t = SynthConfig::default().instances_per_class, value_name = "N")]
    pub instances: usize,

    /// Chance (0 to 1) that a frame shows the tank wall, labelled `Wall` like the real data.
    #[arg(long, default_value_t = SynthConfig::default().wall_probability, value_name = "P")]
    pub wall_probability: f64,

    /// Replace synthetic frames already in DIR instead of refusing.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let config = SynthConfig {
        frames: args.frames,
        seed: args.seed,
        min_objects: args.min_objects,
        max_objects: args.max_objects,
        instances_per_class: args.instances,
        wall_probability: args.wall_probability,
        overwrite: args.overwrite,
        ..SynthConfig::default()
    };
    let started = std::time::Instant::now();
    let summary = synth::generate(&config, &args.out, &Terminal)
        .with_context(|| format!("writing synthetic frames to {}", args.out.display()))?;
    println!(
        "{} in {:.1} s",
        describe(&summary, &args.out),
        started.elapsed().as_secs_f64()
    );
    for (class, n) in &summary.objects {
        println!("  {class:<16} {n}");
    }
    Ok(())
}

/// What was written, in two lines a person reads: frames, objects, classes and the split.
pub fn describe(summary: &synth::SynthSummary, dir: &std::path::Path) -> String {
    let total: usize = summary.objects.values().sum();
    format!(
        "synthetic sonar: {} frames with {total} objects of {} classes and {} wall views in {}\n\
         split D: train on {}; test on the unseen {}",
        summary.frames,
        summary.objects.len(),
        summary.walls,
        dir.display(),
        synth::SYNTH_TRAIN_CLASSES.join(", "),
        synth::SYNTH_TEST_CLASSES.join(", ")
    )
}
