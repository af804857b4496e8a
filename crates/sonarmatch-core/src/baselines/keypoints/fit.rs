//! Fitting a keypoint matcher: its detector threshold tuned by validation AUC, kept in a
//! run directory (`config.json` only) like every other fitted method.

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{
    tune_threshold_by_auc, KeypointBackend, KeypointMatcher, KeypointMethod, KeypointParams,
};
use crate::fit::{Fit, FitData, FitReport, ParamGuard};
use crate::method::Family;
use crate::progress::Reporter;
use crate::{io, Error, Result};

/// Version of a keypoint run directory's layout.
pub const FORMAT_VERSION: u32 = 1;
/// The run directory's only file.
pub const CONFIG_FILE: &str = "config.json";

/// What to tune: the method; its threshold is searched on the validation pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeypointSpec {
    pub method: KeypointMethod,
}

/// A validated [`KeypointSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeypointFit {
    method: KeypointMethod,
}

impl ParamGuard for KeypointSpec {
    type Checked = KeypointFit;
    type Error = Error;
    fn check(self) -> Result<KeypointFit> {
        // Tuning runs the native matchers; nothing else can be out of range.
        KeypointBackend::Native.check(self.method)?;
        Ok(KeypointFit {
            method: self.method,
        })
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct Config {
    scorer_kind: String,
    format_version: u32,
    method: KeypointMethod,
    sonarmatch_version: String,
    params: KeypointParams,
    tuned_on: String,
    tuning_grid: serde_json::Value,
}

impl Fit for KeypointFit {
    type Error = Error;
    fn fit(
        &self,
        data: &FitData<'_>,
        run_dir: &Path,
        reporter: &dyn Reporter,
    ) -> Result<FitReport> {
        let started = Instant::now();
        let val = data.val.ok_or_else(|| {
            Error::Config(format!(
                "{}: tuning the detector threshold needs validation pairs",
                self.method
            ))
        })?;
        reporter.info(&format!(
            "{}: tuning the detector threshold on {} validation pairs",
            self.method,
            val.len()
        ));
        let (params, grid) = tune_threshold_by_auc(self.method, val)?;
        let val_auc = grid.iter().find(|p| p.params == params).map(|p| p.auc);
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
        let tuned_on = format!("{} validation pairs of split D", val.len());
        let config = Config {
            scorer_kind: Family::Keypoint.scorer_kind().to_string(),
            format_version: FORMAT_VERSION,
            method: self.method,
            sonarmatch_version: env!("CARGO_PKG_VERSION").to_string(),
            params,
            tuned_on: tuned_on.clone(),
            tuning_grid: serde_json::Value::Array(grid.clone()),
        };
        io::write_json_atomic(&run_dir.join(CONFIG_FILE), &config)?;
        Ok(FitReport {
            method: self.method.method(),
            val_auc,
            seconds: started.elapsed().as_secs_f64(),
            details: serde_json::json!({
                "params": params,
                "tuned_on": tuned_on,
                "tuning_grid": grid,
            }),
        })
    }
}

/// Loads the tuned matcher saved in `dir` by [`KeypointFit`].
pub fn load(dir: &Path) -> Result<KeypointMatcher> {
    let path = dir.join(CONFIG_FILE);
    let bytes = io::read_bytes(&path)?;
    let config: Config = serde_json::from_slice(&bytes)
        .map_err(|e| Error::format(&path, format!("not a keypoint run's config: {e}")))?;
    if config.scorer_kind != Family::Keypoint.scorer_kind() {
        return Err(Error::format(
            &path,
            format!(
                "scorer_kind is {:?}, not a keypoint run",
                config.scorer_kind
            ),
        ));
    }
    if config.format_version > FORMAT_VERSION {
        return Err(Error::format(
            &path,
            format!(
                "format version {} is newer than this build reads ({FORMAT_VERSION})",
                config.format_version
            ),
        ));
    }
    KeypointMatcher::new(config.method, config.params)
        .map_err(|e| Error::format(&path, e.to_string()))
}
