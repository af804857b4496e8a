//! Keypoint matchers on pair files: each detector threshold is tuned by ROC AUC on the
//! validation pairs (never on test), then the test pairs give AUC, accuracy of the
//! decision "at least one good match", keypoints per patch and time per pair.
//!
//! ```text
//! cargo run --release -p sonarmatch-core --example keypoints_bench [--features opencv] -- \
//!     d/val.pairs d/test.pairs bench/keypoints-results.json \
//!     [--methods sift,surf,orb,akaze] [--fraction F] [--thresholds sift=0.0035,orb=10]
//! ```
//!
//! With `--fraction` below 1, each set keeps a seeded random fraction of its patches and
//! the pairs among them (about its square of the pairs), for a quick run on a busy machine.
//! `--thresholds` skips tuning for the methods it names (thresholds found by an earlier
//! run); the others are tuned.
//!
//! Time per pair is the time of describing every patch of the test set once and matching
//! every pair, divided by the number of pairs, on one thread (tuning uses all cores): the
//! protocol `bench/keypoints_opencv.py` follows for OpenCV on the same pairs. Before it,
//! every patch is described once untimed and once more timed alone (describing time a
//! patch). Both wall
//! and CPU time of the process are recorded; on a shared machine only CPU time compares.
//! Built with `--features opencv`, the same run also times OpenCV's SIFT, ORB and AKAZE
//! (the system OpenCV, one thread) on the same pairs and thresholds, and prints the ratios.

use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;
use serde_json::json;
use sonarmatch_core::baselines::keypoints::{
    roc_auc, score_pair_set, tune_threshold_by_auc, KeypointBackend, KeypointMatcher,
    KeypointMethod, KeypointParams,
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

/// CPU seconds this process has used, all threads together.
fn process_cpu_seconds() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec to write into; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// AUC, accuracy, keypoints per patch and microseconds per pair (wall and CPU) of
/// `params` on `set`, detected by `backend`, timed on `pool`.
fn evaluate(
    method: KeypointMethod,
    params: KeypointParams,
    backend: KeypointBackend,
    set: &PairSet,
    pool: &rayon::ThreadPool,
) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let matcher = KeypointMatcher::with_backend(method, params, backend)?;
    // Describing alone (every patch once), timed apart: what the detector and descriptor
    // cost without the matching; after one untimed pass (buffers, caches), as
    // bench/keypoints_opencv.py does for OpenCV.
    let describe_all = || {
        pool.install(|| {
            set.patches
                .par_iter()
                .map(|p| matcher.describe(p))
                .collect::<Result<Vec<_>, _>>()
        })
    };
    describe_all()?;
    let cpu_start = process_cpu_seconds();
    describe_all()?;
    let describe_cpu_seconds = process_cpu_seconds() - cpu_start;
    let cpu_start = process_cpu_seconds();
    let start = Instant::now();
    let scored = pool.install(|| score_pair_set(&matcher, set))?;
    let seconds = start.elapsed().as_secs_f64();
    let cpu_seconds = process_cpu_seconds() - cpu_start;
    let labels: Vec<bool> = set.pairs.iter().map(|p| p.label).collect();
    Ok(json!({
        "detector_threshold": params.detector_threshold,
        "ratio": params.ratio,
        "auc": roc_auc(&scored.scores, &labels)?,
        "accuracy": accuracy(&scored.scores, set),
        "keypoints_per_patch": scored.keypoints_per_patch,
        "pairs_with_a_match": scored.scores.iter().filter(|&&s| s > DECISION).count(),
        "us_per_pair": seconds * 1e6 / set.len().max(1) as f64,
        "cpu_us_per_pair": cpu_seconds * 1e6 / set.len().max(1) as f64,
        "describe_cpu_us_per_patch": describe_cpu_seconds * 1e6 / set.patches.len().max(1) as f64,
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

/// The command line: three paths, then flags.
struct Args {
    val: PathBuf,
    test: PathBuf,
    out: PathBuf,
    methods: Vec<KeypointMethod>,
    fraction: f64,
    thresholds: Vec<(KeypointMethod, f64)>,
}

const USAGE: &str = "usage: keypoints_bench VAL.pairs TEST.pairs OUT.json \
    [--methods sift,surf,orb,akaze] [--fraction F] [--thresholds sift=0.0035,orb=10]";

fn method(name: &str) -> Result<KeypointMethod, String> {
    KeypointMethod::from_name(name).ok_or(format!("unknown method {name:?}"))
}

fn parse_args() -> Result<Args, Box<dyn std::error::Error>> {
    let mut paths = Vec::new();
    let mut args = Args {
        val: PathBuf::new(),
        test: PathBuf::new(),
        out: PathBuf::new(),
        methods: KeypointMethod::ALL.to_vec(),
        fraction: 1.0,
        thresholds: Vec::new(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or(format!("{a} needs a value; {USAGE}"));
        match a.as_str() {
            "--methods" => {
                args.methods = value()?.split(',').map(method).collect::<Result<_, _>>()?
            }
            "--fraction" => args.fraction = value()?.parse()?,
            "--thresholds" => {
                for item in value()?.split(',') {
                    let (m, t) = item
                        .split_once('=')
                        .ok_or(format!("{item:?} is not METHOD=THRESHOLD"))?;
                    args.thresholds.push((method(m)?, t.parse()?));
                }
            }
            _ if a.starts_with("--") => return Err(format!("unknown flag {a}; {USAGE}").into()),
            _ => paths.push(PathBuf::from(a)),
        }
    }
    let [val, test, out]: [PathBuf; 3] = paths.try_into().map_err(|_| USAGE.to_string())?;
    (args.val, args.test, args.out) = (val, test, out);
    Ok(args)
}

#[cfg(feature = "opencv")]
fn opencv_version() -> Option<String> {
    Some(sonarmatch_core::baselines::keypoints::opencv::version())
}

#[cfg(not(feature = "opencv"))]
fn opencv_version() -> Option<String> {
    None
}

/// OpenCV's own loops on as many threads as ours (no-op without OpenCV).
fn opencv_threads(threads: usize) -> Result<(), Box<dyn std::error::Error>> {
    #[cfg(feature = "opencv")]
    sonarmatch_core::baselines::keypoints::opencv::set_threads(threads)?;
    let _ = threads;
    Ok(())
}

/// OpenCV's figures for `method` on `set`, when this build has OpenCV and OpenCV the method.
fn opencv_side(
    method: KeypointMethod,
    params: KeypointParams,
    set: &PairSet,
    pool: &rayon::ThreadPool,
) -> Result<Option<serde_json::Value>, Box<dyn std::error::Error>> {
    if KeypointBackend::OpenCv.check(method).is_err() {
        return Ok(None);
    }
    Ok(Some(evaluate(
        method,
        params,
        KeypointBackend::OpenCv,
        set,
        pool,
    )?))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args()?;
    let fraction = args.fraction;
    let val = subsample(format::read(&args.val)?, fraction);
    let test = subsample(format::read(&args.test)?, fraction);
    // OpenCV must see exactly these test pairs: a subsample is written beside OUT.
    let test_path = if fraction < 1.0 {
        let path = PathBuf::from(format!("{}.test-subset.pairs", args.out.display()));
        format::write(&test, &path)?;
        path.display().to_string()
    } else {
        args.test.display().to_string()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(TIMING_THREADS)
        .build()?;
    opencv_threads(TIMING_THREADS)?;
    let mut results = serde_json::Map::new();
    let mut table = Vec::new();
    for method in args.methods {
        let start = Instant::now();
        let given = args.thresholds.iter().find(|(m, _)| *m == method);
        let (tuned, grid) = match given {
            Some(&(_, t)) => {
                let mut p = KeypointParams::default_for(method);
                p.detector_threshold = t;
                (p, Vec::new())
            }
            None => tune_threshold_by_auc(method, &val)?,
        };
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
        let mut entry = serde_json::Map::new();
        for (which, params) in [
            ("tuned", tuned),
            ("default", KeypointParams::default_for(method)),
        ] {
            let mut ours = evaluate(method, params, KeypointBackend::Native, &test, &pool)?;
            let cv = opencv_side(method, params, &test, &pool)?;
            table.push(table_row(method, which, &ours, cv.as_ref()));
            if let (Some(cv), Some(map)) = (cv, ours.as_object_mut()) {
                map.insert("opencv".into(), cv);
            }
            entry.insert(which.into(), ours);
        }
        entry.insert("val_grid".into(), grid.into());
        entry.insert("tuning_seconds".into(), tuning_seconds.into());
        entry.insert("threshold_given".into(), given.is_some().into());
        eprintln!("{method}: {}", entry["tuned"]);
        results.insert(method.name().into(), entry.into());
    }
    let report = json!({
        "val": args.val.display().to_string(),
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
        "opencv_version": opencv_version(),
        "methods": results,
    });
    sonarmatch_core::io::write_json_atomic(&args.out, &report)?;
    println!("| method | threshold | AUC ours | AUC OpenCV | kp/patch ours | kp/patch OpenCV | CPU us/pair ours | CPU us/pair OpenCV | OpenCV time / ours |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for row in table {
        println!("{row}");
    }
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

/// One markdown row: ours beside OpenCV's (`n/a` where there is none). The last column is
/// OpenCV's CPU time over ours: above 1 means ours is faster.
fn table_row(
    method: KeypointMethod,
    which: &str,
    ours: &serde_json::Value,
    cv: Option<&serde_json::Value>,
) -> String {
    let f = |v: Option<&serde_json::Value>, key: &str, digits: usize| {
        v.and_then(|v| v[key].as_f64())
            .map_or("n/a".to_string(), |x| format!("{x:.digits$}"))
    };
    let ratio = match (
        cv.and_then(|c| c["cpu_us_per_pair"].as_f64()),
        ours["cpu_us_per_pair"].as_f64(),
    ) {
        (Some(c), Some(o)) if o > 0.0 => format!("{:.2}", c / o),
        _ => "n/a".into(),
    };
    format!(
        "| {method} ({which}) | {} | {} | {} | {} | {} | {} | {} | {ratio} |",
        ours["detector_threshold"],
        f(Some(ours), "auc", 3),
        f(cv, "auc", 3),
        f(Some(ours), "keypoints_per_patch", 1),
        f(cv, "keypoints_per_patch", 1),
        f(Some(ours), "cpu_us_per_pair", 0),
        f(cv, "cpu_us_per_pair", 0),
    )
}
