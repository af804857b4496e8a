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
//! RUN_DIR/checkpoint/best-NNN.bpk         weights of the best epoch NNN so far
//! RUN_DIR/checkpoint/average-NNN.bpk      the moving average of the weights after epoch NNN
//!                                         (`--weight-average` runs only; `average_updates`
//!                                         in state.json counts its steps)
//! ```
//!
//! Every file is written atomically (temporary file, then rename), and `state.json` is
//! written last: it is the commit point of a checkpoint, naming the files it belongs
//! to, so a kill at any moment leaves the previous complete epoch to resume from. `model.bpk`
//! is copied from the committed state's best file only after the commit (and again on
//! resume), so it never runs ahead of the state that says which epoch it holds.
//!
//! The file names in `state.json` are checked on reading: a plain name of the expected
//! pattern (`model-NNN.bpk`, ...), never a path, so that an edited state cannot make a resume
//! read or delete a file outside the checkpoint folder.

use std::path::{Path, PathBuf};

use burn::store::burn_pack::Reader;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};
use sonarmatch_core::io::{
    read_bytes, read_bytes_limited, write_bytes_atomic, write_json_atomic, MAX_JSON_BYTES,
};

use crate::model::{Architecture, MatchNet, PairFeatures};
use crate::{Error, Result};

/// The newest run-directory format this build reads (it reads older ones too). A run is
/// written in the oldest format that holds all it is, so that builds from before a setting
/// existed, which would read it as not set, refuse the runs that have it: version 3 for
/// a siamese classifier with pair features other than the concatenation (an older build
/// would load its weights into the paper's head, fc1 has the same shape, and score it as
/// another network), 2 for a run with a weight average (an older build would resume it
/// without its average), 1 ([`PLAIN_FORMAT_VERSION`]) for every other run.
pub const FORMAT_VERSION: u32 = 3;
/// The format of runs with a weight average and the concatenated pair features.
pub const WEIGHT_AVERAGE_FORMAT_VERSION: u32 = 2;
/// The format of runs without a weight average, with the concatenated pair features.
pub const PLAIN_FORMAT_VERSION: u32 = 1;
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
/// The descriptor network's decision distance, chosen on the validation pairs once
/// training ends ([`Decision`]).
pub const DECISION_FILE: &str = "decision.json";
/// Descriptors are unit vectors: their distances lie in [0, 2].
const MAX_DISTANCE: f32 = 2.0;

/// Where a trained descriptor network calls a pair a match: distances below
/// `decision_distance`. The contrastive loss aims matches at 0 and non-matches past the
/// margin, but after little training the two can both sit below half the margin (the
/// demo's seed 2 called every pair a match there); the distance with the best accuracy on
/// the validation pairs follows where they actually are. AUC does not depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Distances below it are matches: the match probability is one half there.
    pub decision_distance: f32,
    /// Validation pairs it was chosen on.
    pub validation_pairs: usize,
    /// Their accuracy at it.
    pub validation_accuracy: f64,
}

/// Writes `decision.json` of `dir`.
pub fn write_decision(dir: &Path, decision: &Decision) -> Result<()> {
    let path = dir.join(DECISION_FILE);
    check_decision(decision.decision_distance, &path)?;
    write_json_atomic(&path, decision)?;
    Ok(())
}

/// Removes `decision.json` of `dir`, if there is one.
pub fn remove_decision(dir: &Path) -> Result<()> {
    let path = dir.join(DECISION_FILE);
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(&path, e)),
        _ => Ok(()),
    }
}

/// Reads `decision.json` of `dir`: `None` when there is none (a run of before this file, or
/// one stopped before its end).
///
/// # Errors
/// Naming the file, when it cannot be read, is not a decision, or its distance is not in
/// (0, 2].
pub fn read_decision(dir: &Path) -> Result<Option<Decision>> {
    let path = dir.join(DECISION_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let bytes = read_bytes_limited(&path, MAX_JSON_BYTES)?;
    let decision: Decision = serde_json::from_slice(&bytes)
        .map_err(|e| Error::run_dir(&path, format!("not a decision file: {e}")))?;
    check_decision(decision.decision_distance, &path)?;
    Ok(Some(decision))
}

/// The reader's and the writer's one check: a distance of unit vectors, above 0.
fn check_decision(d: f32, path: &Path) -> Result<()> {
    if d.is_finite() && d > 0.0 && d <= MAX_DISTANCE {
        Ok(())
    } else {
        Err(Error::run_dir(
            path,
            format!("decision_distance {d} is not in (0, {MAX_DISTANCE}]"),
        ))
    }
}
/// Burnpack metadata key naming the architecture the weights belong to.
const ARCHITECTURE_KEY: &str = "sonarmatch_architecture";
/// Burnpack metadata key naming a siamese classifier's pair features, written only where
/// they are not the concatenation (weights files written before the setting have none and
/// are the concatenation's). fc1 has the same shape either way, so without the tag weights
/// would load under a config.json edited to the other features and score as another
/// network.
const PAIR_FEATURES_KEY: &str = "sonarmatch_pair_features";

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
    /// Training items this epoch: every pair, and every pair swapped unless the run
    /// trained without swaps (`data.swap_pairs`).
    pub train_items: usize,
    /// Training items (swapped pairs included) a second.
    pub train_pairs_per_s: f64,
    /// Wall time of the epoch, validation included.
    pub seconds: f64,
    /// AUC on the watched pairs (`train --watch`), a diagnostic never used to choose or
    /// stop; absent when nothing was watched.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub watch_auc: Option<f64>,
    /// The learning rate of the epoch's last step (`TrainingConfig::lr_schedule`); absent in
    /// records written before it was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_learning_rate: Option<f64>,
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
    /// Weights of `best_epoch`, relative to the checkpoint folder (`best-NNN.bpk`); empty in
    /// states written before it existed, whose `model.bpk` was written before the state.
    #[serde(default)]
    pub best_file: String,
    /// Its validation AUC.
    pub best_val_auc: f64,
    /// Every epoch so far.
    pub history: Vec<EpochRecord>,
    /// The moving average of the weights after that epoch (`average-NNN.bpk`), for runs
    /// trained with one; empty otherwise and in states written before it existed.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub average_file: String,
    /// Steps folded into that average (its decay warms up over the first ones).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub average_updates: u64,
    /// Fresh starts after a collapsed first epoch: the run's shuffles and dropout go on from
    /// [`restart_seed`](crate::training::restart_seed) of this many; 0 in states written before
    /// restarts existed.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub restarts: u32,
}

/// Prefixes of the checkpoint files (`PREFIX-NNN.bpk`), in the order of
/// [`CheckpointState::files`].
pub const CHECKPOINT_PREFIXES: [&str; 4] = ["model", "optimizer", "best", "average"];

impl CheckpointState {
    /// The checkpoint files this state names, one a prefix of [`CHECKPOINT_PREFIXES`]; empty
    /// where it has none (no best epoch yet, no weight average).
    pub fn files(&self) -> [&str; 4] {
        [
            &self.model_file,
            &self.optimizer_file,
            &self.best_file,
            &self.average_file,
        ]
    }
}

fn is_zero<T: Default + PartialEq>(n: &T) -> bool {
    *n == T::default()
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
    let bytes = read_bytes_limited(&path, MAX_JSON_BYTES)?;
    parse_config_json(&bytes, &path)
}

/// Parses `config.json`'s bytes and checks its header; `path` names the file in errors.
pub fn parse_config_json(bytes: &[u8], path: &Path) -> Result<serde_json::Value> {
    let path = path.to_path_buf();
    let value: serde_json::Value = serde_json::from_slice(bytes)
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
    if model.pair_features() != PairFeatures::Concat {
        store = store.metadata(PAIR_FEATURES_KEY, model.pair_features().name());
    }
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
    load_weights_from(model, read_bytes(path)?, path)
}

/// [`load_weights`] from the bytes of a weights file already read (`path` names it in
/// errors), so that a caller that also fingerprints the file reads it once.
pub fn load_weights_from(model: MatchNet, bytes: Vec<u8>, path: &Path) -> Result<MatchNet> {
    let bytes = Bytes::from_bytes_vec(bytes);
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
    let features = model.pair_features();
    let saved = reader
        .metadata()
        .get(PAIR_FEATURES_KEY)
        .map_or(PairFeatures::Concat.name(), String::as_str);
    if saved != features.name() {
        return Err(Error::weights(
            path,
            format!(
                "holds weights trained with pair features {saved}, but the run's config.json says {}",
                features.name()
            ),
        ));
    }
    let mut model = model;
    let mut store = BurnpackStore::from_bytes(Some(bytes));
    let result = model
        .load_from(&mut store)
        .map_err(|e| Error::weights(path, format!("cannot load into {expected}: {e}")))?;
    // Tensors the network has no place for are refused too: a batch-normalised run whose
    // config.json was edited to say it is not would otherwise load without its
    // normalisation and score as another network.
    if !result.errors.is_empty() || !result.missing.is_empty() || !result.unused.is_empty() {
        let missing: Vec<&str> = result.missing.iter().map(|(p, _)| p.as_str()).collect();
        return Err(Error::weights(
            path,
            format!(
                "does not fit {expected} as its config.json describes it: {} tensors \
                 missing {:?}, {} unused {:?}, {} errors {:?}",
                missing.len(),
                missing,
                result.unused.len(),
                result.unused,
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

/// The name of a checkpoint file of `epoch`: `PREFIX-NNN.bpk`.
pub fn checkpoint_file(prefix: &str, epoch: usize) -> String {
    format!("{prefix}-{epoch:03}.bpk")
}

/// The epoch of a checkpoint file name `PREFIX-NNN.bpk` (three or more digits), `None` for
/// anything else: a path, `..`, another prefix or extension.
pub fn checkpoint_file_epoch(name: &str, prefix: &str) -> Option<usize> {
    let digits = name
        .strip_prefix(prefix)?
        .strip_prefix('-')?
        .strip_suffix(".bpk")?;
    if digits.len() < 3 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// Most epochs a state may record: far beyond any real run, and a bound on what a corrupt
/// state can make a resume allocate.
const MAX_EPOCHS: usize = 1_000_000;

/// Checks a state read from disk: every file name it gives is the expected plain name of
/// its own epoch, and the epochs agree with each other and with the history.
fn check_state(state: &CheckpointState, path: &Path) -> Result<()> {
    let bad = |message: String| Err(Error::run_dir(path, message));
    if state.epoch == 0 || state.epoch > MAX_EPOCHS {
        return bad(format!("epoch {} is not 1 to {MAX_EPOCHS}", state.epoch));
    }
    let files = [
        ("model_file", "model", &state.model_file, state.epoch),
        (
            "optimizer_file",
            "optimizer",
            &state.optimizer_file,
            state.epoch,
        ),
    ];
    for (field, prefix, name, epoch) in files {
        if checkpoint_file_epoch(name, prefix) != Some(epoch) {
            return bad(format!(
                "{field} {name:?} is not {:?}: a checkpoint names its own files in the \
                 checkpoint folder, never a path",
                checkpoint_file(prefix, epoch)
            ));
        }
    }
    if state.average_file.is_empty() != (state.average_updates == 0) {
        return bad(format!(
            "average_file {:?} and average_updates {} disagree: an average has at least one \
             step, and none has a file",
            state.average_file, state.average_updates
        ));
    }
    if !state.average_file.is_empty()
        && checkpoint_file_epoch(&state.average_file, "average") != Some(state.epoch)
    {
        return bad(format!(
            "average_file {:?} is not {:?}: a checkpoint names its own files in the \
             checkpoint folder, never a path",
            state.average_file,
            checkpoint_file("average", state.epoch)
        ));
    }
    // best_epoch 0: no epoch has had a validation AUC above -infinity yet (a NaN AUC).
    if state.best_epoch > state.epoch {
        return bad(format!(
            "best_epoch {} is beyond the checkpoint's epoch {}",
            state.best_epoch, state.epoch
        ));
    }
    if !state.best_file.is_empty()
        && checkpoint_file_epoch(&state.best_file, "best") != Some(state.best_epoch)
    {
        return bad(format!(
            "best_file {:?} is not {:?}: a checkpoint names its own files in the checkpoint \
             folder, never a path",
            state.best_file,
            checkpoint_file("best", state.best_epoch)
        ));
    }
    if state.history.len() != state.epoch {
        return bad(format!(
            "history holds {} epochs but epoch is {}",
            state.history.len(),
            state.epoch
        ));
    }
    if let Some((i, r)) = state
        .history
        .iter()
        .enumerate()
        .find(|(i, r)| r.epoch != i + 1)
    {
        return bad(format!(
            "history row {} says epoch {}, expected {}",
            i + 1,
            r.epoch,
            i + 1
        ));
    }
    Ok(())
}

/// Reads the checkpoint's commit record, `None` when there is no checkpoint yet. A state
/// whose file names are not the plain names of its epoch, or whose epochs disagree, is
/// refused with a message naming `state.json`.
pub fn read_state(dir: &Path) -> Result<Option<CheckpointState>> {
    let path = checkpoint_path(dir, STATE_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let bytes = read_bytes_limited(&path, MAX_JSON_BYTES)?;
    parse_state(&bytes, &path).map(Some)
}

/// Parses and checks `state.json`'s bytes; `path` names the file in errors.
pub fn parse_state(bytes: &[u8], path: &Path) -> Result<CheckpointState> {
    let state: CheckpointState = serde_json::from_slice(bytes)
        .map_err(|e| Error::run_dir(path, format!("malformed checkpoint state: {e}")))?;
    check_state(&state, path)?;
    Ok(state)
}

/// Writes the checkpoint's commit record atomically.
pub fn write_state(dir: &Path, state: &CheckpointState) -> Result<()> {
    write_json_atomic(&checkpoint_path(dir, STATE_FILE), state)?;
    Ok(())
}

/// The field `key` of a run's `config.json` as a `T`; `None` where the run has none (saved
/// before the field existed).
///
/// # Errors
/// When the field is there but is no `T`, naming `config.json` and the field.
pub fn saved_field<T: serde::de::DeserializeOwned>(
    config: &serde_json::Value,
    key: &str,
    dir: &Path,
) -> Result<Option<T>> {
    config
        .get(key)
        .cloned()
        .map(serde_json::from_value)
        .transpose()
        .map_err(|e| Error::run_dir(dir.join(CONFIG_FILE), format!("malformed \"{key}\": {e}")))
}

/// The views a run's `config.json` asks to be scored; plain for runs saved before the
/// setting existed.
pub fn test_views_of(config: &serde_json::Value, dir: &Path) -> Result<sonarmatch_core::TestViews> {
    Ok(saved_field(config, "test_views", dir)?.unwrap_or_default())
}

/// The architecture named by a run's `config.json`.
pub fn architecture_of(config: &serde_json::Value, dir: &Path) -> Result<Architecture> {
    let name = config
        .pointer("/model/architecture")
        .and_then(|v| v.as_str())
        .ok_or_else(|| Error::run_dir(dir.join(CONFIG_FILE), "no \"model.architecture\" field"))?;
    name.parse()
        .map_err(|e: Error| Error::run_dir(dir.join(CONFIG_FILE), e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelConfig;
    use burn::module::Module;
    use burn::tensor::Device;

    /// A fresh folder, removed when the test ends (pass or fail).
    fn temp_dir(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("sm-nets-{name}-"))
            .tempdir()
            .unwrap()
    }

    #[test]
    fn weights_round_trip_and_refuse_other_architectures() {
        let tmp = temp_dir("weights");
        let dir = tmp.path();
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
    }

    fn state(epoch: usize) -> CheckpointState {
        CheckpointState {
            epoch,
            model_file: checkpoint_file("model", epoch),
            optimizer_file: checkpoint_file("optimizer", epoch),
            best_epoch: 1,
            best_val_auc: 0.75,
            best_file: checkpoint_file("best", 1),
            history: (1..=epoch)
                .map(|e| EpochRecord {
                    epoch: e,
                    train_loss: 0.5,
                    train_accuracy: 0.5,
                    val_loss: 0.5,
                    val_accuracy: 0.5,
                    val_auc: 0.75,
                    train_items: 10,
                    train_pairs_per_s: 1.0,
                    seconds: 1.0,
                    watch_auc: None,
                    last_learning_rate: None,
                })
                .collect(),
            average_file: String::new(),
            average_updates: 0,
            restarts: 0,
        }
    }

    #[test]
    fn checkpoint_file_names_are_plain_names_of_their_epoch() {
        assert_eq!(checkpoint_file("model", 2), "model-002.bpk");
        assert_eq!(checkpoint_file_epoch("model-002.bpk", "model"), Some(2));
        assert_eq!(checkpoint_file_epoch("model-1234.bpk", "model"), Some(1234));
        for bad in [
            "../../V/precious.bpk",
            "/tmp/model-002.bpk",
            "../model-002.bpk",
            "model-02.bpk",
            "model-002.bpk/..",
            "optimizer-002.bpk",
            "model-00x.bpk",
            "",
        ] {
            assert_eq!(checkpoint_file_epoch(bad, "model"), None, "{bad}");
        }
    }

    #[test]
    fn a_state_naming_a_path_or_disagreeing_epochs_is_refused() {
        let tmp = temp_dir("state");
        let dir = tmp.path();
        write_state(dir, &state(2)).unwrap();
        assert_eq!(read_state(dir).unwrap(), Some(state(2)));
        let path = checkpoint_path(dir, STATE_FILE);
        type Change = Box<dyn Fn(&mut CheckpointState)>;
        let cases: Vec<(Change, &str)> = vec![
            (
                Box::new(|s| s.model_file = "../../V/precious.bpk".into()),
                "model_file",
            ),
            (
                Box::new(|s| s.optimizer_file = "/etc/passwd".into()),
                "optimizer_file",
            ),
            (
                Box::new(|s| s.best_file = "../model.bpk".into()),
                "best_file",
            ),
            (
                Box::new(|s| s.model_file = "model-001.bpk".into()),
                "model_file",
            ),
            (Box::new(|s| s.best_epoch = 3), "best_epoch"),
            (Box::new(|s| s.best_epoch = 2), "best_file"),
            (
                Box::new(|s| s.history.pop().map(drop).unwrap_or(())),
                "history",
            ),
            (Box::new(|s| s.history[1].epoch = 7), "history row 2"),
            (
                Box::new(|s| {
                    s.average_file = "../model.bpk".into();
                    s.average_updates = 3;
                }),
                "average_file",
            ),
            (
                Box::new(|s| {
                    s.average_file = checkpoint_file("average", 1);
                    s.average_updates = 3;
                }),
                "average_file",
            ),
            (
                Box::new(|s| s.average_file = checkpoint_file("average", 2)),
                "average_updates 0 disagree",
            ),
            (Box::new(|s| s.average_updates = 5), "average_updates 5"),
        ];
        for (change, field) in cases {
            let mut bad = state(2);
            change(&mut bad);
            std::fs::write(&path, serde_json::to_vec(&bad).unwrap()).unwrap();
            let err = read_state(dir).unwrap_err().to_string();
            assert!(err.contains("state.json") && err.contains(field), "{err}");
        }
        // A state written before best_file existed still reads.
        let mut old = serde_json::to_value(state(2)).unwrap();
        old.as_object_mut().unwrap().remove("best_file");
        std::fs::write(&path, serde_json::to_vec(&old).unwrap()).unwrap();
        assert_eq!(read_state(dir).unwrap().unwrap().best_file, "");
        // As does one with the weight average's file of its own epoch.
        let mut averaged = state(2);
        averaged.average_file = checkpoint_file("average", 2);
        averaged.average_updates = 40;
        write_state(dir, &averaged).unwrap();
        assert_eq!(read_state(dir).unwrap(), Some(averaged));
    }

    #[test]
    fn decisions_round_trip_and_bad_ones_are_refused_by_name() {
        let tmp = temp_dir("decision");
        let dir = tmp.path();
        std::fs::create_dir_all(dir).unwrap();
        assert_eq!(read_decision(dir).unwrap(), None);
        let decision = Decision {
            decision_distance: 0.25,
            validation_pairs: 10,
            validation_accuracy: 0.8,
        };
        write_decision(dir, &decision).unwrap();
        assert_eq!(read_decision(dir).unwrap(), Some(decision));
        for (text, says) in [
            (
                "{\"decision_distance\": 2.5, \"validation_pairs\": 1, \"validation_accuracy\": 1}",
                "2.5 is not in (0, 2]",
            ),
            (
                "{\"decision_distance\": 0, \"validation_pairs\": 1, \"validation_accuracy\": 1}",
                "0 is not in (0, 2]",
            ),
            ("[1, 2]", "not a decision file"),
        ] {
            std::fs::write(dir.join(DECISION_FILE), text).unwrap();
            let e = read_decision(dir).unwrap_err().to_string();
            assert!(e.contains(DECISION_FILE) && e.contains(says), "{e}");
        }
    }

    #[test]
    fn config_header_is_checked() {
        let tmp = temp_dir("header");
        let dir = tmp.path();
        let path = dir.join(CONFIG_FILE);
        std::fs::write(&path, r#"{"scorer_kind":"network","format_version":99}"#).unwrap();
        let err = read_config_json(dir).unwrap_err().to_string();
        assert!(err.contains("format_version 99 is newer"), "{err}");
        std::fs::write(
            &path,
            r#"{"scorer_kind":"learned-baseline","format_version":1}"#,
        )
        .unwrap();
        let err = read_config_json(dir).unwrap_err().to_string();
        assert!(err.contains("not a network run"), "{err}");
        std::fs::write(&path, "{ not json").unwrap();
        assert!(read_config_json(dir).is_err());
        assert!(read_config_json(dir).is_err());
    }
}
