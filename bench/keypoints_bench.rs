//! Keypoint matchers on pair files: each detector threshold is tuned by ROC AUC on the
//! validation pairs (never on test), then the test pairs give AUC, accuracy of the
//! decision "at least one good match", keypoints per patch and time per pair.
//!
//! ```text
//! cargo run --release -p sonarmatch-core --example keypoints_bench -- \
//!     d/val.pairs d/test.pairs bench/keypoints-results.json [sift,surf,orb,akaze [FRACTION]]
//! ```
//!
//! With FRACTION below 1, each set keeps a seeded random FRACTION of its patches and the
//! pairs among them (about FRACTION^2 of the pairs), for a quick run on a busy machine.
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

/// Seed of the patch subsample.
const SUBSAMPLE_SEED: u64 = 42;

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

/// The patches of `set` kept with probability `fraction` (seeded), and the pairs whose two
/// patches are both kept.
fn subsample(set: PairSet, fraction: f64) -> PairSet {
    use rand::{Rng, SeedableRng};
    if fraction >= 1.0 {
        return set;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(SUBSAMPLE_SEED);
    let keep: Vec<bool> = (0..set.patches.len())
        .map(|_| rng.random_bool(fraction))
        .collect();
    let mut new_index = vec![u32::MAX; set.patches.len()];
    let mut patches = Vec::new();
    let mut patch_info = Vec::new();
    for (i, kept) in keep.iter().enumerate() {
        if *kept {
            new_index[i] = patches.len() as u32;
            patches.push(set.patches[i].clone());
            patch_info.push(set.patch_info[i].clone());
        }
    }
    let pairs = set
        .pairs
        .iter()
        .filter(|p| keep[p.a as usize] && keep[p.b as usize])
        .map(|p| sonarmatch_core::pairs::Pair {
            a: new_index[p.a as usize],
            b: new_index[p.b as usize],
            ..*p
        })
        .collect();
    PairSet {
        patches,
        patch_info,
        pairs,
        meta: set.meta,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err(
            "usage: keypoints_bench VAL.pairs TEST.pairs OUT.json [sift,surf,orb,akaze]".into(),
        );
    }
    let fraction: f64 = match args.get(4) {
        Some(f) => f.parse()?,
        None => 1.0,
    };
    let val = subsample(format::read(&PathBuf::from(&args[0]))?, fraction);
    let test = subsample(format::read(&PathBuf::from(&args[1]))?, fraction);
    // OpenCV must see exactly these test pairs: a subsample is written beside OUT.
    let test_path = if fraction < 1.0 {
        let path = PathBuf::from(format!("{}.test-subset.pairs", args[2]));
        format::write(&test, &path)?;
        path.display().to_string()
    } else {
        args[1].clone()
    };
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
        "test": test_path,
        "val_pairs": val.len(),
        "test_pairs": test.len(),
        "test_patches": test.patches.len(),
        "val_patches": val.patches.len(),
        "patch_fraction": fraction,
        "subsample_seed": SUBSAMPLE_SEED,
        "test_indices_note": "pairs among the kept patches, in file order",
        "threads": TIMING_THREADS,
        "tuning_threads": rayon::current_num_threads(),
        "methods": results,
    });
    sonarmatch_core::io::write_json_atomic(&out, &report)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
