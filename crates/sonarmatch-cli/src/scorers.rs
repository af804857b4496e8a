//! Turns a `--scorer`/`--model` argument (a run directory or a built-in matcher name) into
//! a scorer, so that every command accepts every kind of scorer.
//!
//! A run directory holds `config.json` whose top-level `"scorer_kind"` says what trained
//! it: `"network"` (sonarmatch-nets) or `"learned-baseline"` (random forest, SVM).
//! Keypoint matchers (`sift`, `surf`, `orb`, `akaze`) need no training and go by name;
//! `opencv-sift`, `opencv-orb` and `opencv-akaze` run OpenCV's (feature `opencv`).

use std::path::Path;

use anyhow::{bail, Context};
use sonarmatch_core::Scorer;

/// The scorer named by `spec`: a built-in matcher name or a run directory.
pub fn load(spec: &str) -> anyhow::Result<Box<dyn Scorer>> {
    if let Some(scorer) = builtin(spec)? {
        return Ok(scorer);
    }
    let dir = Path::new(spec);
    let config_path = dir.join("config.json");
    if !dir.is_dir() {
        bail!(
            "{spec:?} is neither a built-in matcher (sift, surf, orb, akaze, opencv-sift, \
             opencv-orb, opencv-akaze) nor a run directory"
        );
    }
    let text = std::fs::read_to_string(&config_path)
        .with_context(|| format!("{}: cannot read the run's config", config_path.display()))?;
    let config: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", config_path.display()))?;
    match config.get("scorer_kind").and_then(|k| k.as_str()) {
        Some("network") => network(dir),
        Some("learned-baseline") => learned(dir),
        Some(other) => bail!("{}: unknown scorer_kind {other:?}", config_path.display()),
        None => bail!(
            "{}: no \"scorer_kind\" field; not a sonarmatch run directory",
            config_path.display()
        ),
    }
}

/// Keypoint matchers by name; `None` when `spec` names none.
///
/// `sift`, `surf`, `orb`, `akaze` run with the library defaults (OpenCV's thresholds,
/// ratio 0.75); `NAME:THRESHOLD` (e.g. `akaze:0.0001`) sets the detector threshold,
/// as tuned on validation pairs, since the defaults find few keypoints on 96x96 patches.
fn builtin(spec: &str) -> anyhow::Result<Option<Box<dyn Scorer>>> {
    use sonarmatch_core::baselines::keypoints::{KeypointBackend, KeypointMatcher, KeypointParams};
    let (name, threshold) = match spec.split_once(':') {
        Some((name, t)) => (name, Some(t)),
        None => (spec, None),
    };
    let Some((method, backend)) = KeypointBackend::parse_scorer_name(name) else {
        return Ok(None);
    };
    let mut params = KeypointParams::default_for(method);
    if let Some(t) = threshold {
        params.detector_threshold = t.parse().with_context(|| {
            format!(
                "{spec:?}: {t:?} is not a number (the {})",
                method.threshold_meaning()
            )
        })?;
    }
    let matcher = KeypointMatcher::with_backend(method, params, backend)
        .with_context(|| format!("{spec:?}"))?;
    Ok(Some(Box::new(matcher)))
}

fn network(dir: &Path) -> anyhow::Result<Box<dyn Scorer>> {
    Ok(Box::new(sonarmatch_nets::Matcher::load(dir)?))
}

fn learned(dir: &Path) -> anyhow::Result<Box<dyn Scorer>> {
    let model = sonarmatch_core::baselines::learned::load(dir)
        .with_context(|| format!("{}: cannot load the learned baseline", dir.display()))?;
    Ok(Box::new(model))
}
