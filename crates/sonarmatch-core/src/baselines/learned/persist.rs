//! A learned baseline's run directory: `config.json` (what it is, how it was trained) and
//! `model.postcard` (the fitted model, serde in postcard's compact binary form).
//!
//! The model is written first and the config last, both atomically, so a directory with a
//! config always has its model. Loading checks the config's kind, format version and method
//! against the model file, and refuses a truncated or padded model file.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Body, LearnedMethod, LearnedModel, LearnedParams, TrainInfo};
use crate::{io, Error, Result};

/// The `scorer_kind` of a learned baseline's run directory.
pub const SCORER_KIND: &str = crate::method::Family::Learned.scorer_kind();
/// Version of the run directory's layout; bumped when an older reader could misread it.
/// Version 2: forests of our own trees (version 1's were smartcore's, and are not read).
pub const FORMAT_VERSION: u32 = 2;
/// The first version whose forests this build reads.
const FIRST_OWN_FORESTS: u64 = 2;
/// The run directory's description.
pub const CONFIG_FILE: &str = "config.json";
/// The fitted model.
pub const MODEL_FILE: &str = "model.postcard";

#[derive(Serialize, Deserialize)]
struct Config {
    scorer_kind: String,
    format_version: u32,
    method: String,
    sonarmatch_version: String,
    seed: u64,
    model_file: String,
    params: LearnedParams,
    training: TrainInfo,
}

/// The feature side whose pairs have `dim` features (2 side^2), for messages.
fn side_of(dim: usize) -> String {
    let side = ((dim / 2) as f64).sqrt().round() as usize;
    if 2 * side * side == dim {
        side.to_string()
    } else {
        "?".to_string()
    }
}

/// Refuses a config that disagrees with its model: another feature side (the model would
/// refuse every row, or silently score a different image than it learned), another number
/// of trees.
fn check_agreement(
    config: &Config,
    body: &Body,
    config_path: &Path,
    model_path: &Path,
) -> Result<()> {
    let dim = config.params.features.dim();
    let side = config.params.features.side;
    match body.features() {
        Some(found) if found == dim => {}
        Some(found) => {
            return Err(Error::format(
                config_path,
                format!(
                    "says feature side {side} ({dim} features a pair), but {} was fitted on \
                     {found} features a pair (feature side {}); was config.json edited?",
                    model_path.display(),
                    side_of(found)
                ),
            ))
        }
        None => {
            return Err(Error::format(
                model_path,
                "does not record how many features it was fitted on (corrupt?)",
            ))
        }
    }
    if matches!(body, Body::RfClass(_) | Body::RfScore(_))
        && body.size() != config.params.forest.n_trees
    {
        return Err(Error::format(
            config_path,
            format!(
                "says {} trees, but {} holds {}; was config.json edited?",
                config.params.forest.n_trees,
                model_path.display(),
                body.size()
            ),
        ));
    }
    Ok(())
}

pub(super) fn save(model: &LearnedModel, dir: &Path) -> Result<()> {
    // A network run's directory would lose its config.json to this one.
    io::check_run_dir_kind(dir, SCORER_KIND)?;
    let model_path = dir.join(MODEL_FILE);
    let bytes = postcard::to_stdvec(&model.body)
        .map_err(|e| Error::format(&model_path, format!("cannot encode the model: {e}")))?;
    io::write_bytes_atomic(&model_path, &bytes)?;
    let config = Config {
        scorer_kind: SCORER_KIND.to_string(),
        format_version: FORMAT_VERSION,
        method: model.method.name().to_string(),
        sonarmatch_version: env!("CARGO_PKG_VERSION").to_string(),
        seed: model.seed,
        model_file: MODEL_FILE.to_string(),
        params: model.params.clone(),
        training: model.info.clone(),
    };
    io::write_json_atomic(&dir.join(CONFIG_FILE), &config)
}

/// Loads the learned baseline saved in `dir` by [`LearnedModel::save`].
pub fn load(dir: &Path) -> Result<LearnedModel> {
    let config_path = dir.join(CONFIG_FILE);
    let text = io::read_bytes_limited(&config_path, io::MAX_JSON_BYTES)?;
    // The kind and version are read first, on their own, so that a newer or foreign config
    // gets a message about that rather than about a missing field.
    let head: serde_json::Value = serde_json::from_slice(&text)
        .map_err(|e| Error::format(&config_path, format!("not valid JSON: {e}")))?;
    let kind = head.get("scorer_kind").and_then(|v| v.as_str());
    if kind != Some(SCORER_KIND) {
        return Err(Error::format(
            &config_path,
            format!("scorer_kind is {kind:?}, expected {SCORER_KIND:?}"),
        ));
    }
    let version = head.get("format_version").and_then(|v| v.as_u64());
    match version {
        Some(v) if v <= u64::from(FORMAT_VERSION) => {}
        Some(v) => {
            return Err(Error::format(
                &config_path,
                format!(
                    "format_version {v} is newer than this sonarmatch ({}) reads (up to {FORMAT_VERSION}); upgrade sonarmatch",
                    env!("CARGO_PKG_VERSION")
                ),
            ))
        }
        None => {
            return Err(Error::format(
                &config_path,
                "no numeric \"format_version\" field",
            ))
        }
    }
    let config: Config = serde_json::from_value(head)
        .map_err(|e| Error::format(&config_path, format!("not a learned-baseline config: {e}")))?;
    let method = LearnedMethod::from_name(&config.method)
        .map_err(|e| Error::format(&config_path, e.to_string()))?;
    config
        .params
        .validate()
        .map_err(|e| Error::format(&config_path, e.to_string()))?;
    // The model file's name is fixed, not read from the config, so a config cannot point
    // outside its directory; one that names another file was edited, and is refused rather
    // than silently read with another model.
    if config.model_file != MODEL_FILE {
        return Err(Error::format(
            &config_path,
            format!(
                "model_file is {:?}; a learned baseline's model is always {MODEL_FILE:?} in \
                 its own run directory, never a path",
                config.model_file
            ),
        ));
    }
    if matches!(method, LearnedMethod::RfClass | LearnedMethod::RfScore)
        && version.is_some_and(|v| v < FIRST_OWN_FORESTS)
    {
        return Err(Error::format(
            &config_path,
            format!(
                "holds a {method} forest of smartcore trees (format_version {}), which this \
                 sonarmatch no longer reads; train it again (`sonarmatch baseline train`)",
                version.unwrap_or(0)
            ),
        ));
    }
    let model_path = dir.join(MODEL_FILE);
    let bytes = io::read_bytes(&model_path)?;
    let (body, rest): (Body, &[u8]) = postcard::take_from_bytes(&bytes).map_err(|e| {
        Error::format(
            &model_path,
            format!("not a readable {method} model (truncated or corrupt?): {e}"),
        )
    })?;
    if !rest.is_empty() {
        return Err(Error::format(
            &model_path,
            format!("{} unexpected bytes after the model (corrupt?)", rest.len()),
        ));
    }
    if body.method() != method {
        return Err(Error::format(
            &model_path,
            format!(
                "holds a {} model but {} says {method}",
                body.method(),
                config_path.display()
            ),
        ));
    }
    body.check()
        .map_err(|e| Error::format(&model_path, format!("not a usable {method} model: {e}")))?;
    check_agreement(&config, &body, &config_path, &model_path)?;
    Ok(LearnedModel {
        method,
        params: config.params,
        seed: config.seed,
        info: config.training,
        body,
    })
}
