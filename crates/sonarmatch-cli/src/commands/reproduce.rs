//! `sonarmatch reproduce`: the paper's tables and figures on a labelled data set.

use std::path::PathBuf;

use crate::reproduce::{self, Budget, Plan, Step};
use sonarmatch_core::pairs::make::PairParams;
use sonarmatch_core::pairs::split::SplitKind;
use sonarmatch_nets::DeviceKind;

/// Regenerate the paper's Tables 1-4 and ROC figures on a labelled data set.
///
/// Makes the pairs of splits D and S, runs the four keypoint matchers (thresholds tuned on
/// validation), trains the four learned baselines and the four networks, evaluates all on
/// test split D and the networks also on S, and writes REPORT/README.md, results.json and
/// the figures. Each step's result goes to REPORT/steps/<step>.json as soon as it finishes
/// and is never redone: a killed run resumes where it stopped (a network mid-training
/// resumes from its last epoch), and --steps runs a few steps at a time. Pair files and
/// weights go to REPORT/work/ (large; keep them out of version control).
///
/// Examples:
///   sonarmatch reproduce --data ../shared/data/watertank --out report/
///   sonarmatch reproduce --data ../shared/data/watertank --out report/ --steps sift,orb
///   sonarmatch reproduce --data synth/ --out quick/ --quick
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The data set (Images/ + BoxAnnotations/).
    #[arg(long)]
    pub data: PathBuf,
    /// The report folder (created; finished steps in it are kept).
    #[arg(long)]
    pub out: PathBuf,
    /// A small budget: 2 epochs of batch 32 on 2,500 training pairs, 1,000 test pairs.
    /// Minutes, not hours.
    #[arg(long)]
    pub quick: bool,
    /// Seed for pairs, splits, training and the bootstrap.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Only these steps (comma-separated): pairs, sift, surf, orb, akaze, rf-class,
    /// rf-score, svm-class, svr-score, two-chan-class, two-chan-score, siamese-class,
    /// siamese-score. The report is rebuilt from every finished step either way.
    #[arg(long, value_delimiter = ',')]
    pub steps: Option<Vec<String>>,
    /// Training epochs of the networks (default 5, or 2 with --quick).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Stop a network after this many epochs without a better validation AUC.
    #[arg(long)]
    pub patience: Option<usize>,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Where the networks train: cpu, or wgpu (GPU; needs the wgpu build feature).
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Use at most this many training pairs (a stratified seeded sample).
    #[arg(long)]
    pub max_train_pairs: Option<usize>,
    /// Use at most this many validation pairs (early stopping, keypoint tuning).
    #[arg(long)]
    pub max_val_pairs: Option<usize>,
    /// Evaluate at most this many test pairs.
    #[arg(long)]
    pub max_test_pairs: Option<usize>,
    /// Title of the report.
    #[arg(long, default_value = "sonarmatch: the paper's experiment")]
    pub title: String,
}

/// Turns the command line into a reproduction plan.
pub fn plan(args: &Args) -> anyhow::Result<(Plan, Vec<Step>)> {
    let mut budget = if args.quick {
        Budget::quick()
    } else {
        Budget::full()
    };
    if let Some(e) = args.epochs {
        budget.epochs = e;
    }
    budget.patience = args.patience;
    for (cap, arg) in [
        (&mut budget.max_train_pairs, args.max_train_pairs),
        (&mut budget.max_val_pairs, args.max_val_pairs),
        (&mut budget.max_test_pairs, args.max_test_pairs),
    ] {
        if arg.is_some() {
            *cap = arg;
        }
    }
    budget.learning_rate = args.lr;
    budget.device = match args.device.as_str() {
        "cpu" => DeviceKind::Cpu,
        "wgpu" => DeviceKind::Wgpu,
        other => anyhow::bail!("unknown device {other:?}: expected cpu or wgpu"),
    };
    let steps = match &args.steps {
        None => Step::all(),
        Some(names) => names
            .iter()
            .map(|n| Step::parse(n))
            .collect::<anyhow::Result<_>>()?,
    };
    let plan = Plan {
        data: args.data.clone(),
        out: args.out.clone(),
        seed: args.seed,
        budget,
        pairs: PairParams::watertank(SplitKind::D, args.seed).check()?,
    };
    Ok((plan, steps))
}

/// Runs the steps of `plan` in order, then assembles the report; prints the headline table.
pub fn execute(plan: &Plan, steps: &[Step], title: &str) -> anyhow::Result<()> {
    std::fs::create_dir_all(&plan.out)?;
    let started = std::time::Instant::now();
    for (i, step) in steps.iter().enumerate() {
        eprintln!("[{}/{}] {}", i + 1, steps.len(), step.name());
        reproduce::run_step(plan, step)?;
    }
    let table = reproduce::assemble(plan, title)?;
    println!("{table}");
    println!(
        "report: {} ({:.0} s)",
        plan.out.join("README.md").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (plan, steps) = plan(&args)?;
    execute(&plan, &steps, &args.title)
}
