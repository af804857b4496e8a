//! What a run directory holds, and the checks that make a bad one fail clearly.
//!
//! ```text
//! RUN_DIR/config.json          TrainingConfig: scorer_kind "network", format_version, model, ...
//! RUN_DIR/model.bpk            weights of the epoch with the best validation AUC (burnpack)
//! RUN_DIR/log.csv              one row an epoch
//! RUN_DIR/loss.png             train and validation loss per epoch
//! RUN_DIR/checkpoint/state.json           the last complete epoch: history, best so far
//! RUN_DIR/checkpoint/model-NNN.bpk        weights after epoch NNN
//! RUN_DIR/checkpoint/optimizer-NNN.bpk    Adam's moments after epoch NNN
//! ```
//!
//! Every file is written atomically (temporary file, then rename), and `state.json` is
//! written last: it is the commit point of a checkpoint, naming the two files it belongs to,
//! so a kill at any moment leaves the previous complete epoch to resume from.

use std::path::{Path, PathBuf};

use burn::store::burn_pack::Reader;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};
use sonarmatch_core::io::{read_bytes, write_bytes_atomic, write_json_atomic};

use crate::model::{Architecture, MatchNet};
use crate::{Error, Result};

/// The run-directory format this build writes; it reads this version and older.
pub const FORMAT_VERSION: u32 = 1;
/// The `scorer_kind` that marks a network run for `sonarmatch::load`.
pub const SCORER_KIND: &str = sonarmatch_core::Family::Network.scorer_kind();
/// The run's configuration.
pub const CONFIG_FILE: &str = "config.json";
/// The selected (best validation AUC) weights.
pub const WEIGHTS_FILE: &str = "model.bpk";
/// Per-epoch metrics.
pub const LOG_FILE: &str = "log.csv";
/// Loss curves.
pub const PLOT_FILE: &str = "loss.png";
/// Folder of the per-epoch checkpoint.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// The checkpoint's commit record.
pub const STATE_FILE: &str = "state.json";
/// Burnpack metadata key naming the architecture the weights belong to.
const ARCHITECTURE_KEY: &str = "sonarmatch_architecture";

/// Metrics of one finished epoch (a row of `log.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// 1-based epoch number.
    pub epoch: usize,
    pub train_loss: f64,
    pub train_accuracy: f64,
    pub val_loss: f64,
    pub val_accuracy: f64,
    pub val_auc: f64,
    /// Training items this epoch: every pair, and every pair swapped.
    pub train_items: usize,
    /// Training pairs (swapped ones included) a second.
    pub train_pairs_per_s: f64,
    /// Wall time of the epoch, validation included.
    pub seconds: f64,
}

/// The checkpoint's commit record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// The last complete epoch (1-based).
    pub epoch: usize,
    /// Weights file after that epoch, relative to the checkpoint folder.
    pub model_file: String,
    /// Optimizer file after that epoch, relative to the checkpoint folder.
    pub optimizer_file: String,
    /// The epoch whose weights are in `model.bpk`.
    pub best_epoch: usize,
    /// Its validation AUC.
    pub best_val_auc: f64,
    /// Every epoch so far.
    pub history: Vec<EpochRecord>,
}

/// The fields of `config.json` that say what wrote it, read before anything else so that a
/// foreign or newer directory fails with a clear message rather than a parse error.
#[derive(Debug, Deserialize)]
struct Header {
    scorer_kind: Option<String>,
    format_version: Option<u32>,
}

/// Reads `config.json` of `dir` as JSON after checking that it is a network run of a
/// format this build reads.
pub fn read_config_json(dir: &Path) -> Result<serde_json::Value> {
    let path = dir.join(CONFIG_FILE);
    if !dir.is_dir() {
        return Err(Error::run_dir(dir, "not a directory"));
    }
    let bytes = read_bytes(&path)?;
    let value: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| Error::run_dir(&path, format!("not valid JSON: {e}")))?;
    let header: Header = serde_json::from_value(value.clone())
        .map_err(|e| Error::run_dir(&path, format!("malformed header: {e}")))?;
    match header.scorer_kind.as_deref() {
        Some(SCORER_KIND) => {}
        Some(other) => {
            return Err(Error::run_dir(
                &path,
                format!("scorer_kind is {other:?}, not {SCORER_KIND:?}: not a network run"),
            ))
        }
        None => {
            return Err(Error::run_dir(
                &path,
                "no \"scorer_kind\" field: not a sonarmatch run directory",
            ))
        }
    }
    match header.format_version {
        Some(v) if v <= FORMAT_VERSION => Ok(value),
        Some(v) => Err(Error::run_dir(
            &path,
            format!(
                "format_version {v} is newer than this sonarmatch reads ({FORMAT_VERSION}); \
                 upgrade sonarmatch"
            ),
        )),
        None => Err(Error::run_dir(&path, "no \"format_version\" field")),
    }
}

/// Serialises `model`'s weights into burnpack bytes, tagged with its architecture.
pub fn weights_to_bytes(model: &MatchNet, path: &Path) -> Result<Vec<u8>> {
    let mut store = BurnpackStore::from_bytes(None)
        .metadata(ARCHITECTURE_KEY, model.architecture().name())
        .metadata("sonarmatch_version", env!("CARGO_PKG_VERSION"));
    model
        .save_into(&mut store)
        .map_err(|e| Error::weights(path, e))?;
    let bytes = store.get_bytes().map_err(|e| Error::weights(path, e))?;
    Ok(bytes.to_vec())
}

/// Writes `model`'s weights to `path` atomically.
pub fn save_weights(model: &MatchNet, path: &Path) -> Result<()> {
    let bytes = weights_to_bytes(model, path)?;
    write_bytes_atomic(path, &bytes)?;
    Ok(())
}

/// Loads weights from `path` into `model` (whose parameters keep their devices), checking
/// that the file is complete and belongs to the same architecture.
pub fn load_weights(model: MatchNet, path: &Path) -> Result<MatchNet> {
    let bytes = Bytes::from_bytes_vec(read_bytes(path)?);
    let reader = Reader::from_bytes(bytes.clone()).map_err(|e| {
        Error::weights(
            path,
            format!("not a complete burnpack weights file ({e}); was it truncated?"),
        )
    })?;
    let expected = model.architecture();
    match reader.metadata().get(ARCHITECTURE_KEY) {
        Some(found) if found == expected.name() => {}
        Some(found) => {
            return Err(Error::weights(
                path,
                format!("holds {found} weights, but the run's config.json says {expected}"),
            ))
        }
        None => {
            return Err(Error::weights(
                path,
                "no architecture tag: not a sonarmatch weights file",
            ))
        }
    }
    let mut model = model;
    let mut store = BurnpackStore::from_bytes(Some(bytes));
    let result = model
        .load_from(&mut store)
        .map_err(|e| Error::weights(path, format!("cannot load into {expected}: {e}")))?;
    if !result.errors.is_empty() || !result.missing.is_empty() {
        let missing: Vec<&str> = result.missing.iter().map(|(p, _)| p.as_str()).collect();
        return Err(Error::weights(
            path,
            format!(
                "does not fit {expected}: {} tensors missing {:?}, {} errors {:?}",
                missing.len(),
                missing,
                result.errors.len(),
                result.errors
            ),
        ));
    }
    Ok(model)
}

/// Path of a checkpoint file.
pub fn checkpoint_path(dir: &Path, file: &str) -> PathBuf {
    dir.join(CHECKPOINT_DIR).join(file)
}

/// Reads the checkpoint's commit record, `None` when there is no checkpoint yet.
pub fn read_state(dir: &Path) -> Result<Option<CheckpointState>> {
    let path = checkpoint_path(dir, STATE_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let bytes = read_bytes(&path)?;
    serde_json::from_slice(&bytes)
        .map(Some)
        .map_err(|e| Error::run_dir(&path, format!("malformed checkpoint state: {e}")))
}

/// Writes the checkpoint's commit record atomically.
pub fn write_state(dir: &Path, state: &CheckpointState) -> Result<()> {
    write_json_atomic(&checkpoint_path(dir, STATE_FILE), state)?;
    Ok(())
}

/// The architecture named by a run's `config.json`.
pub fn architecture_of(config: &serde_json::Value, dir: &Path) -> Result<Architecture> {
    let name = config
        .pointer("/model/architecture")
        .and_then(|v| v.as_str())
        .ok_or_else(|| Error::run_dir(dir.join(CONFIG_FILE), "no \"model.architecture\" field"))?;
    name.parse()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelConfig;
    use burn::module::Module;
    use burn::tensor::Device;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("sm-nets-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn weights_round_trip_and_refuse_other_architectures() {
        let dir = temp_dir("weights");
        let device = Device::flex();
        let net = ModelConfig::new(Architecture::TwoChanScore).init(&device);
        let path = dir.join("w.bpk");
        save_weights(&net, &path).unwrap();
        let fresh = ModelConfig::new(Architecture::TwoChanScore).init(&device);
        let loaded = load_weights(fresh, &path).unwrap();
        assert_eq!(loaded.num_params(), net.num_params());

        let other = ModelConfig::new(Architecture::TwoChanClass).init(&device);
        let err = load_weights(other, &path).unwrap_err().to_string();
        assert!(err.contains("two-chan-score weights"), "{err}");

        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.join("cut.bpk");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let fresh = ModelConfig::new(Architecture::TwoChanScore).init(&device);
        let err = load_weights(fresh, &cut).unwrap_err().to_string();
        assert!(err.contains("cut.bpk"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn config_header_is_checked() {
        let dir = temp_dir("header");
        let path = dir.join(CONFIG_FILE);
        std::fs::write(&path, r#"{"scorer_kind":"network","format_version":99}"#).unwrap();
        let err = read_config_json(&dir).unwrap_err().to_string();
        assert!(err.contains("format_version 99 is newer"), "{err}");
        std::fs::write(
            &path,
            r#"{"scorer_kind":"learned-baseline","format_version":1}"#,
        )
        .unwrap();
        let err = read_config_json(&dir).unwrap_err().to_string();
        assert!(err.contains("not a network run"), "{err}");
        std::fs::write(&path, "{ not json").unwrap();
        assert!(read_config_json(&dir).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(read_config_json(&dir).is_err());
    }
}
