//! Keypoint matchers on pair files: each detector threshold is tuned by ROC AUC on the
//! validation pairs (never on test), then the test pairs give AUC, accuracy of the
//! decision "at least one good match", keypoints per patch and time per pair.
//!
//! ```text
//! cargo run --release -p sonarmatch-core --example keypoints_bench -- \
//!     d/val.pairs d/test.pairs bench/keypoints-results.json [sift,surf,orb,akaze]
//! ```
//!
//! Time per pair is the wall time of describing every patch of the test set once and
//! matching every pair, divided by the number of pairs, on one thread (tuning uses all
//! cores): the protocol `bench/keypoints_opencv.py` follows for OpenCV on the same pairs.

use std::path::PathBuf;
use std::time::Instant;

use serde_json::json;
use sonarmatch_core::baselines::keypoints::{
    roc_auc, score_pair_set, tune_threshold_by_auc, KeypointMatcher, KeypointMethod, KeypointParams,
};
use sonarmatch_core::pairs::{format, PairSet};

/// A score above this is a match: at least one good match.
const DECISION: f32 = 0.5;

fn accuracy(scores: &[f32], set: &PairSet) -> f64 {
    let right = scores
        .iter()
        .zip(&set.pairs)
        .filter(|(s, p)| (**s > DECISION) == p.label)
        .count();
    right as f64 / set.len().max(1) as f64
}

/// Threads for the timed evaluation, as OpenCV runs with `cv2.setNumThreads(1)`.
const TIMING_THREADS: usize = 1;

/// AUC, accuracy, keypoints per patch and microseconds per pair of `params` on `set`,
/// timed on `pool`.
fn evaluate(
    method: KeypointMethod,
    params: KeypointParams,
    set: &PairSet,
    pool: &rayon::ThreadPool,
) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let matcher = KeypointMatcher::new(method, params)?;
    let start = Instant::now();
    let scored = pool.install(|| score_pair_set(&matcher, set))?;
    let seconds = start.elapsed().as_secs_f64();
    let labels: Vec<bool> = set.pairs.iter().map(|p| p.label).collect();
    Ok(json!({
        "detector_threshold": params.detector_threshold,
        "ratio": params.ratio,
        "auc": roc_auc(&scored.scores, &labels)?,
        "accuracy": accuracy(&scored.scores, set),
        "keypoints_per_patch": scored.keypoints_per_patch,
        "pairs_with_a_match": scored.scores.iter().filter(|&&s| s > DECISION).count(),
        "us_per_pair": seconds * 1e6 / set.len().max(1) as f64,
    }))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err(
            "usage: keypoints_bench VAL.pairs TEST.pairs OUT.json [sift,surf,orb,akaze]".into(),
        );
    }
    let val = format::read(&PathBuf::from(&args[0]))?;
    let test = format::read(&PathBuf::from(&args[1]))?;
    let out = PathBuf::from(&args[2]);
    let methods: Vec<KeypointMethod> = match args.get(3) {
        Some(list) => list
            .split(',')
            .map(|n| KeypointMethod::from_name(n).ok_or(format!("unknown method {n:?}")))
            .collect::<Result<_, _>>()?,
        None => KeypointMethod::ALL.to_vec(),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(TIMING_THREADS)
        .build()?;
    let mut results = serde_json::Map::new();
    for method in methods {
        let start = Instant::now();
        let (tuned, grid) = tune_threshold_by_auc(method, &val)?;
        let tuning_seconds = start.elapsed().as_secs_f64();
        let grid: Vec<_> = grid
            .iter()
            .map(|p| {
                json!({
                    "detector_threshold": p.params.detector_threshold,
                    "val_auc": p.auc,
                    "val_keypoints_per_patch": p.keypoints_per_patch,
                })
            })
            .collect();
        let entry = json!({
            "tuned": evaluate(method, tuned, &test, &pool)?,
            "default": evaluate(method, KeypointParams::default_for(method), &test, &pool)?,
            "val_grid": grid,
            "tuning_seconds": tuning_seconds,
        });
        eprintln!("{method}: {}", entry["tuned"]);
        results.insert(method.name().into(), entry);
    }
    let report = json!({
        "val": args[0],
        "test": args[1],
        "val_pairs": val.len(),
        "test_pairs": test.len(),
        "test_patches": test.patches.len(),
        "threads": TIMING_THREADS,
        "tuning_threads": rayon::current_num_threads(),
        "methods": results,
    });
    sonarmatch_core::io::write_json_atomic(&out, &report)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
