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
pub const FORMAT_VERSION: u32 = 1;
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

pub(super) fn save(model: &LearnedModel, dir: &Path) -> Result<()> {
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
    let text = io::read_bytes(&config_path)?;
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
    // outside its directory.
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
    let dim = config.params.features.dim();
    if let Body::SvmClass { machine, .. } | Body::SvrScore(machine) = &body {
        if machine.dim() != dim {
            return Err(Error::format(
                &model_path,
                format!(
                    "support vectors have {} features but the config's features have {dim}",
                    machine.dim()
                ),
            ));
        }
    }
    Ok(LearnedModel {
        method,
        params: config.params,
        seed: config.seed,
        info: config.training,
        body,
    })
}
