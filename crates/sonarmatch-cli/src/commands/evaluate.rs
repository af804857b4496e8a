//! `sonarmatch evaluate`: score a pair file with one or more scorers and report the
//! paper's measures (AUC, accuracy per pair kind) plus FPR95 and a bootstrap interval.

use std::path::PathBuf;

use anyhow::Context;
use sonarmatch::core::eval::{self, plot, report, EvalOptions, Evaluation};
use sonarmatch::core::pairs::{format, PairKind};
use sonarmatch::core::{io, Scorer};

use crate::reporter::Terminal;

/// Arguments of `sonarmatch evaluate`.
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Repeat the flag to compare several scorers in one table and one ROC figure.
    #[arg(
        long = "scorer",
        required_unless_present = "descriptors",
        requires = "pairs",
        value_name = "RUN_DIR|MATCHER",
        help = crate::values::scorer_help()
    )]
    scorers: Vec<String>,

    /// The pairs to evaluate on: a `.pairs` file from `sonarmatch pairs`, e.g.
    /// `d/test.pairs` for the paper's test split D. Never a training file, if the numbers
    /// are to mean anything.
    #[arg(long, value_name = "FILE.pairs")]
    pairs: Option<PathBuf>,

    /// Retrieval instead of (or besides) verification: a descriptor file from `sonarmatch
    /// embed` of a pair file's patches. Each object patch queries all the others
    /// (background patches are distractors); mAP and recall@1/5/10, where a query's
    /// positives are the other objects of its class. Repeat to compare models.
    #[arg(long, value_name = "FILE.desc")]
    descriptors: Vec<PathBuf>,

    /// Also write the results as JSON: one object for one scorer (keys scorer, pairs,
    /// auc, auc_ci, fpr95, accuracy, mean_accuracy, per_kind, threshold, roc, ...), an
    /// array of such objects, in flag order, for several.
    #[arg(long, value_name = "OUT.json")]
    json: Option<PathBuf>,

    /// Draw the ROC curves of all scorers on one figure. The extension picks the format:
    /// `.png` or `.svg`. Repeat the flag to write both.
    #[arg(long, value_name = "OUT.png|OUT.svg")]
    roc: Vec<PathBuf>,

    /// Title of the ROC figure [default: the pair file's name].
    #[arg(long)]
    title: Option<String>,

    /// Also save every pair's score as CSV, columns `scorer,index,label,kind,score`
    /// (index into the pair file, label 1 for a match), to plot or test them elsewhere.
    #[arg(long, value_name = "OUT.csv")]
    scores: Option<PathBuf>,

    /// Also break the figures down by object class: each class's AUC (its matches against
    /// the negatives it is part of) and, for every ordered pairing (class of a | class of
    /// b, background included), the share of pairs called a match. Shows which classes
    /// and which orders a scorer fails on; with --json, each object gets a "by_class" key.
    #[arg(long)]
    by_class: bool,

    /// Bootstrap replicates behind the AUC's 95% interval. More gives a steadier
    /// interval; 1000 takes well under a second on 10,000 pairs.
    #[arg(long, value_name = "N", default_value_t = eval::bootstrap::DEFAULT_RESAMPLES,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    bootstrap: usize,

    /// Seed of the bootstrap: the same seed gives the same interval.
    #[arg(long, default_value_t = eval::bootstrap::DEFAULT_SEED)]
    seed: u64,

    /// Pairs handed to a scorer at once. Larger batches make networks faster and use
    /// more memory; keypoint matchers do not care.
    #[arg(long, value_name = "N", default_value_t = eval::DEFAULT_BATCH_SIZE,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    batch_size: usize,
}

/// What each column means, and an example; shown under the options.
const AFTER_HELP: &str = "\
Prints one row a scorer: AUC (exact; tied scores count one half) with its 95% bootstrap
interval, FPR95 (false positive rate at the first threshold reaching 95% true positive
rate; 100% when more than 5% of the matches share the lowest score, as keypoint matchers'
zero counts do), accuracy at the scorer's decision (probability above 0.5, or at least one
good keypoint match) overall and per pair kind, and the paper's mean accuracy (the mean of
the three kinds).

Example:
  sonarmatch evaluate --scorer runs/two-chan-class --scorer orb --pairs d/test.pairs \\
    --roc roc.png --roc roc.svg --json eval.json";

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.pairs.is_some() && args.scorers.is_empty() {
        anyhow::bail!("--pairs needs at least one --scorer to evaluate");
    }
    if args.scorers.is_empty() && (!args.roc.is_empty() || args.scores.is_some()) {
        anyhow::bail!("--roc and --scores are of verification: they need --scorer and --pairs");
    }
    if !args.descriptors.is_empty() && !args.scorers.is_empty() && args.json.is_some() {
        anyhow::bail!(
            "--json holds either the verification figures (--scorer) or the retrieval figures \
             (--descriptors); run evaluate once for each"
        );
    }
    if !args.descriptors.is_empty() {
        retrieval(&args)?;
    }
    match args.pairs.clone() {
        Some(pairs_path) => verification(args, pairs_path),
        None => Ok(()),
    }
}

/// `--descriptors`: the retrieval table (and JSON when only retrieval is asked for).
fn retrieval(args: &Args) -> anyhow::Result<()> {
    use sonarmatch::core::descriptors::DescriptorSet;
    use sonarmatch::core::retrieval::metrics;
    let mut reports = Vec::new();
    println!(
        "{:<30} {:>8} {:>7} {:>6} {:>6} {:>6}   descriptors",
        "model", "queries", "mAP", "R@1", "R@5", "R@10"
    );
    for path in &args.descriptors {
        let set = DescriptorSet::read(path)?;
        let r = metrics::evaluate(&set).with_context(|| format!("{}", path.display()))?;
        let at = |k: usize| {
            r.overall
                .recall_at
                .iter()
                .find(|(kk, _)| *kk == k)
                .map_or(0.0, |(_, v)| *v)
        };
        println!(
            "{:<30} {:>8} {:>7.3} {:>6.3} {:>6.3} {:>6.3}   {} ({} patches, {} background)",
            set.model.name,
            r.overall.queries,
            r.overall.map,
            at(1),
            at(5),
            at(10),
            path.display(),
            r.gallery,
            r.background
        );
        if r.queries_without_positive > 0 {
            eprintln!(
                "  {}: {} object patches have no other object of their class and were not \
                 scored",
                path.display(),
                r.queries_without_positive
            );
        }
        reports.push(serde_json::json!({
            "model": set.model,
            "descriptors": path.display().to_string(),
            "retrieval": r,
        }));
    }
    if args.scorers.is_empty() {
        if let Some(path) = &args.json {
            io::refuse_output_over_input(path, &args.descriptors)?;
            match reports.as_slice() {
                [one] => io::write_json_atomic(path, one)?,
                many => io::write_json_atomic(path, &many)?,
            }
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}

fn verification(args: Args, pairs_path: PathBuf) -> anyhow::Result<()> {
    // Refuse bad output names, pair files and scorer specs before minutes of scoring.
    for path in &args.roc {
        plot::figure_format(path)?;
    }
    for out in args.json.iter().chain(&args.roc).chain(&args.scores) {
        io::refuse_output_over_input(out, &io::inputs_with_scorers(&[&pairs_path], &args.scorers))?;
    }
    let pairs = format::read(&pairs_path)?;
    let loaded: Vec<Box<dyn Scorer>> = args
        .scorers
        .iter()
        .map(|spec| sonarmatch::scorer(spec).with_context(|| format!("--scorer {spec}")))
        .collect::<anyhow::Result<_>>()?;
    let labels: Vec<bool> = pairs.pairs.iter().map(|p| p.label).collect();
    let kinds: Vec<PairKind> = pairs.pairs.iter().map(|p| p.kind).collect();
    let opts = EvalOptions {
        bootstrap_resamples: args.bootstrap,
        seed: args.seed,
        batch_size: args.batch_size,
    };

    let mut evaluations = Vec::with_capacity(loaded.len());
    let mut all_scores = Vec::with_capacity(loaded.len());
    for (spec, scorer) in args.scorers.iter().zip(&loaded) {
        let scores = eval::score_pairs(scorer.as_ref(), &pairs, &opts, &Terminal)
            .with_context(|| format!("scoring {} with --scorer {spec}", pairs_path.display()))?;
        let evaluation = eval::evaluate_scores(
            &scorer.name(),
            &scores,
            &labels,
            &kinds,
            scorer.threshold(),
            &opts,
        )
        .with_context(|| format!("evaluating --scorer {spec} on {}", pairs_path.display()))?;
        evaluations.push(evaluation);
        all_scores.push(scores);
    }

    println!(
        "{}: {} pairs, {} matches",
        pairs_path.display(),
        pairs.len(),
        pairs.positives()
    );
    print!("{}", report::text_table(&evaluations));

    let mut objects = Vec::with_capacity(evaluations.len());
    for (e, scores) in evaluations.iter().zip(&all_scores) {
        let mut object = serde_json::to_value(e)?;
        if args.by_class {
            let figures = eval::by_class::by_class(&pairs, scores, e.threshold)
                .with_context(|| format!("{} by class", e.scorer))?;
            println!("\n{} by class (threshold {}):", e.scorer, e.threshold);
            print!("{}", eval::by_class::text(&figures));
            if let Some(map) = object.as_object_mut() {
                map.insert("by_class".into(), serde_json::to_value(&figures)?);
            }
        }
        objects.push(object);
    }
    if let Some(path) = &args.json {
        match objects.as_slice() {
            [one] => io::write_json_atomic(path, one)?,
            many => io::write_json_atomic(path, &many)?,
        }
        eprintln!("wrote {}", path.display());
    }
    if !args.roc.is_empty() {
        let labels = legend_labels(&evaluations, &args.scorers);
        let curves: Vec<(&str, &eval::RocCurve)> = labels
            .iter()
            .zip(&evaluations)
            .map(|(l, e)| (l.as_str(), &e.roc))
            .collect();
        let title = args.title.clone().unwrap_or_else(|| {
            pairs_path.file_name().map_or_else(
                || pairs_path.display().to_string(),
                |n| n.to_string_lossy().into(),
            )
        });
        for path in &args.roc {
            plot::roc_figure(&curves, &title, path)?;
            eprintln!("wrote {}", path.display());
        }
    }
    if let Some(path) = &args.scores {
        write_scores_csv(path, &pairs, &evaluations, &all_scores)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Legend labels: the scorer names, or where two scorers share a name, the name with the
/// `--scorer` argument that loaded it, so that every curve can be told apart.
fn legend_labels(evaluations: &[Evaluation], specs: &[String]) -> Vec<String> {
    evaluations
        .iter()
        .zip(specs)
        .map(|(e, spec)| {
            let shared = evaluations.iter().filter(|o| o.scorer == e.scorer).count() > 1;
            if shared {
                format!("{} [{spec}]", e.scorer)
            } else {
                e.scorer.clone()
            }
        })
        .collect()
}

fn write_scores_csv(
    path: &std::path::Path,
    pairs: &sonarmatch::core::pairs::PairSet,
    evaluations: &[Evaluation],
    scores: &[Vec<f32>],
) -> anyhow::Result<()> {
    let runs: Vec<(&str, &[f32])> = evaluations
        .iter()
        .zip(scores)
        .map(|(e, s)| (e.scorer.as_str(), s.as_slice()))
        .collect();
    eval::scores_csv::write(path, pairs, &runs)?;
    Ok(())
}
