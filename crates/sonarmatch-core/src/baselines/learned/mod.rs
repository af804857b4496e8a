//! Random forests and support vector machines on downsampled pixels: the paper's learned
//! baselines RF-Class, RF-Score, SVM-Class and SVR-Score.
//!
//! Every method sees the same features ([`features`]): both patches box-averaged to 24x24
//! (an option) and concatenated. Class methods score P(match); the regressors are trained on
//! labels 0/1, so their output is comparable to the same 0.5 threshold.
//!
//! - [`train`] fits one method on a pair set; [`LearnedModel`] implements [`Scorer`].
//! - [`LearnedModel::save`] and [`load`] keep it in a run directory (`config.json` plus
//!   `model.postcard`), like the networks.

pub mod auc;
pub mod features;
pub mod forest;
mod persist;
pub mod platt;
pub mod smo;
pub mod svm;
pub mod tree;

use std::time::Instant;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::method::{Family, Method};
use crate::pairs::PairSet;
use crate::{Error, Patch, Result, Scorer};
use features::{FeatureParams, Table};
use forest::{ClassForest, ForestParams, ScoreForest};
use platt::Platt;
use svm::{KernelExpansion, SvmParams};

pub use persist::{load, CONFIG_FILE, FORMAT_VERSION, MODEL_FILE, SCORER_KIND};

/// Which learned baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LearnedMethod {
    /// Random forest classifier; score = fraction of trees voting "match".
    RfClass,
    /// Random forest regressor of the 0/1 label.
    RfScore,
    /// RBF support vector classifier; score = Platt-scaled P(match).
    SvmClass,
    /// RBF epsilon-support vector regressor of the 0/1 label.
    SvrScore,
}

impl LearnedMethod {
    /// All methods, in the paper's table order (forests first).
    pub const ALL: [LearnedMethod; 4] = [
        LearnedMethod::RfClass,
        LearnedMethod::RfScore,
        LearnedMethod::SvmClass,
        LearnedMethod::SvrScore,
    ];

    /// The registry's method.
    pub fn method(&self) -> Method {
        match self {
            LearnedMethod::RfClass => Method::RfClass,
            LearnedMethod::RfScore => Method::RfScore,
            LearnedMethod::SvmClass => Method::SvmClass,
            LearnedMethod::SvrScore => Method::SvrScore,
        }
    }

    /// The learned baseline behind a registry method, if it is one.
    pub fn from_method(method: Method) -> Option<LearnedMethod> {
        Self::ALL.into_iter().find(|l| l.method() == method)
    }

    /// The name on the command line and in reports (the registry's).
    pub fn name(&self) -> &'static str {
        self.method().name()
    }

    /// The method called `name`.
    pub fn from_name(name: &str) -> Result<LearnedMethod> {
        let method = Method::parse_in(name, Some(Family::Learned))?;
        LearnedMethod::from_method(method)
            .ok_or_else(|| Error::Config(format!("{name:?} is not a learned baseline")))
    }

    /// True for the kernel machines, which train on a subset.
    pub fn is_kernel_machine(&self) -> bool {
        matches!(self, LearnedMethod::SvmClass | LearnedMethod::SvrScore)
    }
}

impl std::fmt::Display for LearnedMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Default share of the training pairs held out to fit Platt scaling when no validation set
/// is given (svm-class only).
pub const DEFAULT_CALIBRATION_FRACTION: f64 = 0.1;
/// Most pairs used to fit Platt scaling: two parameters need few, and each costs a full
/// kernel expansion to score.
pub const DEFAULT_CALIBRATION_MAX: usize = 2000;

/// Everything that decides what a learned baseline learns, except the method and the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedParams {
    /// How pairs become feature vectors.
    pub features: FeatureParams,
    /// Also train on every pair swapped, (B, A) beside (A, B), as the protocol does for the
    /// networks: the concatenated features are not symmetric in A and B.
    pub swap: bool,
    /// Forest hyper-parameters (rf-class, rf-score).
    pub forest: ForestParams,
    /// Kernel machine hyper-parameters (svm-class, svr-score).
    pub svm: SvmParams,
    /// Share of training pairs held out for Platt scaling when no validation set is given.
    pub calibration_fraction: f64,
    /// Most pairs used to fit Platt scaling.
    pub calibration_max: usize,
}

impl Default for LearnedParams {
    fn default() -> Self {
        LearnedParams {
            features: FeatureParams::default(),
            swap: true,
            forest: ForestParams::default(),
            svm: SvmParams::default(),
            calibration_fraction: DEFAULT_CALIBRATION_FRACTION,
            calibration_max: DEFAULT_CALIBRATION_MAX,
        }
    }
}

impl LearnedParams {
    /// Checks every range.
    pub fn validate(&self) -> Result<()> {
        self.features.validate()?;
        self.forest.validate(self.features.dim())?;
        self.svm.validate()?;
        if !(self.calibration_fraction > 0.0 && self.calibration_fraction < 1.0) {
            return Err(Error::Config(format!(
                "calibration fraction {} must be strictly between 0 and 1",
                self.calibration_fraction
            )));
        }
        // Platt's two parameters need both classes, so at least two pairs.
        if self.calibration_max < 2 {
            return Err(Error::Config(format!(
                "calibration pairs {} must be at least 2",
                self.calibration_max
            )));
        }
        Ok(())
    }
}

/// What training did, saved in `config.json` for the record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainInfo {
    /// Pairs in the training file.
    pub train_pairs: usize,
    /// Feature rows the model was fitted on (after swap and, for SVMs, the subset).
    pub fitted_rows: usize,
    /// Pairs Platt scaling was fitted on (svm-class), and where they came from.
    pub calibration_pairs: usize,
    pub calibration_source: Option<String>,
    /// Support vectors (SVMs) or trees (forests).
    pub model_size: usize,
    /// Seconds to fit (features included), and validation AUC when a validation set was given.
    pub fit_seconds: f64,
    pub val_pairs: usize,
    pub val_auc: Option<f64>,
}

/// The fitted model of each method.
#[derive(Debug, Serialize, Deserialize)]
enum Body {
    RfClass(ClassForest),
    RfScore(ScoreForest),
    SvmClass {
        machine: KernelExpansion,
        platt: Platt,
    },
    SvrScore(KernelExpansion),
}

impl Body {
    fn method(&self) -> LearnedMethod {
        match self {
            Body::RfClass(_) => LearnedMethod::RfClass,
            Body::RfScore(_) => LearnedMethod::RfScore,
            Body::SvmClass { .. } => LearnedMethod::SvmClass,
            Body::SvrScore(_) => LearnedMethod::SvrScore,
        }
    }

    /// Features a pair the fitted model takes, `None` when the model does not record it.
    fn features(&self) -> Option<usize> {
        match self {
            Body::RfClass(f) => Some(f.features()),
            Body::RfScore(f) => Some(f.features()),
            Body::SvmClass { machine, .. } | Body::SvrScore(machine) => Some(machine.dim()),
        }
    }

    fn size(&self) -> usize {
        match self {
            Body::RfClass(f) => f.len(),
            Body::RfScore(f) => f.len(),
            Body::SvmClass { machine, .. } | Body::SvrScore(machine) => machine.support_vectors(),
        }
    }

    /// Checks a deserialised model's structure, so that scoring cannot index out of it.
    fn check(&self) -> std::result::Result<(), String> {
        match self {
            Body::RfClass(f) => f.check(),
            Body::RfScore(f) => f.check(),
            Body::SvmClass { machine, .. } | Body::SvrScore(machine) => machine.check(),
        }
    }

    /// Scores of row-major feature rows `x`, as wide as the model's rows.
    fn predict(&self, x: Vec<f32>) -> Result<Vec<f32>> {
        match self {
            Body::RfClass(f) => f.predict(&x),
            Body::RfScore(f) => f.predict(&x),
            Body::SvmClass { machine, platt } => Ok(machine
                .decisions(&x)?
                .into_iter()
                .map(|d| platt.probability(d) as f32)
                .collect()),
            Body::SvrScore(machine) => Ok(machine
                .decisions(&x)?
                .into_iter()
                .map(|d| d as f32)
                .collect()),
        }
    }
}

/// A trained learned baseline. Implements [`Scorer`] with threshold 0.5.
#[derive(Debug)]
pub struct LearnedModel {
    method: LearnedMethod,
    params: LearnedParams,
    seed: u64,
    info: TrainInfo,
    body: Body,
}

impl LearnedModel {
    /// Which method this is.
    pub fn method(&self) -> LearnedMethod {
        self.method
    }

    /// The parameters it was trained with.
    pub fn params(&self) -> &LearnedParams {
        &self.params
    }

    /// The seed it was trained with.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// What training did (sizes, time, validation AUC).
    pub fn info(&self) -> &TrainInfo {
        &self.info
    }

    /// Saves into `dir` (created if needed): `model.postcard`, then `config.json`.
    pub fn save(&self, dir: &std::path::Path) -> Result<()> {
        persist::save(self, dir)
    }

    /// Scores of all pairs of `set`, in order.
    pub fn score_set(&self, set: &PairSet) -> Result<Vec<f32>> {
        set.validate()?;
        let pairs: Vec<(&Patch, &Patch)> = (0..set.len()).map(|i| set.patches_of(i)).collect();
        self.score_batch(&pairs)
    }
}

impl Scorer for LearnedModel {
    fn name(&self) -> String {
        self.method.name().to_string()
    }

    fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
        crate::scorer::score_one_by_batch(self, a, b)
    }

    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        if pairs.is_empty() {
            return Ok(Vec::new());
        }
        let features = &self.params.features;
        self.body.predict(features.batch(pairs))
    }

    fn threshold(&self) -> f32 {
        0.5
    }

    /// A probability (rf-class, svm-class after Platt), a mean of 0/1 leaves (rf-score) or
    /// a regressed 0/1 label (svr-score): all decided at 0.5.
    fn unit_scale(&self) -> bool {
        true
    }
}

/// Pair indices `0..n` in a seeded random order.
fn shuffled(n: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(rng);
    order
}

/// Fits `method` on `train`. `val`, when given, calibrates svm-class (Platt scaling) and
/// gives the validation AUC saved with the model; without it, svm-class holds out
/// `calibration_fraction` of the training pairs instead. Every random choice comes from `seed`.
pub fn train(
    method: LearnedMethod,
    params: &LearnedParams,
    train: &PairSet,
    val: Option<&PairSet>,
    seed: u64,
) -> Result<LearnedModel> {
    params.validate()?;
    train.validate()?;
    if train.is_empty() {
        return Err(Error::Dataset(format!(
            "{method}: the training set has no pairs"
        )));
    }
    let started = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let features = &params.features;
    let mut calibration_pairs = 0;
    let mut calibration_source = None;
    let (body, fitted_rows) = match method {
        LearnedMethod::RfClass | LearnedMethod::RfScore => {
            let table = Table::from_pairs(train, features, params.swap)?;
            let body = if method == LearnedMethod::RfClass {
                Body::RfClass(ClassForest::fit(&table, &params.forest, seed)?)
            } else {
                Body::RfScore(ScoreForest::fit(&table, &params.forest, seed)?)
            };
            (body, table.rows())
        }
        LearnedMethod::SvmClass | LearnedMethod::SvrScore => {
            let mut order = shuffled(train.len(), &mut rng);
            // Calibration pairs come off the front of the shuffled order so that the SVM
            // never trains on them.
            let held_out: Vec<usize> = if method == LearnedMethod::SvmClass && val.is_none() {
                let n = ((train.len() as f64 * params.calibration_fraction).ceil() as usize)
                    .min(params.calibration_max);
                order.drain(..n.min(order.len())).collect()
            } else {
                Vec::new()
            };
            let copies = if params.swap { 2 } else { 1 };
            let fit_pairs = (params.svm.subset / copies).max(1).min(order.len());
            let table = Table::from_indices(train, &order[..fit_pairs], features, params.swap)?;
            let body = if method == LearnedMethod::SvmClass {
                let machine = svm::fit_svc(&table, &params.svm)?;
                let (cal, source) = match val {
                    Some(v) => {
                        let mut idx = shuffled(v.len(), &mut rng);
                        idx.truncate(params.calibration_max);
                        (
                            Table::from_indices(v, &idx, features, false)?,
                            "validation pairs",
                        )
                    }
                    None => (
                        Table::from_indices(train, &held_out, features, false)?,
                        "held-out training pairs",
                    ),
                };
                let decisions = machine.decisions(&cal.x)?;
                let platt = Platt::fit(&decisions, &cal.y)?;
                calibration_pairs = cal.rows();
                calibration_source = Some(source.to_string());
                Body::SvmClass { machine, platt }
            } else {
                Body::SvrScore(svm::fit_svr(&table, &params.svm)?)
            };
            (body, table.rows())
        }
    };
    let fit_seconds = started.elapsed().as_secs_f64();
    let mut model = LearnedModel {
        method,
        params: params.clone(),
        seed,
        info: TrainInfo {
            train_pairs: train.len(),
            fitted_rows,
            calibration_pairs,
            calibration_source,
            model_size: body.size(),
            fit_seconds,
            val_pairs: 0,
            val_auc: None,
        },
        body,
    };
    if let Some(v) = val {
        let scores = model.score_set(v)?;
        let labels: Vec<u32> = v.pairs.iter().map(|p| u32::from(p.label)).collect();
        model.info.val_pairs = v.len();
        model.info.val_auc = auc::auc(&scores, &labels);
    }
    Ok(model)
}

#[cfg(test)]
mod tests;

/// What to fit: a learned baseline, its parameters and its seed, unchecked.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedSpec {
    pub method: LearnedMethod,
    pub params: LearnedParams,
    pub seed: u64,
}

/// A [`LearnedSpec`] whose parameters passed [`LearnedParams::validate`].
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedFit {
    spec: LearnedSpec,
}

impl LearnedFit {
    pub fn spec(&self) -> &LearnedSpec {
        &self.spec
    }
}

impl crate::fit::ParamGuard for LearnedSpec {
    type Checked = LearnedFit;
    type Error = Error;
    fn check(self) -> Result<LearnedFit> {
        self.params.validate()?;
        Ok(LearnedFit { spec: self })
    }
}

impl crate::fit::Fit for LearnedFit {
    type Error = Error;
    fn fit(
        &self,
        data: &crate::fit::FitData<'_>,
        run_dir: &std::path::Path,
        reporter: &dyn crate::progress::Reporter,
    ) -> Result<crate::fit::FitReport> {
        let LearnedSpec {
            method,
            params,
            seed,
        } = &self.spec;
        reporter.info(&format!(
            "{method}: training on {} pairs ({} features a pair{})",
            data.train.len(),
            params.features.dim(),
            if params.swap {
                ", with swapped copies"
            } else {
                ""
            }
        ));
        let started = Instant::now();
        let model = train(*method, params, data.train, data.val, *seed)?;
        model.save(run_dir)?;
        Ok(crate::fit::FitReport {
            method: method.method(),
            val_auc: model.info().val_auc,
            seconds: started.elapsed().as_secs_f64(),
            details: serde_json::json!({ "params": params, "train": model.info() }),
        })
    }
}
