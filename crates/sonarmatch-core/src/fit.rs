//! One way to fit every method: parameters are checked once into a validated type
//! ([`ParamGuard`], after linfa's), and the validated type fits on pair sets into a run
//! directory ([`Fit`]). Training a network, fitting a forest and tuning a keypoint
//! detector's threshold are all fitting; afterwards `sonarmatch::load(run_dir)` gives the
//! scorer back, whatever the family.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::method::Method;
use crate::pairs::PairSet;
use crate::progress::Reporter;

/// Unchecked parameters that become a validated type only through [`ParamGuard::check`],
/// so a fit never starts with a value out of range.
pub trait ParamGuard {
    /// The validated parameters.
    type Checked;
    type Error;
    /// Checks every range and combination, naming the value at fault.
    fn check(self) -> Result<Self::Checked, Self::Error>;
}

/// The data a method is fitted on. Paths, where known, are recorded in the run directory
/// for provenance (as given, never made absolute).
#[derive(Debug, Clone, Copy)]
pub struct FitData<'a> {
    pub train: &'a PairSet,
    /// Validation pairs: early stopping and epoch choice (networks), Platt scaling and the
    /// validation AUC (learned baselines), the threshold search (keypoint matchers).
    pub val: Option<&'a PairSet>,
    pub train_path: Option<&'a Path>,
    pub val_path: Option<&'a Path>,
}

/// What a fit reports: the run directory then holds the fitted scorer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    pub method: Method,
    /// AUC on the validation pairs, where the fit computed one.
    pub val_auc: Option<f64>,
    /// Wall time of the fit, seconds.
    pub seconds: f64,
    /// Family-specific facts (configuration, tuned thresholds, training history), as the
    /// run directory's `config.json` and a reproduction's step record keep them.
    pub details: serde_json::Value,
}

/// A validated method configuration that can be fitted.
pub trait Fit {
    type Error;
    /// Fits on `data` into `run_dir` (created; the method's own files in it are replaced,
    /// or continued where the family supports resuming).
    fn fit(
        &self,
        data: &FitData<'_>,
        run_dir: &Path,
        reporter: &dyn Reporter,
    ) -> Result<FitReport, Self::Error>;
}
