//! `sonarmatch reproduce`: the paper's tables and figures on a labelled data set.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use sonarmatch::core::eval::report::PaperColumns;
use sonarmatch::core::pairs::make::PairParams;
use sonarmatch::core::pairs::split::SplitKind;
use sonarmatch::core::synth;
use sonarmatch::nets::model::Init;
use sonarmatch::nets::{DeviceKind, SwapBatching};
use sonarmatch::progress::Reporter;
use sonarmatch::reproduce::{self, Budget, Plan, Step};

use crate::reporter::Terminal;
use crate::values;

/// Regenerate the paper's Tables 1-4 and ROC figures on a labelled data set.
///
/// Makes the pairs of splits D and S, runs the four keypoint matchers (thresholds tuned on
/// validation), trains the four learned baselines, the four networks and the descriptor
/// network (siamese-descriptor, not in the paper), evaluates all on test split D and the
/// networks also on S (the siamese ones and SIFT's mean descriptor also for retrieval), then
/// the presets over three training seeds or --seeds, whichever is more (step `best`, the
/// best single recipe `train --model best`: "sonarmatch best"; step `best-descriptor`, its
/// schedule on siamese-descriptor; each its own recipe, of which the budget's flags change only
/// --device and the caps on pairs), the presets' runs as one ensemble (step
/// `best-ensemble`: "sonarmatch ensemble"; these three steps not with --quick or on
/// synthetic data unless --steps names them), then the ensemble of the five networks
/// (network-ensemble: their mean match probability), and writes REPORT/README.md,
/// results.json and
/// the figures. Each step's result goes to REPORT/steps/<step>.json as soon as it finishes
/// with the inputs it was made from (a fingerprint of the data or of the pair files, the
/// seed, the budget): it is kept while they are unchanged and redone when they changed. A
/// killed run resumes where it stopped (a network mid-training resumes from its last
/// epoch), and --steps runs a few steps at a time. Pair files and weights go to
/// REPORT/work/ (large; keep them out of version control).
///
/// Examples:
///   sonarmatch reproduce --data ../shared/data/watertank --out report/
///   sonarmatch reproduce --data ../shared/data/watertank --out report/ --steps sift,orb
///   sonarmatch reproduce --data synth/ --out quick/ --quick
///   sonarmatch reproduce --data synth/ --out quick/ --quick --seeds 3 --steps two-chan-class
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The data set (Images/ + BoxAnnotations/).
    #[arg(long)]
    pub data: PathBuf,
    /// The report folder (created; finished steps in it are kept).
    #[arg(long)]
    pub out: PathBuf,
    /// A small budget: 2 epochs of batch 32 on 2,500 training pairs (6,000 for
    /// siamese-descriptor, which also scores each test pair mirrored), 1,000 test pairs,
    /// the siamese classifiers' swaps batched together, no dropout, obj-obj- training pairs
    /// weighing 1.5. Minutes, not hours.
    #[arg(long)]
    pub quick: bool,
    /// Seed for pairs, splits, training and the bootstrap.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Only these steps (comma-separated). The report is rebuilt from every finished step
    /// either way.
    #[arg(long, value_delimiter = ',', value_parser = values::steps())]
    pub steps: Option<Vec<Step>>,
    /// Train each network with this many seeds (the seed, seed + 1, ...) on the same
    /// pairs: the report then gives each network's AUC by seed with mean and standard
    /// deviation and the ensemble of its seeds. "sonarmatch best" (results.json's d.best
    /// and s.best) is preset best's seeds where step best ran (three seeds, or this many if
    /// more), else the network with the best mean validation AUC; "sonarmatch ensemble"
    /// (d.ensemble, s.ensemble) the presets' runs where step best-ensemble ran, else the
    /// ensemble of best's seeds. Give the same --seeds on every later run into the same
    /// report (more seeds keep the runs of the seeds already trained).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub seeds: u64,
    /// Training epochs of the networks (default 5, or 2 with --quick).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Pairs per batch of the networks (default 128, or 32 with --quick).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Stop a network after this many epochs without a better validation AUC.
    #[arg(long)]
    pub patience: Option<usize>,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Where the networks train: cpu, or wgpu (GPU; needs the wgpu build feature).
    #[arg(long, default_value = "cpu", value_parser = values::devices())]
    pub device: DeviceKind,
    /// The networks' initial weights: default (burn's, as PyTorch's: Kaiming uniform
    /// with a = sqrt(5)), glorot (Glorot-uniform weights and zero biases, as Keras in 2017)
    /// he (He-uniform weights for ReLU, variance 2 / fan_in, and zero biases) or
    /// siamese-he (he for siamese-class and siamese-score, default for the others: the
    /// demo's).
    #[arg(long, default_value = "default", value_parser = values::inits())]
    pub init: Init,
    /// Where the networks batch each pair's swapped copy: apart, together or
    /// siamese-together (see `train --help`). Default: apart, or siamese-together with
    /// --quick.
    #[arg(long, value_parser = values::swap_batchings())]
    pub swap_batching: Option<SwapBatching>,
    #[command(flatten)]
    pub augment: super::train::AugmentArgs,
    /// Validate and keep the networks' moving average of weights with this decay (see
    /// `train --help`); off by default.
    #[arg(long, value_name = "DECAY")]
    pub weight_average: Option<f64>,
    /// Weight of each obj-obj- training pair in the networks' loss (see `train --help`):
    /// 1, the paper's, or 1.5 with --quick.
    #[arg(long, value_name = "W")]
    pub hard_negative_weight: Option<f64>,
    /// Dropout probability after the networks' hidden FC layers (see `train --help`):
    /// the paper's 0.5, or 0 with --quick (two epochs are too few for it to pay).
    #[arg(long, value_name = "P")]
    pub dropout: Option<f64>,
    /// Use at most this many training pairs (a stratified seeded sample), in every
    /// method's step, siamese-descriptor's too unless `--descriptor-train-pairs` is given;
    /// `--quick` alone gives 2,500, and 6,000 to siamese-descriptor.
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub max_train_pairs: Option<usize>,
    /// siamese-descriptor's own cap on training pairs, in place of `--max-train-pairs` and
    /// `--quick`'s 6,000; the other methods keep theirs (all pairs without `--quick` or
    /// `--max-train-pairs`).
    #[arg(long, value_name = "N", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub descriptor_train_pairs: Option<usize>,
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
    if let Some(b) = args.batch {
        budget.batch_size = b;
    }
    budget.patience = args.patience;
    // A cap named on the command line is every network's, the descriptor's included,
    // unless its own share is named too.
    if args.max_train_pairs.is_some() {
        budget.descriptor_train_pairs = None;
    }
    if args.descriptor_train_pairs.is_some() {
        budget.descriptor_train_pairs = args.descriptor_train_pairs;
    }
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
    budget.device = args.device;
    budget.init = args.init;
    if let Some(batching) = args.swap_batching {
        budget.swap_batching = batching;
    }
    budget.augment = args.augment.config();
    budget.weight_average = args.weight_average;
    if let Some(weight) = args.hard_negative_weight {
        budget.hard_negative_weight = weight;
    }
    if let Some(p) = args.dropout {
        budget.dropout = p;
    }
    // Refused now, not after the pairs and every classic method have run.
    budget.augment.validate()?;
    if let Some(decay) = budget.weight_average {
        sonarmatch::nets::average::check_decay(decay)?;
    }
    sonarmatch::nets::model::check_dropout(budget.dropout).context("--dropout")?;
    sonarmatch::nets::training::check_hard_negative_weight(budget.hard_negative_weight)
        .context("--hard-negative-weight")?;
    if budget.swap_batching != SwapBatching::Apart && !SwapBatching::splits_batch(budget.batch_size)
    {
        anyhow::bail!(
            "--swap-batching {} needs an even --batch (half pairs, half their swaps), got {}",
            budget.swap_batching.name(),
            budget.batch_size
        );
    }
    let plan = Plan {
        data: args.data.clone(),
        out: args.out.clone(),
        seed: args.seed,
        budget,
        pairs: PairParams::watertank(SplitKind::D, args.seed).check()?,
        seeds: usize::try_from(args.seeds)?,
        // The paper's figures are for comparing only on its data under its protocol.
        paper_columns: if args.quick || synth::is_synthetic(&args.data) {
            PaperColumns::Reference
        } else {
            PaperColumns::Compare
        },
        // The presets are the real data's measured recipes: no claim to be best on others.
        presets: !args.quick && !synth::is_synthetic(&args.data),
    };
    let steps = args.steps.clone().unwrap_or_else(|| plan.default_steps());
    Ok((plan, steps))
}

/// Runs the steps of `plan` in order (the pairs first when a later step needs them), one
/// line as each starts and ends, then assembles the report; prints the headline table.
pub fn execute(plan: &Plan, steps: &[Step], title: &str) -> anyhow::Result<()> {
    std::fs::create_dir_all(&plan.out)?;
    let started = Instant::now();
    // The pairs step first (every method step reads its files), each network's seeds
    // step after it, the ensembles last.
    let todo = plan.expand(steps);
    // Whether a step of this run wrote a new record: the report on disk then no longer
    // shows the steps as they stand.
    let mut redone = false;
    for (i, step) in todo.iter().enumerate() {
        let step_started = Instant::now();
        eprintln!("[{}/{}] {} ...", i + 1, todo.len(), step.label());
        let had_record = plan.record_path(step).is_file();
        let (record, kept) = match reproduce::run_step(plan, step, &Terminal) {
            Ok(done) => done,
            Err(e) => {
                // The report is rebuilt from the steps that stand, so that it does not go on
                // showing what they no longer say, where an earlier step of this run wrote
                // a new record, where this one removed its record to redo it, or where it
                // kept a record it could not redo (what it is made from is missing: its
                // record is stale, left for a run that has those files); then the error.
                let stale = || {
                    matches!(
                        plan.step_state(step),
                        Ok((_, _, reproduce::RecordState::Stale(_)))
                    )
                };
                let removed = had_record && !plan.record_path(step).is_file();
                if redone || removed || (had_record && stale()) {
                    match reproduce::assemble(plan, title) {
                        Ok(a) => eprintln!(
                            "report rebuilt from the finished steps, without {}: {}",
                            step.label(),
                            a.readme.display()
                        ),
                        Err(rebuild) => Terminal.warn(&format!(
                            "the report may still show figures of steps that changed or of \
                             {}'s record: rebuilding it failed: {rebuild}",
                            step.label()
                        )),
                    }
                }
                return Err(anyhow::Error::new(e).context(format!("step {}", step.label())));
            }
        };
        redone |= !kept;
        let result = match (&record.d, step) {
            (Some(d), Step::Seeds(_) | Step::Preset(_)) => {
                format!("ensemble of the seeds: AUC {:.3} on D", d.auc)
            }
            (Some(d), Step::PresetEnsemble) => {
                format!("ensemble of the presets' runs: AUC {:.3} on D", d.auc)
            }
            (Some(d), Step::Ensemble) => {
                format!("ensemble of the networks: AUC {:.3} on D", d.auc)
            }
            (Some(d), _) => format!("AUC {:.3} on D", d.auc),
            (None, _) => "pairs written".into(),
        };
        if kept {
            eprintln!(
                "[{}/{}] {}: {result} (kept from an earlier run)",
                i + 1,
                todo.len(),
                step.label()
            );
        } else {
            eprintln!(
                "[{}/{}] {}: {result} ({:.0} s)",
                i + 1,
                todo.len(),
                step.label(),
                step_started.elapsed().as_secs_f64()
            );
        }
    }
    let assembled = reproduce::assemble(plan, title)?;
    for (step, why) in &assembled.stale {
        // A seeds step is selected by its network's name.
        let name = step.strip_suffix(reproduce::SEEDS_SUFFIX).unwrap_or(step);
        // An ensemble redoes only once its members' steps are current.
        let members = if *step == Step::PresetEnsemble.label() {
            " (after the presets' steps, if they are stale too)"
        } else if *step == Step::Ensemble.label() {
            " (after the networks' steps, if they are stale too)"
        } else {
            ""
        };
        Terminal.warn(&format!(
            "{step}: left out of the report, {why}; `--steps {name}` redoes it{members}"
        ));
    }
    // No table where no step of Table 1 ran (only presets, say).
    if assembled.table.lines().count() > 1 {
        println!("{}", assembled.table);
    }
    if let Some(t) = &assembled.takeaway {
        println!("{t}\n");
    }
    println!(
        "report: {} ({:.0} s)",
        assembled.readme.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (plan, steps) = plan(&args)?;
    execute(&plan, &steps, &args.title)
}

#[cfg(test)]
mod tests {
    use clap::Parser;
    use sonarmatch::core::Method;

    use super::super::{Cli, Command};

    fn plan_of(extra: &[&str]) -> sonarmatch::reproduce::Plan {
        let mut argv = vec!["sonarmatch", "reproduce", "--data", "d", "--out", "o"];
        argv.extend_from_slice(extra);
        let Command::Reproduce(args) = Cli::try_parse_from(argv).expect("parses").command else {
            panic!("not the reproduce command");
        };
        super::plan(&args).expect("a plan").0
    }

    #[test]
    fn training_caps_on_the_command_line_and_the_descriptors_own() {
        let quick = plan_of(&["--quick"]).budget;
        assert_eq!(
            quick.for_method(Method::SiameseDescriptor).max_train_pairs,
            Some(6000)
        );
        assert_eq!(
            quick.for_method(Method::TwoChanClass).max_train_pairs,
            Some(2500)
        );
        // A cap is every method's, the descriptor's included...
        let capped = plan_of(&["--quick", "--max-train-pairs", "400"]).budget;
        for m in [Method::SiameseDescriptor, Method::TwoChanClass] {
            assert_eq!(capped.for_method(m).max_train_pairs, Some(400), "{m}");
        }
        // ...unless the descriptor's own is named too, or alone.
        for (extra, others) in [
            (&["--quick", "--max-train-pairs", "400"][..], Some(400)),
            (&["--quick"][..], Some(2500)),
            (&[][..], None),
        ] {
            let mut argv = extra.to_vec();
            argv.extend(["--descriptor-train-pairs", "900"]);
            let b = plan_of(&argv).budget;
            assert_eq!(
                b.for_method(Method::SiameseDescriptor).max_train_pairs,
                Some(900),
                "{argv:?}"
            );
            assert_eq!(
                b.for_method(Method::TwoChanClass).max_train_pairs,
                others,
                "{argv:?}"
            );
        }
        // The full budget: every pair for everyone.
        let full = plan_of(&[]).budget;
        assert_eq!(
            full.for_method(Method::SiameseDescriptor).max_train_pairs,
            None
        );
        // A cap of no pairs is refused where it is named.
        for flag in ["--max-train-pairs", "--descriptor-train-pairs"] {
            let argv = [
                "sonarmatch",
                "reproduce",
                "--data",
                "d",
                "--out",
                "o",
                flag,
                "0",
            ];
            assert!(Cli::try_parse_from(argv).is_err(), "{flag} 0");
        }
    }
}
