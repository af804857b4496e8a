//! The steps of a reproduction and how each runs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use sonarmatch_core::baselines::keypoints::{self, KeypointMatcher, KeypointMethod};
use sonarmatch_core::baselines::learned::{self, LearnedMethod, LearnedParams};
use sonarmatch_core::data::Dataset;
use sonarmatch_core::eval::{self, EvalOptions, Evaluation, RocCurve};
use sonarmatch_core::io;
use sonarmatch_core::pairs::make::{make_from_frames, PairParams};
use sonarmatch_core::pairs::split::SplitKind;
use sonarmatch_core::pairs::{format, PairSet};
use sonarmatch_core::Scorer;
use sonarmatch_nets::training::DataConfig;
use sonarmatch_nets::{
    Architecture, DeviceKind, Matcher, ModelConfig, TrainOptions, TrainingConfig,
};

use super::{STEPS_DIR, WORK_DIR};

/// Most ROC points kept per curve in a step's result: enough for any figure, and it keeps
/// the committed results small (a curve has one point per distinct score).
const MAX_ROC_POINTS: usize = 600;
/// Validation pairs used to tune keypoint thresholds: the tuning scores each pair once
/// per grid threshold (up to 25 of them), and 600 pairs pin the AUC to about 0.02, well
/// below the differences between thresholds that matter.
const KEYPOINT_TUNING_PAIRS: usize = 600;

/// One step of a reproduction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Pairs of split D (train, val, test) and S (test).
    Pairs,
    Network(Architecture),
    Learned(LearnedMethod),
    Keypoint(KeypointMethod),
}

impl Step {
    /// Every step, in the order a full run takes them (cheap before long).
    pub fn all() -> Vec<Step> {
        let mut steps = vec![Step::Pairs];
        steps.extend(
            [
                KeypointMethod::Sift,
                KeypointMethod::Surf,
                KeypointMethod::Orb,
                KeypointMethod::Akaze,
            ]
            .map(Step::Keypoint),
        );
        steps.extend(
            [
                LearnedMethod::RfClass,
                LearnedMethod::RfScore,
                LearnedMethod::SvmClass,
                LearnedMethod::SvrScore,
            ]
            .map(Step::Learned),
        );
        steps.extend(Architecture::ALL.map(Step::Network));
        steps
    }

    pub fn name(&self) -> String {
        match self {
            Step::Pairs => "pairs".into(),
            Step::Network(a) => a.name().into(),
            Step::Learned(m) => m.name().into(),
            Step::Keypoint(k) => k.name().into(),
        }
    }

    pub fn parse(name: &str) -> anyhow::Result<Step> {
        Step::all()
            .into_iter()
            .find(|s| s.name() == name)
            .with_context(|| {
                let names: Vec<String> = Step::all().iter().map(Step::name).collect();
                format!("unknown step {name:?}; steps are {}", names.join(", "))
            })
    }
}

/// How much work each step may do: the full protocol, or a small budget (`--quick`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Budget {
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub patience: Option<usize>,
    /// Training pairs used (a stratified seeded sample), all when `None`.
    pub max_train_pairs: Option<usize>,
    /// Validation pairs used for early stopping and tuning, all when `None`.
    pub max_val_pairs: Option<usize>,
    /// Test pairs evaluated, all when `None`.
    pub max_test_pairs: Option<usize>,
    pub device: DeviceKind,
}

impl Budget {
    /// PROTOCOL.md: 5 epochs, batch 128, Adam 1e-3, every pair.
    pub fn full() -> Budget {
        Budget {
            epochs: 5,
            batch_size: 128,
            learning_rate: 1e-3,
            patience: None,
            max_train_pairs: None,
            max_val_pairs: None,
            max_test_pairs: None,
            device: DeviceKind::Cpu,
        }
    }

    /// A budget that runs every step on 2 cores in minutes, for the demo and smoke tests.
    /// Batches of 32 give the networks four times the updates of 128 on so few pairs.
    pub fn quick() -> Budget {
        Budget {
            epochs: 2,
            batch_size: 32,
            max_train_pairs: Some(2500),
            max_val_pairs: Some(400),
            max_test_pairs: Some(1000),
            ..Budget::full()
        }
    }
}

/// What a reproduction runs on, and how.
#[derive(Debug, Clone)]
pub struct Plan {
    pub data: PathBuf,
    pub out: PathBuf,
    pub seed: u64,
    pub budget: Budget,
    /// Pair parameters of split D (split S takes the same, with `split` set to S).
    pub pairs: PairParams,
}

/// What a finished step leaves in `steps/<name>.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StepRecord {
    pub step: String,
    /// Wall time of the step, seconds.
    pub seconds: f64,
    /// The budget the step ran under (steps may run under different budgets).
    pub budget: Budget,
    /// Evaluation on test split D (with a thinned ROC curve).
    pub d: Option<Evaluation>,
    /// Evaluation on test split S (networks only, as in the paper).
    pub s: Option<Evaluation>,
    /// Step-specific facts: configuration, tuned thresholds, keypoints per patch, counts.
    pub details: serde_json::Value,
}

impl Plan {
    fn work(&self) -> PathBuf {
        self.out.join(WORK_DIR)
    }
    fn pairs_dir(&self, split: &str) -> PathBuf {
        self.work().join("pairs").join(split)
    }
    fn run_dir(&self, name: &str) -> PathBuf {
        self.work().join("runs").join(name)
    }
    pub fn record_path(&self, step: &Step) -> PathBuf {
        self.out
            .join(STEPS_DIR)
            .join(format!("{}.json", step.name()))
    }
    fn options(&self) -> EvalOptions {
        EvalOptions {
            seed: self.seed,
            ..EvalOptions::default()
        }
    }

    fn read_pairs(&self, split: &str, side: &str, max: Option<usize>) -> anyhow::Result<PairSet> {
        let path = self.pairs_dir(split).join(format!("{side}.pairs"));
        let set = format::read(&path)?;
        Ok(match max {
            Some(m) => set.sample(m, self.seed)?,
            None => set,
        })
    }
}

/// Reads a finished step's record, if there is one.
pub fn read_record(path: &Path) -> anyhow::Result<Option<StepRecord>> {
    if !path.is_file() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let record = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not a step record (delete it to redo the step)",
            path.display()
        )
    })?;
    Ok(Some(record))
}

/// Thins a curve to at most `max` points, keeping both ends, so records stay small.
fn thin(roc: &RocCurve, max: usize) -> RocCurve {
    let n = roc.fpr.len();
    if n <= max || max < 2 {
        return roc.clone();
    }
    let pick: Vec<usize> = (0..max).map(|i| i * (n - 1) / (max - 1)).collect();
    RocCurve {
        fpr: pick.iter().map(|&i| roc.fpr[i]).collect(),
        tpr: pick.iter().map(|&i| roc.tpr[i]).collect(),
        thresholds: pick.iter().map(|&i| roc.thresholds[i]).collect(),
    }
}

fn evaluate(scorer: &dyn Scorer, set: &PairSet, plan: &Plan) -> anyhow::Result<Evaluation> {
    let mut e = eval::evaluate(scorer, set, &plan.options())?;
    e.roc = thin(&e.roc, MAX_ROC_POINTS);
    Ok(e)
}

/// Runs `step` unless its record exists; returns its record.
pub fn run_step(plan: &Plan, step: &Step) -> anyhow::Result<StepRecord> {
    let path = plan.record_path(step);
    if let Some(record) = read_record(&path)? {
        eprintln!(
            "{}: done already ({:.0} s), kept",
            step.name(),
            record.seconds
        );
        return Ok(record);
    }
    if *step != Step::Pairs {
        // Every other step needs the pair files.
        run_step(plan, &Step::Pairs)?;
    }
    let started = Instant::now();
    let (d, s, details) = match step {
        Step::Pairs => (None, None, make_pairs(plan)?),
        Step::Keypoint(method) => keypoint_step(plan, *method)?,
        Step::Learned(method) => learned_step(plan, *method)?,
        Step::Network(arch) => network_step(plan, *arch)?,
    };
    let record = StepRecord {
        step: step.name(),
        seconds: started.elapsed().as_secs_f64(),
        budget: plan.budget.clone(),
        d,
        s,
        details,
    };
    io::write_json_atomic(&path, &record)?;
    Ok(record)
}

type StepOutput = (Option<Evaluation>, Option<Evaluation>, serde_json::Value);

fn make_pairs(plan: &Plan) -> anyhow::Result<serde_json::Value> {
    let (dataset, report) = Dataset::load(&plan.data)?;
    crate::commands::print_warnings(&report.warnings);
    let mut counts = serde_json::Map::new();
    for split in [SplitKind::D, SplitKind::S] {
        let params = PairParams {
            split,
            seed: plan.seed,
            ..plan.pairs.clone()
        }
        .check()?;
        let (sets, warnings) = make_from_frames(&dataset, &params)?;
        crate::commands::print_warnings(&warnings);
        let key = if split == SplitKind::D { "d" } else { "s" };
        for (side, set) in &sets {
            format::write(set, &plan.pairs_dir(key).join(format!("{side}.pairs")))?;
            counts.insert(format!("{key}/{side}"), set.len().into());
        }
    }
    Ok(serde_json::json!({
        "frames": dataset.frames.len(),
        "pairs": counts,
        "params": plan.pairs,
    }))
}

fn keypoint_step(plan: &Plan, method: KeypointMethod) -> anyhow::Result<StepOutput> {
    let val = plan.read_pairs(
        "d",
        "val",
        Some(
            plan.budget
                .max_val_pairs
                .unwrap_or(KEYPOINT_TUNING_PAIRS)
                .min(KEYPOINT_TUNING_PAIRS),
        ),
    )?;
    eprintln!(
        "{method}: tuning the detector threshold on {} validation pairs",
        val.len()
    );
    let (params, grid) = keypoints::tune_threshold_by_auc(method, &val)?;
    let grid: Vec<serde_json::Value> = grid
        .iter()
        .map(|p| {
            serde_json::json!({
                "detector_threshold": p.params.detector_threshold,
                "val_auc": p.auc,
                "keypoints_per_patch": p.keypoints_per_patch,
            })
        })
        .collect();
    let matcher = KeypointMatcher::new(method, params)?;
    let test = plan.read_pairs("d", "test", plan.budget.max_test_pairs)?;
    let patches: Vec<&sonarmatch_core::Patch> = test.patches.iter().collect();
    let per_patch = keypoints::keypoints_per_patch(&matcher, &patches)?;
    let d = evaluate(&matcher, &test, plan)?;
    Ok((
        Some(d),
        None,
        serde_json::json!({
            "params": params,
            "tuned_on": format!("{} validation pairs of split D", val.len()),
            "tuning_grid": grid,
            "keypoints_per_test_patch": per_patch,
        }),
    ))
}

fn learned_step(plan: &Plan, method: LearnedMethod) -> anyhow::Result<StepOutput> {
    let train = plan.read_pairs("d", "train", plan.budget.max_train_pairs)?;
    let val = plan.read_pairs("d", "val", plan.budget.max_val_pairs)?;
    let params = LearnedParams::default();
    eprintln!("{method}: training on {} pairs", train.len());
    let model = learned::train(method, &params, &train, Some(&val), plan.seed)?;
    let dir = plan.run_dir(method.name());
    model.save(&dir)?;
    let test = plan.read_pairs("d", "test", plan.budget.max_test_pairs)?;
    let d = evaluate(&model, &test, plan)?;
    Ok((
        Some(d),
        None,
        serde_json::json!({ "params": params, "train": model.info() }),
    ))
}

fn network_step(plan: &Plan, arch: Architecture) -> anyhow::Result<StepOutput> {
    let train = plan.read_pairs("d", "train", plan.budget.max_train_pairs)?;
    let val = plan.read_pairs("d", "val", plan.budget.max_val_pairs)?;
    let dir = plan.run_dir(arch.name());
    let b = &plan.budget;
    let data = DataConfig::new(
        plan.pairs_dir("d")
            .join("train.pairs")
            .display()
            .to_string(),
        plan.pairs_dir("d").join("val.pairs").display().to_string(),
        train.len(),
        val.len(),
    );
    let mut config = TrainingConfig::paper(ModelConfig::new(arch), data)
        .with_epochs(b.epochs)
        .with_batch_size(b.batch_size)
        .with_learning_rate(b.learning_rate)
        .with_seed(plan.seed)
        .with_device(b.device);
    config.patience = b.patience;
    // A run killed mid-training left a checkpoint: continue it.
    let resume = dir.join("config.json").is_file();
    eprintln!(
        "{arch}: training on {} pairs (x2 swapped), {} epochs{}",
        train.len(),
        b.epochs,
        if resume { ", resuming" } else { "" }
    );
    let summary = sonarmatch_nets::train(
        &config,
        &train,
        &val,
        &dir,
        &TrainOptions {
            resume,
            stop_after: None,
        },
    )?;
    let matcher = Matcher::load_on(&dir, b.device)?;
    let d_test = plan.read_pairs("d", "test", b.max_test_pairs)?;
    let d = evaluate(&matcher, &d_test, plan)?;
    let s_test = plan.read_pairs("s", "test", b.max_test_pairs)?;
    let s = evaluate(&matcher, &s_test, plan)?;
    if summary.history.is_empty() {
        bail!("{arch}: training recorded no epoch");
    }
    Ok((
        Some(d),
        Some(s),
        serde_json::json!({
            "config": serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(dir.join("config.json"))?)?,
            "summary": summary,
        }),
    ))
}
