//! `sonarmatch baseline train`: fit a random forest or SVM baseline on a pair file.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use sonarmatch_core::baselines::learned::{
    self, features::FeatureParams, forest::ForestParams, svm::SvmParams, LearnedMethod,
    LearnedParams,
};
use sonarmatch_core::pairs::format;
use sonarmatch_core::Scorer;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub action: Action,
}

#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Train a learned baseline on downsampled pixels and save it as a run directory.
    ///
    /// Each pair becomes both patches box-averaged to SIDExSIDE and concatenated. The run
    /// directory (config.json + model.postcard) works wherever a trained network does:
    /// `sonarmatch evaluate --scorer RUN_DIR`, `sonarmatch score --scorer RUN_DIR`.
    Train(TrainArgs),
}

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Which baseline: rf-class (random forest, P(match) = share of trees voting match),
    /// rf-score (random forest regressing the 0/1 label), svm-class (RBF SVM, Platt-scaled
    /// P(match)), svr-score (RBF support vector regression of the 0/1 label).
    #[arg(long, value_parser = ["rf-class", "rf-score", "svm-class", "svr-score"])]
    pub method: String,
    /// Training pairs (a .pairs file from `sonarmatch pairs`).
    #[arg(long, value_name = "FILE.pairs")]
    pub train: PathBuf,
    /// Validation pairs: fits svm-class's Platt scaling and gives the validation AUC
    /// printed and saved. Without it svm-class holds out part of the training pairs.
    #[arg(long, value_name = "FILE.pairs")]
    pub val: Option<PathBuf>,
    /// Run directory to write (created; an existing model there is replaced).
    #[arg(long, value_name = "RUN_DIR")]
    pub out: PathBuf,
    /// Seed of every random choice (bootstrap samples, split features, SVM subset).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Side of each downsampled patch; must divide 96. 24 gives 2 x 576 = 1152 features.
    #[arg(long, default_value_t = learned::features::DEFAULT_SIDE)]
    pub feature_side: usize,
    /// Do not add each training pair swapped, (B, A), beside (A, B).
    #[arg(long)]
    pub no_swap: bool,
    /// Trees in a forest.
    #[arg(long, default_value_t = learned::forest::DEFAULT_TREES)]
    pub trees: usize,
    /// Deepest a forest tree may grow (default: until its leaves are pure).
    #[arg(long)]
    pub max_depth: Option<u16>,
    /// Features tried at each split of a tree (default: square root of the feature count).
    #[arg(long)]
    pub max_features: Option<usize>,
    /// Training rows of the kernel machines: a seeded random subset, since their solver
    /// time grows faster than linearly (with swap, half are pairs and half their swaps).
    #[arg(long, default_value_t = learned::svm::DEFAULT_SUBSET)]
    pub svm_subset: usize,
    /// SVM soft-margin penalty C.
    #[arg(long, default_value_t = SvmParams::default().c)]
    pub svm_c: f64,
    /// RBF width gamma (default: 1 / (features x variance of the training values), as
    /// scikit-learn's gamma="scale").
    #[arg(long)]
    pub svm_gamma: Option<f64>,
    /// Width of the SVR's insensitive tube.
    #[arg(long, default_value_t = SvmParams::default().epsilon)]
    pub svr_epsilon: f64,
    /// After training, score these pairs and print their AUC, accuracy at 0.5 and the
    /// scoring time (a quick check; `sonarmatch evaluate` gives the full report).
    #[arg(long, value_name = "FILE.pairs")]
    pub test: Option<PathBuf>,
    /// Write the training and --test figures (seconds, AUC, accuracy) to this JSON file.
    #[arg(long, value_name = "FILE.json", requires = "test")]
    pub report: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.action {
        Action::Train(a) => train(a),
    }
}

fn train(args: TrainArgs) -> anyhow::Result<()> {
    let method = LearnedMethod::from_name(&args.method)?;
    sonarmatch_core::io::refuse_output_over_input(&args.out, &[&args.train])?;
    sonarmatch_core::io::check_run_dir_kind(&args.out, learned::SCORER_KIND)?;
    let params = LearnedParams {
        features: FeatureParams {
            side: args.feature_side,
        },
        swap: !args.no_swap,
        forest: ForestParams {
            n_trees: args.trees,
            max_depth: args.max_depth,
            max_features: args.max_features,
            ..ForestParams::default()
        },
        svm: SvmParams {
            subset: args.svm_subset,
            c: args.svm_c,
            gamma: args.svm_gamma,
            epsilon: args.svr_epsilon,
            ..SvmParams::default()
        },
        ..LearnedParams::default()
    };
    params.validate()?;
    let train_set = format::read(&args.train)
        .with_context(|| format!("reading training pairs {}", args.train.display()))?;
    let val_set = match &args.val {
        Some(p) => Some(
            format::read(p).with_context(|| format!("reading validation pairs {}", p.display()))?,
        ),
        None => None,
    };
    eprintln!(
        "training {method} on {} pairs ({} features a pair{})",
        train_set.len(),
        params.features.dim(),
        if params.swap {
            ", with swapped copies"
        } else {
            ""
        }
    );
    let started = Instant::now();
    let model = learned::train(method, &params, &train_set, val_set.as_ref(), args.seed)?;
    model
        .save(&args.out)
        .with_context(|| format!("saving the model to {}", args.out.display()))?;
    let info = model.info();
    println!(
        "{method}: fitted on {} rows in {:.1} s (model size {}{}), saved to {}",
        info.fitted_rows,
        info.fit_seconds,
        info.model_size,
        if method.is_kernel_machine() {
            " support vectors"
        } else {
            " trees"
        },
        args.out.display()
    );
    if let Some(auc) = info.val_auc {
        println!(
            "validation AUC {auc:.4} on {} pairs ({:.1} s in all)",
            info.val_pairs,
            started.elapsed().as_secs_f64()
        );
    }
    if let Some(test_path) = &args.test {
        let test_set = format::read(test_path)
            .with_context(|| format!("reading test pairs {}", test_path.display()))?;
        let scoring = Instant::now();
        let scores = model.score_set(&test_set)?;
        let predict_seconds = scoring.elapsed().as_secs_f64();
        let labels: Vec<u32> = test_set.pairs.iter().map(|p| u32::from(p.label)).collect();
        let auc = learned::auc::auc(&scores, &labels);
        let right = scores
            .iter()
            .zip(&labels)
            .filter(|(s, &l)| (**s > model.threshold()) == (l == 1))
            .count();
        let accuracy = right as f64 / test_set.len().max(1) as f64;
        println!(
            "test: AUC {} accuracy {:.1}% on {} pairs, scored in {predict_seconds:.1} s",
            auc.map_or("n/a (one class)".to_string(), |a| format!("{a:.4}")),
            100.0 * accuracy,
            test_set.len()
        );
        if let Some(report) = &args.report {
            let value = serde_json::json!({
                "method": method.name(),
                "fit_seconds": info.fit_seconds,
                "fitted_rows": info.fitted_rows,
                "model_size": info.model_size,
                "val_auc": info.val_auc,
                "test_pairs": test_set.len(),
                "predict_seconds": predict_seconds,
                "test_auc": auc,
                "test_accuracy": accuracy,
            });
            sonarmatch_core::io::write_json_atomic(report, &value)?;
        }
    }
    Ok(())
}
