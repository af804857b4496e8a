//! A network behind the workspace's one fit interface
//! ([`sonarmatch_core::fit::Fit`]): a [`NetworkSpec`] is checked into a [`NetworkFit`],
//! which trains into a run directory through [`crate::train`].

use std::path::Path;
use std::time::Instant;

use sonarmatch_core::fit::{Fit, FitData, FitReport, ParamGuard};
use sonarmatch_core::progress::Reporter;

use crate::run_dir;
use crate::training::{DataConfig, TrainOptions, TrainingConfig};
use crate::{Error, Result};

/// What to train, unchecked. `config.data` is filled in from the data at fit time (paths as
/// given, pair counts), keeping the spec's `swap_pairs` and `input_scaling`.
#[derive(Debug, Clone)]
pub struct NetworkSpec {
    pub config: TrainingConfig,
    pub options: TrainOptions,
}

impl NetworkSpec {
    /// The paper's training of `model` (Adam with PyTorch's epsilon, 5 epochs, batch 128).
    pub fn paper(model: crate::ModelConfig) -> NetworkSpec {
        NetworkSpec {
            config: TrainingConfig::paper(
                model,
                DataConfig::new(String::new(), String::new(), 0, 0),
            ),
            options: TrainOptions::default(),
        }
    }
}

/// A [`NetworkSpec`] whose settings are in range.
#[derive(Debug, Clone)]
pub struct NetworkFit {
    spec: NetworkSpec,
}

impl NetworkFit {
    pub fn config(&self) -> &TrainingConfig {
        &self.spec.config
    }
}

impl ParamGuard for NetworkSpec {
    type Checked = NetworkFit;
    type Error = Error;
    fn check(self) -> Result<NetworkFit> {
        self.config.validate()?;
        // The device must exist in this build before hours of data loading.
        self.config.device.device()?;
        Ok(NetworkFit { spec: self })
    }
}

impl Fit for NetworkFit {
    type Error = Error;
    fn fit(
        &self,
        data: &FitData<'_>,
        run_dir: &Path,
        reporter: &dyn Reporter,
    ) -> Result<FitReport> {
        let started = Instant::now();
        let val = data
            .val
            .ok_or_else(|| Error::Config("a network needs validation pairs (--val)".into()))?;
        let mut config = self.spec.config.clone();
        let shown = |p: Option<&Path>| p.map(|p| p.display().to_string()).unwrap_or_default();
        config.data = DataConfig {
            train: shown(data.train_path),
            val: shown(data.val_path),
            train_pairs: data.train.len(),
            val_pairs: val.len(),
            ..config.data
        };
        let arch = config.model.architecture;
        reporter.info(&format!(
            "{arch}: training on {} pairs ({}), validating on {}, {} epochs on {}{}",
            data.train.len(),
            if config.data.swap_pairs {
                format!("{} with swaps", 2 * data.train.len())
            } else {
                "without swaps".to_string()
            },
            val.len(),
            config.epochs,
            config.device.name(),
            if self.spec.options.resume {
                ", resuming"
            } else {
                ""
            }
        ));
        let summary = crate::train(
            &config,
            data.train,
            val,
            run_dir,
            &self.spec.options,
            reporter,
        )?;
        if summary.history.is_empty() {
            return Err(Error::Config(format!("{arch}: training recorded no epoch")));
        }
        let saved = run_dir::read_config_json(run_dir)?;
        Ok(FitReport {
            method: arch.method(),
            val_auc: Some(summary.best_val_auc),
            seconds: started.elapsed().as_secs_f64(),
            details: serde_json::json!({ "config": saved, "summary": summary }),
        })
    }
}
