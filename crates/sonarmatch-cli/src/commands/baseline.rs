//! `sonarmatch baseline train`: fit a random forest or SVM baseline on a pair file.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use sonarmatch::core::baselines::keypoints::fit::KeypointSpec;
use sonarmatch::core::baselines::keypoints::KeypointMethod;
use sonarmatch::core::baselines::learned::{
    self, features::FeatureParams, forest::ForestParams, svm::SvmParams, LearnedMethod,
    LearnedParams, LearnedSpec,
};
use sonarmatch::core::fit::{Fit, FitData, ParamGuard};
use sonarmatch::core::pairs::format;
use sonarmatch::eval::{self, EvalOptions};
use sonarmatch::{Family, FitSpec, Method};

use crate::reporter::Terminal;
use crate::values;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub action: Action,
}

#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Fit a learned baseline (or tune a keypoint matcher) and save it as a run directory.
    ///
    /// A learned baseline sees each pair as both patches box-averaged to SIDExSIDE and
    /// concatenated; its run directory holds config.json + model.postcard. A keypoint
    /// matcher's fit is the search for its detector threshold by AUC on --val (required);
    /// its run directory holds config.json. Either works wherever a trained network does:
    /// `sonarmatch evaluate --scorer RUN_DIR`, `sonarmatch score --model RUN_DIR`.
    ///
    /// Examples:
    ///   sonarmatch baseline train --method rf-class --train d/train.pairs --val d/val.pairs --out runs/rf
    ///   sonarmatch baseline train --method sift --train d/train.pairs --val d/val.pairs --out runs/sift
    Train(TrainArgs),
}

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Which baseline: rf-class (random forest, P(match) = share of trees voting match),
    /// rf-score (random forest regressing the 0/1 label), svm-class (RBF SVM, Platt-scaled
    /// P(match)), svr-score (RBF support vector regression of the 0/1 label), or a keypoint
    /// matcher whose detector threshold is tuned on --val.
    #[arg(long, value_parser = values::methods(&[Family::Learned, Family::Keypoint]))]
    pub method: Method,
    /// Training pairs (a .pairs file from `sonarmatch pairs`).
    #[arg(long, value_name = "FILE.pairs")]
    pub train: PathBuf,
    /// Validation pairs: fits svm-class's Platt scaling and gives the validation AUC
    /// printed and saved (without it svm-class holds out part of the training pairs); a
    /// keypoint matcher's threshold is tuned on them.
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

/// The command line as the library's unchecked fit.
pub fn spec(args: &TrainArgs) -> FitSpec {
    if let Some(method) = KeypointMethod::from_method(args.method) {
        return FitSpec::Keypoint(KeypointSpec { method });
    }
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
    FitSpec::Learned(LearnedSpec {
        method: LearnedMethod::from_method(args.method).unwrap_or(LearnedMethod::RfClass),
        params,
        seed: args.seed,
    })
}

fn train(args: TrainArgs) -> anyhow::Result<()> {
    let fit = spec(&args).check()?;
    let inputs: Vec<&std::path::Path> = std::iter::once(args.train.as_path())
        .chain(args.val.as_deref())
        .chain(args.test.as_deref())
        .collect();
    sonarmatch::core::io::refuse_output_over_input(&args.out, &inputs)?;
    if let Some(report) = &args.report {
        sonarmatch::core::io::refuse_output_over_input(report, &inputs)?;
    }
    sonarmatch::core::io::check_run_dir_kind(&args.out, args.method.family().scorer_kind())?;
    let train_set = format::read(&args.train)
        .with_context(|| format!("reading training pairs {}", args.train.display()))?;
    let val_set = match &args.val {
        Some(p) => Some(
            format::read(p).with_context(|| format!("reading validation pairs {}", p.display()))?,
        ),
        None => None,
    };
    let data = FitData {
        train: &train_set,
        val: val_set.as_ref(),
        train_path: Some(&args.train),
        val_path: args.val.as_deref(),
    };
    let report = fit
        .fit(&data, &args.out, &Terminal)
        .with_context(|| format!("fitting {} into {}", args.method, args.out.display()))?;
    let d = &report.details;
    match d.pointer("/train/fitted_rows").and_then(|v| v.as_u64()) {
        Some(rows) => println!(
            "{}: fitted on {rows} rows in {:.1} s (model size {}{}), saved to {}",
            args.method,
            report.seconds,
            d.pointer("/train/model_size")
                .and_then(|v| v.as_u64())
                .unwrap_or(0),
            if matches!(args.method, Method::SvmClass | Method::SvrScore) {
                " support vectors"
            } else {
                " trees"
            },
            args.out.display()
        ),
        None => println!(
            "{}: detector threshold {} tuned in {:.1} s, saved to {}",
            args.method,
            d.pointer("/params/detector_threshold")
                .unwrap_or(&serde_json::Value::Null),
            report.seconds,
            args.out.display()
        ),
    }
    if let Some(auc) = report.val_auc {
        println!(
            "validation AUC {auc:.4} on {} pairs",
            val_set.as_ref().map_or(0, |v| v.len())
        );
    }
    if let Some(test_path) = &args.test {
        let test_set = format::read(test_path)
            .with_context(|| format!("reading test pairs {}", test_path.display()))?;
        let scorer = sonarmatch::load(&args.out)?;
        let scoring = Instant::now();
        let e = eval::evaluate(
            scorer.as_ref(),
            &test_set,
            &EvalOptions::default(),
            &Terminal,
        )?;
        let predict_seconds = scoring.elapsed().as_secs_f64();
        println!(
            "test: AUC {:.4} accuracy {:.1}% on {} pairs, scored in {predict_seconds:.1} s",
            e.auc,
            100.0 * e.accuracy,
            test_set.len()
        );
        if let Some(report_path) = &args.report {
            let value = serde_json::json!({
                "method": args.method,
                "fit_seconds": report.seconds,
                "fitted_rows": d.pointer("/train/fitted_rows"),
                "model_size": d.pointer("/train/model_size"),
                "val_auc": report.val_auc,
                "test_pairs": test_set.len(),
                "predict_seconds": predict_seconds,
                "test_auc": e.auc,
                "test_accuracy": e.accuracy,
            });
            sonarmatch::core::io::write_json_atomic(report_path, &value)?;
        }
    }
    Ok(())
}
