//! End-to-end checks of training, saving, loading and resuming, on small synthetic pairs
//! made here: a bright square on dark speckle ("object") and speckle alone ("background").
//! Matches are object-object pairs, non-matches object-background ones, the paper's two
//! easiest kinds, so a few hundred steps suffice.

use sonarmatch_core::progress::Silent;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sonarmatch_core::pairs::{Pair, PairKind, PairSet, PatchInfo};
use sonarmatch_core::{Patch, Scorer, PATCH_PIXELS, PATCH_SIZE};
use sonarmatch_nets::data::PairBatcher;
use sonarmatch_nets::model::Architecture;
use sonarmatch_nets::model::BatchStatistics;
use sonarmatch_nets::training::{
    epoch_batches, pair_items, predict, DataConfig, SwapBatching, TrainOptions, TrainingConfig,
    TrainingSummary,
};
use sonarmatch_nets::{
    metrics, run_dir, train, LrSchedule, Matcher, McDropout, ModelConfig, NormStatistics,
};

/// Side of the bright square.
const SQUARE: usize = 24;
/// Speckle is uniform in 0..SPECKLE; the square is SQUARE_LEVEL plus speckle.
const SPECKLE: u8 = 40;
const SQUARE_LEVEL: u8 = 180;

fn patch(rng: &mut ChaCha8Rng, object: bool) -> Patch {
    let mut pixels: Vec<u8> = (0..PATCH_PIXELS)
        .map(|_| rng.random_range(0..SPECKLE))
        .collect();
    if object {
        let x0 = rng.random_range(0..PATCH_SIZE - SQUARE);
        let y0 = rng.random_range(0..PATCH_SIZE - SQUARE);
        for y in y0..y0 + SQUARE {
            for x in x0..x0 + SQUARE {
                pixels[y * PATCH_SIZE + x] += SQUARE_LEVEL;
            }
        }
    }
    Patch::from_pixels(pixels).unwrap()
}

/// `pairs` pairs, half object-object (match), half object-background.
fn pair_set(pairs: usize, seed: u64) -> PairSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut set = PairSet {
        patches: Vec::new(),
        patch_info: Vec::new(),
        pairs: Vec::new(),
        meta: serde_json::json!({"made_by": "sonarmatch-nets tests"}),
    };
    for i in 0..pairs {
        let label = i % 2 == 0;
        let a = set.patches.len() as u32;
        set.patches.push(patch(&mut rng, true));
        set.patches.push(patch(&mut rng, label));
        for object in [true, label] {
            set.patch_info.push(PatchInfo {
                source: format!("synthetic-{i}"),
                class: object.then(|| "square".to_string()),
                bbox: None,
                box_index: None,
            });
        }
        set.pairs.push(Pair {
            a,
            b: a + 1,
            label,
            kind: if label {
                PairKind::ObjObjPos
            } else {
                PairKind::ObjBgNeg
            },
        });
    }
    set
}

/// burn's backend RNG (initial weights, dropout masks) is one per process, and training
/// re-seeds it at every epoch: two trainings in parallel test threads would draw from and
/// re-seed each other's stream, so neither would be reproducible. One training at a time.
static BACKEND_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_training_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    // A test that panicked while holding the lock leaves the RNG no worse than re-seeded.
    BACKEND_RNG.lock().unwrap_or_else(|e| e.into_inner())
}

/// A fresh folder, removed when the guard drops (a failing test leaves nothing either).
fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("sm-nets-it-{name}-"))
        .tempdir()
        .unwrap()
}

/// The small two-epoch task of the repeatability tests: 48 training and 32 validation
/// pairs, two-chan-score.
fn two_epoch_task() -> (PairSet, PairSet, TrainingConfig) {
    std::env::set_var("SONARMATCH_NO_PROGRESS", "1");
    let train_set = pair_set(48, 5);
    let val_set = pair_set(32, 6);
    let config = config(Architecture::TwoChanScore, &train_set, &val_set).with_epochs(2);
    (train_set, val_set, config)
}

/// A fresh training run into `dir`, with the default options.
fn train_into(
    config: &TrainingConfig,
    train_set: &PairSet,
    val_set: &PairSet,
    dir: &Path,
) -> TrainingSummary {
    train(
        config,
        train_set,
        val_set,
        dir,
        &TrainOptions::default(),
        &Silent,
    )
    .unwrap()
}

/// The first epoch of a run into `dir`, then a stop: a simulated kill, its checkpoint left.
fn train_one_epoch(
    config: &TrainingConfig,
    train_set: &PairSet,
    val_set: &PairSet,
    dir: &Path,
) -> TrainingSummary {
    let first = TrainOptions {
        stop_after: Some(1),
        ..TrainOptions::default()
    };
    train(config, train_set, val_set, dir, &first, &Silent).unwrap()
}

/// The run in `dir` continued from its last checkpoint (`train --resume`).
fn resume(
    config: &TrainingConfig,
    train_set: &PairSet,
    val_set: &PairSet,
    dir: &Path,
) -> sonarmatch_nets::Result<TrainingSummary> {
    let options = TrainOptions {
        resume: true,
        ..TrainOptions::default()
    };
    train(config, train_set, val_set, dir, &options, &Silent)
}

/// Two runs took the same training steps: the same training loss and accuracy every epoch.
fn assert_same_training_steps(a: &TrainingSummary, b: &TrainingSummary) {
    assert_eq!(a.history.len(), b.history.len());
    for (a, b) in a.history.iter().zip(&b.history) {
        assert_eq!(
            (a.train_loss, a.train_accuracy),
            (b.train_loss, b.train_accuracy)
        );
    }
}

/// Each epoch's training loss.
fn train_losses(summary: &TrainingSummary) -> Vec<f64> {
    summary.history.iter().map(|r| r.train_loss).collect()
}

/// A training run into a fresh temporary directory, removed afterwards.
fn train_and_discard(
    config: &TrainingConfig,
    train_set: &PairSet,
    val_set: &PairSet,
    name: &str,
) -> TrainingSummary {
    let dir = temp_dir(name);
    train_into(config, train_set, val_set, dir.path())
}

fn config(architecture: Architecture, train: &PairSet, val: &PairSet) -> TrainingConfig {
    let data = DataConfig::new(
        "synthetic-train".into(),
        "synthetic-val".into(),
        train.len(),
        val.len(),
    );
    TrainingConfig::paper(ModelConfig::new(architecture), data)
        .with_batch_size(32)
        .with_epochs(3)
        .with_seed(3)
}

fn val_scores(matcher: &Matcher, val: &PairSet) -> Vec<f32> {
    let pairs: Vec<_> = (0..val.len()).map(|i| val.patches_of(i)).collect();
    matcher.score_batch(&pairs).unwrap()
}

#[test]
fn learns_saves_loads_and_scores_the_same() {
    let _serial = one_training_at_a_time();
    std::env::set_var("SONARMATCH_NO_PROGRESS", "1");
    let train_set = pair_set(400, 1);
    let val_set = pair_set(100, 2);
    let dir = temp_dir("learn");
    let dir = dir.path();
    let config = config(Architecture::TwoChanClass, &train_set, &val_set);
    let summary = train(
        &config,
        &train_set,
        &val_set,
        dir,
        &TrainOptions::default(),
        &Silent,
    )
    .unwrap();
    assert!(
        summary.best_val_auc > 0.9,
        "val AUC {} after {:?}",
        summary.best_val_auc,
        summary.history
    );
    // Every pair was also used swapped: 400 pairs give 800 training items an epoch.
    assert!(summary.history.iter().all(|r| r.train_items == 800));
    for file in [
        "config.json",
        "model.bpk",
        "log.csv",
        "loss.png",
        "checkpoint/state.json",
    ] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let log = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + summary.history.len());

    // The selected weights, loaded back, give the AUC training measured for them.
    let matcher = Matcher::load(dir).unwrap();
    assert_eq!(matcher.name(), "two-chan-class");
    let scores = val_scores(&matcher, &val_set);
    let labels: Vec<bool> = val_set.pairs.iter().map(|p| p.label).collect();
    let auc = metrics::auc(&scores, &labels).unwrap();
    assert!(
        (auc - summary.best_val_auc).abs() < 1e-9,
        "{auc} vs {}",
        summary.best_val_auc
    );
    // Loading again gives the same scores; one pair alone scores as in a batch.
    let again = val_scores(&Matcher::load(dir).unwrap(), &val_set);
    assert_eq!(scores, again);
    let (a, b) = val_set.patches_of(0);
    assert!((matcher.score(a, b).unwrap() - scores[0]).abs() < 1e-5);

    // A second run into the same directory is refused without --resume.
    let err = train(
        &config,
        &train_set,
        &val_set,
        dir,
        &TrainOptions::default(),
        &Silent,
    )
    .unwrap_err();
    assert!(err.to_string().contains("--resume"), "{err}");
}

#[test]
fn resume_continues_from_the_checkpoint() {
    let _serial = one_training_at_a_time();
    let (train_set, val_set, config) = two_epoch_task();

    let uninterrupted = train_and_discard(&config, &train_set, &val_set, "whole");

    // A "kill" after epoch 1: the call stops there, leaving its checkpoint.
    let cut = temp_dir("cut");
    let cut = cut.path();
    let part = train_one_epoch(&config, &train_set, &val_set, cut);
    assert_eq!(part.history.len(), 1);
    let resumed = resume(&config, &train_set, &val_set, cut).unwrap();
    assert_eq!(resumed.first_epoch, 2);
    assert_eq!(resumed.history.len(), 2);
    assert_eq!(resumed.history[0], part.history[0]);
    // Epoch 2 continues from epoch 1's weights and Adam state with epoch 2's shuffle and
    // dropout seed, so it reproduces the uninterrupted run exactly (same thread count).
    let (a, b) = (&resumed.history[1], &uninterrupted.history[1]);
    assert_eq!(
        (a.train_loss, a.train_accuracy, a.val_loss, a.val_auc),
        (b.train_loss, b.train_accuracy, b.val_loss, b.val_auc)
    );
    assert_eq!(resumed.best_epoch, uninterrupted.best_epoch);
    // Only the last checkpoint is kept: its state, weights, Adam state and best weights,
    // which model.bpk is a copy of (made after the state's commit).
    let mut kept: Vec<String> = std::fs::read_dir(cut.join("checkpoint"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    kept.sort();
    let best = format!("best-{:03}.bpk", resumed.best_epoch);
    let mut expected = vec![
        best.clone(),
        "model-002.bpk".to_string(),
        "optimizer-002.bpk".to_string(),
        "state.json".to_string(),
    ];
    expected.sort();
    assert_eq!(kept, expected);
    assert_eq!(
        std::fs::read(cut.join("model.bpk")).unwrap(),
        std::fs::read(cut.join("checkpoint").join(&best)).unwrap()
    );

    // A kill after the last commit but before log.csv was written: resuming a run with no
    // epoch left re-derives log.csv (and model.bpk) from the committed state.
    std::fs::write(cut.join("log.csv"), "stale").unwrap();
    std::fs::write(cut.join("model.bpk"), "stale").unwrap();
    let again = resume(&config, &train_set, &val_set, cut).unwrap();
    assert_eq!(again.history, resumed.history);
    let log = std::fs::read_to_string(cut.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 3, "{log}");
    assert_eq!(
        std::fs::read(cut.join("model.bpk")).unwrap(),
        std::fs::read(cut.join("checkpoint").join(&best)).unwrap()
    );

    // Resuming on other pairs under the same file name is refused (the fingerprint).
    let mut changed = train_set.clone();
    // (The kind follows the label: a pair file whose kinds contradict its labels is refused
    // before any fingerprint is compared.)
    let first = &mut changed.pairs[0];
    first.label = !first.label;
    first.kind = if first.label {
        PairKind::ObjObjPos
    } else {
        PairKind::ObjBgNeg
    };
    let err = resume(&config, &changed, &val_set, cut).unwrap_err();
    assert!(err.to_string().contains("training data changed"), "{err}");

    // Resuming under another seed is refused.
    let other = config.clone().with_seed(99);
    let err = resume(&other, &train_set, &val_set, cut).unwrap_err();
    assert!(err.to_string().contains("/seed"), "{err}");
}

#[test]
fn a_weight_averaged_run_validates_the_average_and_resumes_it_exactly() {
    let _serial = one_training_at_a_time();
    let (train_set, val_set, config) = two_epoch_task();
    let averaged = config.clone().with_weight_average(Some(0.9));
    let plain = train_and_discard(&config, &train_set, &val_set, "avg-plain");
    let whole = train_and_discard(&averaged, &train_set, &val_set, "avg-whole");
    // The same steps (the average never feeds back into training): the training figures
    // agree, while validation scores other weights.
    assert_same_training_steps(&whole, &plain);
    assert_ne!(
        whole.history.iter().map(|r| r.val_loss).collect::<Vec<_>>(),
        plain.history.iter().map(|r| r.val_loss).collect::<Vec<_>>()
    );

    // Killed after epoch 1 and resumed: the average continues from its saved state.
    let cut = temp_dir("avg-cut");
    let cut = cut.path();
    train_one_epoch(&averaged, &train_set, &val_set, cut);
    let state = run_dir::read_state(cut).unwrap().unwrap();
    assert_eq!(state.average_file, "average-001.bpk");
    // Written as format 2, which builds from before the average refuse to resume.
    assert_eq!(run_dir::read_config_json(cut).unwrap()["format_version"], 2);
    // 48 pairs and their swaps in batches of 32: 3 steps an epoch.
    assert_eq!(state.average_updates, 3);
    let resumed = resume(&averaged, &train_set, &val_set, cut).unwrap();
    assert_eq!(resumed.history[1].val_loss, whole.history[1].val_loss);
    assert_eq!(resumed.history[1].val_auc, whole.history[1].val_auc);
    let mut kept: Vec<String> = std::fs::read_dir(cut.join("checkpoint"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    kept.sort();
    assert!(
        kept.contains(&"average-002.bpk".to_string())
            && !kept.contains(&"average-001.bpk".to_string()),
        "{kept:?}"
    );
    // The published weights score as validation did: the average, not the last step.
    let best = resumed.best_epoch - 1;
    let matcher = Matcher::load(cut).unwrap();
    let labels: Vec<bool> = val_set.pairs.iter().map(|p| p.label).collect();
    let auc = metrics::auc(&val_scores(&matcher, &val_set), &labels).unwrap();
    assert!((auc - resumed.history[best].val_auc).abs() < 1e-9);

    // A state that lost its average is refused rather than averaged afresh.
    let state_path = cut.join("checkpoint").join("state.json");
    let committed = std::fs::read(&state_path).unwrap();
    let mut edited: serde_json::Value = serde_json::from_slice(&committed).unwrap();
    edited.as_object_mut().unwrap().remove("average_file");
    edited.as_object_mut().unwrap().remove("average_updates");
    std::fs::write(&state_path, serde_json::to_vec(&edited).unwrap()).unwrap();
    let err = resume(&averaged, &train_set, &val_set, cut).unwrap_err();
    assert!(err.to_string().contains("no average to resume"), "{err}");
    std::fs::write(&state_path, committed).unwrap();

    // Resuming with another decay, or without the average, is refused.
    for other in [
        config.clone().with_weight_average(Some(0.5)),
        config.clone(),
    ] {
        let err = resume(&other, &train_set, &val_set, cut).unwrap_err();
        assert!(err.to_string().contains("/weight_average"), "{err}");
    }
}

#[test]
fn swaps_batched_together_train_every_pair_both_ways_and_resume_only_so() {
    let _serial = one_training_at_a_time();
    std::env::set_var("SONARMATCH_NO_PROGRESS", "1");
    let train_set = pair_set(48, 5);
    let val_set = pair_set(32, 6);
    let apart = config(Architecture::SiameseClass, &train_set, &val_set).with_epochs(1);
    let mut together = apart.clone();
    together.data.swap_batching = SwapBatching::Together;

    let run = train_and_discard(&together, &train_set, &val_set, "together");
    // 48 pairs, each also swapped: 96 items, as apart.
    assert_eq!(run.history[0].train_items, 96);
    // Other batches than apart, so another run (else the setting would do nothing).
    let other = train_and_discard(&apart, &train_set, &val_set, "apart");
    assert_ne!(run.history[0].train_loss, other.history[0].train_loss);

    // A run begun together does not resume apart.
    let dir = temp_dir("together-resume");
    let dir = dir.path();
    train_one_epoch(&together.clone().with_epochs(2), &train_set, &val_set, dir);
    let err = resume(&apart.clone().with_epochs(2), &train_set, &val_set, dir).unwrap_err();
    assert!(err.to_string().contains("/data/swap_batching"), "{err}");

    // Half pairs, half swaps: an odd batch is refused before training, and so is together
    // without swaps.
    let dir = temp_dir("together-refused");
    let refused = |config: &TrainingConfig| {
        let options = TrainOptions::default();
        train(config, &train_set, &val_set, dir.path(), &options, &Silent)
            .unwrap_err()
            .to_string()
    };
    let err = refused(&together.clone().with_batch_size(31));
    assert!(err.contains("even batch size"), "{err}");
    let mut unswapped = together;
    unswapped.data.swap_pairs = false;
    let err = refused(&unswapped);
    assert!(err.contains("needs swapped pairs"), "{err}");
}

fn copy_run(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for f in ["config.json", "model.bpk"] {
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
}

/// Sets `model.KEY` in the run's config.json, as a hand edit would.
fn edit_model_config(dir: &Path, key: &str, value: serde_json::Value) {
    let path = dir.join("config.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    json["model"][key] = value;
    std::fs::write(&path, json.to_string()).unwrap();
}

#[test]
fn bad_run_directories_fail_clearly() {
    let _serial = one_training_at_a_time();
    std::env::set_var("SONARMATCH_NO_PROGRESS", "1");
    let train_set = pair_set(16, 8);
    let val_set = pair_set(8, 9);
    let good = temp_dir("good");
    let good = good.path();
    let config = config(Architecture::SiameseScore, &train_set, &val_set).with_epochs(1);
    train(
        &config,
        &train_set,
        &val_set,
        good,
        &TrainOptions::default(),
        &Silent,
    )
    .unwrap();
    assert_eq!(Matcher::load(good).unwrap().name(), "siamese-score");

    let scratch = temp_dir("missing");
    let missing = scratch.path().join("no-such-run");
    let err = Matcher::load(&missing).unwrap_err().to_string();
    assert!(err.contains("not a directory"), "{err}");

    // config.json of another architecture than its weights.
    let other = temp_dir("other");
    let other = other.path();
    copy_run(good, other);
    let text = std::fs::read_to_string(other.join("config.json")).unwrap();
    std::fs::write(
        other.join("config.json"),
        text.replace("siamese-score", "two-chan-class"),
    )
    .unwrap();
    let err = Matcher::load(other).unwrap_err().to_string();
    assert!(err.contains("holds siamese-score weights"), "{err}");

    // A truncated weights file.
    let cut = temp_dir("truncated");
    let cut = cut.path();
    copy_run(good, cut);
    let bytes = std::fs::read(cut.join("model.bpk")).unwrap();
    std::fs::write(cut.join("model.bpk"), &bytes[..bytes.len() * 2 / 3]).unwrap();
    let err = Matcher::load(cut).unwrap_err().to_string();
    assert!(err.contains("model.bpk"), "{err}");

    // A newer format version.
    let newer = temp_dir("newer");
    let newer = newer.path();
    copy_run(good, newer);
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(newer.join("config.json")).unwrap()).unwrap();
    json["format_version"] = serde_json::json!(run_dir::FORMAT_VERSION + 1);
    std::fs::write(newer.join("config.json"), json.to_string()).unwrap();
    let err = Matcher::load(newer).unwrap_err().to_string();
    assert!(err.contains("newer than this sonarmatch reads"), "{err}");
}

/// The fixed-seed promise on CPU: the same settings give the same run, loss for loss.
#[test]
fn same_seed_gives_the_same_run() {
    let _serial = one_training_at_a_time();
    let (train_set, val_set, config) = two_epoch_task();
    let figures = |i: usize| {
        let run = train_and_discard(&config, &train_set, &val_set, &format!("same-seed-{i}"));
        let learned: Vec<_> = run
            .history
            .iter()
            .map(|h| (h.train_loss, h.train_accuracy, h.val_loss, h.val_auc))
            .collect();
        learned
    };
    let (first, second) = (figures(0), figures(1));
    assert_eq!(first.len(), 2);
    assert_eq!(first, second);
    // A different seed is a different run (else the comparison above proves nothing).
    let other = train_and_discard(&config.clone().with_seed(4), &train_set, &val_set, "other");
    assert_ne!(other.history[0].train_loss, first[0].0);
}

#[test]
fn a_descriptor_run_decides_at_its_validation_distance_once_it_ends() {
    let _serial = one_training_at_a_time();
    std::env::set_var("SONARMATCH_NO_PROGRESS", "1");
    let train_set = pair_set(64, 11);
    let val_set = pair_set(40, 12);
    let config = config(Architecture::SiameseDescriptor, &train_set, &val_set).with_epochs(2);
    let dir = temp_dir("decision");
    let dir = dir.path();
    // Stopped after epoch 1 of 2: no decision yet, the matcher decides at half the margin.
    let part = train_one_epoch(&config, &train_set, &val_set, dir);
    assert_eq!(part.decision, None);
    assert!(!dir.join("decision.json").exists());
    // Resumed to its end: decision.json, and a match probability of one half there.
    let summary = resume(&config, &train_set, &val_set, dir).unwrap();
    let decision = summary.decision.expect("a decision at the run's end");
    assert_eq!(decision.validation_pairs, 40);
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("decision.json")).unwrap()).unwrap();
    assert_eq!(
        saved["decision_distance"].as_f64().unwrap() as f32,
        decision.decision_distance
    );
    let matcher = Matcher::load(dir).unwrap();
    let scores = val_scores(&matcher, &val_set);
    let labels: Vec<bool> = val_set.pairs.iter().map(|p| p.label).collect();
    // The scores' accuracy at one half is the validation accuracy the decision recorded.
    let right = scores
        .iter()
        .zip(&labels)
        .filter(|(&p, &y)| (p > 0.5) == y)
        .count();
    assert_eq!(right as f64 / 40.0, decision.validation_accuracy);
    // Without decision.json (a run of before it) the matcher decides at half the margin:
    // the same ranking, other probabilities unless the decision was half the margin.
    std::fs::remove_file(dir.join("decision.json")).unwrap();
    let before = val_scores(&Matcher::load(dir).unwrap(), &val_set);
    if decision.decision_distance != 0.5 {
        assert_ne!(before, scores);
    }
    assert_eq!(
        metrics::auc(&before, &labels),
        metrics::auc(&scores, &labels)
    );

    // Resumed for a third epoch and stopped before it: the decision of the two-epoch run
    // is gone with the weights it was chosen for, until the run ends again.
    run_dir::write_decision(dir, &decision).unwrap();
    let more = config.clone().with_epochs(3);
    let stopped = TrainOptions {
        resume: true,
        stop_after: Some(0),
        ..TrainOptions::default()
    };
    let part = train(&more, &train_set, &val_set, dir, &stopped, &Silent).unwrap();
    assert_eq!(part.decision, None);
    assert!(!dir.join("decision.json").exists());
    let ended = resume(&more, &train_set, &val_set, dir).unwrap();
    assert!(ended.decision.is_some() && dir.join("decision.json").is_file());
}

#[test]
fn a_collapsed_first_epoch_restarts_from_new_seeds_and_resumes_on_the_last() {
    use sonarmatch_core::progress::{Level, Recorder};
    let _serial = one_training_at_a_time();
    let (train_set, val_set, config) = two_epoch_task();
    // A step this large kills every ReLU in the first batches: each attempt ends its first
    // epoch with every validation pair at one score.
    let config = config.with_learning_rate(50.0).with_collapse_restarts(2);

    let recorder = Recorder::default();
    let whole = temp_dir("collapse-whole");
    let uninterrupted = train(
        &config,
        &train_set,
        &val_set,
        whole.path(),
        &TrainOptions::default(),
        &recorder,
    )
    .unwrap();
    assert_eq!(uninterrupted.restarts, 2);
    assert_eq!(
        uninterrupted.history.len(),
        2,
        "the restarts leave no epochs"
    );
    let warnings: Vec<String> = recorder
        .messages()
        .into_iter()
        .filter(|(level, _)| *level == Level::Warning)
        .map(|(_, text)| text)
        .collect();
    let restarting: Vec<&String> = warnings
        .iter()
        .filter(|w| w.contains("restarting"))
        .collect();
    assert_eq!(restarting.len(), 2, "{warnings:?}");
    assert!(
        restarting[1].contains("restart 2 of at most 2"),
        "{warnings:?}"
    );
    // The third attempt is kept, collapsed, with the warning a run without restarts gets.
    assert!(
        warnings.iter().any(|w| w.contains("seldom recovers")),
        "{warnings:?}"
    );
    let state: serde_json::Value = serde_json::from_slice(
        &std::fs::read(whole.path().join("checkpoint").join("state.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(state["restarts"], 2);

    // Killed after epoch 1, resumed: epoch 2 shuffles from the last restart's seed, as the
    // uninterrupted run did, and trains the same (the losses depend on the batches' order:
    // the dead network's output bias still learns).
    let cut = temp_dir("collapse-cut");
    train_one_epoch(&config, &train_set, &val_set, cut.path());
    let resumed = resume(&config, &train_set, &val_set, cut.path()).unwrap();
    assert_eq!(resumed.first_epoch, 2);
    assert_eq!(resumed.restarts, 2);
    let losses = |s: &TrainingSummary| -> Vec<(f64, f64, f64)> {
        s.history
            .iter()
            .map(|r| (r.train_loss, r.train_accuracy, r.val_loss))
            .collect()
    };
    assert_eq!(losses(&resumed), losses(&uninterrupted));
    // Resuming under another number of restarts is refused (the run's config would lie).
    let other = config.clone().with_collapse_restarts(1);
    let err = resume(&other, &train_set, &val_set, cut.path()).unwrap_err();
    assert!(err.to_string().contains("/collapse_restarts"), "{err}");

    // Without restarts the same run keeps its first attempt, which trains otherwise.
    let kept = temp_dir("collapse-kept");
    let plain = config.clone().with_collapse_restarts(0);
    let summary = train(
        &plain,
        &train_set,
        &val_set,
        kept.path(),
        &TrainOptions::default(),
        &Silent,
    )
    .unwrap();
    assert_eq!(summary.restarts, 0);
    assert_ne!(losses(&summary), losses(&uninterrupted));
}

#[test]
fn a_hard_negative_weight_changes_training_and_resumes_only_unchanged() {
    let _serial = one_training_at_a_time();
    let (mut train_set, val_set, config) = two_epoch_task();
    // Half the non-matches called obj-obj-: the weight acts on them alone.
    for pair in train_set.pairs.iter_mut().filter(|p| !p.label).step_by(2) {
        pair.kind = PairKind::ObjObjNeg;
    }
    let plain = train_and_discard(&config, &train_set, &val_set, "weight-plain");
    let weighted_config = config.clone().with_hard_negative_weight(3.0);
    let weighted = train_and_discard(&weighted_config, &train_set, &val_set, "weight-3");
    assert_ne!(train_losses(&plain), train_losses(&weighted));
    // Weight 1 is the unweighted loss, step for step.
    let one = config.clone().with_hard_negative_weight(1.0);
    assert_eq!(
        train_losses(&plain),
        train_losses(&train_and_discard(&one, &train_set, &val_set, "weight-1"))
    );

    // A run cut after epoch 1 resumes under its own weight only.
    let cut = temp_dir("weight-cut");
    train_one_epoch(&weighted_config, &train_set, &val_set, cut.path());
    let err = resume(&config, &train_set, &val_set, cut.path()).unwrap_err();
    assert!(err.to_string().contains("/hard_negative_weight"), "{err}");
    let resumed = resume(&weighted_config, &train_set, &val_set, cut.path()).unwrap();
    assert_eq!(train_losses(&resumed), train_losses(&weighted));

    // A weight that is not positive is refused before training.
    for bad in [0.0, -1.0, f64::NAN, 1e39, 1e-46] {
        let err = train(
            &config.clone().with_hard_negative_weight(bad),
            &train_set,
            &val_set,
            temp_dir("weight-bad").path(),
            &TrainOptions::default(),
            &Silent,
        )
        .unwrap_err();
        assert!(
            err.to_string()
                .contains("hard-negative weight must be positive"),
            "{err}"
        );
    }
}

/// Cosine decay changes training from the second step on, is recorded in config.json, and
/// a run cut after epoch 1 resumes exactly, but only under its schedule and its length.
#[test]
fn a_cosine_schedule_changes_training_and_resumes_only_at_its_length() {
    let _serial = one_training_at_a_time();
    let (train_set, val_set, config) = two_epoch_task();
    let cosine_config = config.clone().with_lr_schedule(LrSchedule::Cosine);
    let constant = train_and_discard(&config, &train_set, &val_set, "lr-constant");
    let whole = temp_dir("lr-cosine");
    let cosine = train_into(&cosine_config, &train_set, &val_set, whole.path());
    assert_ne!(train_losses(&constant), train_losses(&cosine));
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.path().join("config.json")).unwrap())
            .unwrap();
    assert_eq!(saved["lr_schedule"], "cosine");

    let cut = temp_dir("lr-cut");
    train_one_epoch(&cosine_config, &train_set, &val_set, cut.path());
    let err = resume(&config, &train_set, &val_set, cut.path()).unwrap_err();
    assert!(err.to_string().contains("/lr_schedule"), "{err}");
    let longer = cosine_config.clone().with_epochs(3);
    let err = resume(&longer, &train_set, &val_set, cut.path()).unwrap_err();
    assert!(
        err.to_string().contains("/epochs was 2 and is now 3"),
        "{err}"
    );
    let resumed = resume(&cosine_config, &train_set, &val_set, cut.path()).unwrap();
    assert_eq!(train_losses(&resumed), train_losses(&cosine));

    // Each epoch ends at the schedule's rate of its last step, numbered across epochs:
    // 48 pairs and their swaps in batches of 32 are 3 steps an epoch, 6 in the run.
    let (steps, total) = (3, 6);
    for (run, summary) in [("whole", &cosine), ("resumed", &resumed)] {
        let rates: Vec<f64> = summary
            .history
            .iter()
            .map(|r| r.last_learning_rate.unwrap())
            .collect();
        let expected: Vec<f64> = (1..=2)
            .map(|e| LrSchedule::Cosine.rate(config.learning_rate, e * steps - 1, total))
            .collect();
        assert_eq!(rates, expected, "{run}");
    }
    // By hand: step 2 of 6 is (1 + cos(pi / 3)) / 2 = 3/4 of the rate, step 5 (1 + cos(5 pi
    // / 6)) / 2 = 0.0670 of it.
    let first = cosine.history[0].last_learning_rate.unwrap() / config.learning_rate;
    assert!((first - 0.75).abs() < 1e-12, "{first}");
    let last = cosine.history[1].last_learning_rate.unwrap() / config.learning_rate;
    assert!((last - 0.066_987_298_1).abs() < 1e-9, "{last}");
    assert!(constant
        .history
        .iter()
        .all(|r| r.last_learning_rate == Some(config.learning_rate)));
}

/// Monte Carlo dropout: the same seed gives the same scores, another seed others; the
/// masks really change the passes (the scores differ from the plain network's, and one
/// sample differs from ten); probabilities stay in [0, 1]; a run without dropout and zero
/// samples are refused by name.
#[test]
fn mc_dropout_scores_are_seeded_means_of_passes_with_dropout_on() {
    let _serial = one_training_at_a_time();
    let (train_set, val_set, config) = two_epoch_task();
    let dir = temp_dir("mc-dropout");
    let dir = dir.path();
    train_into(&config, &train_set, &val_set, dir);
    let plain = val_scores(&Matcher::load(dir).unwrap(), &val_set);
    let mc = |samples: usize, seed: u64| {
        let scorer = McDropout::new(Matcher::load(dir).unwrap(), samples, seed).unwrap();
        assert_eq!(scorer.name(), "mc-dropout(two-chan-score)");
        let pairs: Vec<_> = (0..val_set.len()).map(|i| val_set.patches_of(i)).collect();
        scorer.score_batch(&pairs).unwrap()
    };
    let ten = mc(10, 7);
    assert_eq!(ten.len(), plain.len());
    assert!(ten.iter().all(|p| (0.0..=1.0).contains(p)), "{ten:?}");
    assert_eq!(ten, mc(10, 7), "the same seed must give the same scores");
    assert_ne!(ten, mc(10, 8), "another seed must draw other masks");
    assert_ne!(ten, mc(1, 7), "ten passes must not score as one");
    assert!(
        ten.iter().zip(&plain).any(|(m, p)| (m - p).abs() > 1e-4),
        "dropout was not on: {ten:?} against {plain:?}"
    );

    let err = McDropout::new(Matcher::load(dir).unwrap(), 0, 7)
        .unwrap_err()
        .to_string();
    assert!(err.contains("at least one sample"), "{err}");
    let no_dropout = temp_dir("mc-dropout-0");
    let no_dropout = no_dropout.path();
    copy_run(dir, no_dropout);
    edit_model_config(no_dropout, "dropout", serde_json::json!(0.0));
    let err = McDropout::new(Matcher::load(no_dropout).unwrap(), 10, 7)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("trained without dropout") && err.contains("config.json"),
        "{err}"
    );
}

#[test]
fn a_wide_batch_normalised_network_learns_saves_loads_and_refuses_mc_dropout() {
    let _serial = one_training_at_a_time();
    std::env::set_var("SONARMATCH_NO_PROGRESS", "1");
    let train_set = pair_set(400, 1);
    let val_set = pair_set(100, 2);
    let dir = temp_dir("batch-norm");
    let dir = dir.path();
    let mut config = config(Architecture::TwoChanScore, &train_set, &val_set).with_epochs(2);
    config.model.width = 2;
    config.model.batch_norm = true;
    let summary = train_into(&config, &train_set, &val_set, dir);
    // The squares are easy: a network whose normalisation used the wrong statistics at
    // validation (the batch's, or none) would not separate them.
    assert!(summary.best_val_auc > 0.8, "{summary:?}");
    let matcher = Matcher::load(dir).unwrap();
    let scores = val_scores(&matcher, &val_set);
    let labels: Vec<bool> = val_set.pairs.iter().map(|p| p.label).collect();
    let auc = metrics::auc(&scores, &labels).unwrap();
    assert!(
        (auc - summary.best_val_auc).abs() < 1e-3,
        "{auc} {summary:?}"
    );
    // Scoring is inference: the running statistics, not the batch's, so a pair's score
    // does not depend on the pairs scored with it.
    let three: Vec<_> = (0..3).map(|i| val_set.patches_of(i)).collect();
    let alone = matcher.score_batch(&three).unwrap();
    for (a, s) in alone.iter().zip(&scores) {
        assert!((a - s).abs() < 1e-5, "{alone:?} against {:?}", &scores[..3]);
    }

    let err = McDropout::new(Matcher::load(dir).unwrap(), 10, 7)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains("normalises batches"), "{err}");

    let edited = temp_dir("width-edited");
    let edited = edited.path();
    copy_run(dir, edited);
    edit_model_config(edited, "width", serde_json::json!(1_000_000));
    let err = Matcher::load(edited).err().map(|e| e.to_string());
    let err = err.unwrap_or_default();
    assert!(
        err.contains("model.width 1000000") && err.contains("config.json"),
        "{err}"
    );
    // Edited to say it has no normalisation: its normalisation's tensors have no place in
    // the network described, so it is refused rather than scored without them.
    edit_model_config(edited, "width", serde_json::json!(2));
    edit_model_config(edited, "batch_norm", serde_json::json!(false));
    let err = Matcher::load(edited).err().map(|e| e.to_string());
    let err = err.unwrap_or_default();
    assert!(err.contains("unused") && err.contains("model.bpk"), "{err}");
}

#[test]
fn recomputed_normalisation_statistics_change_validation_only_and_resume_exactly() {
    let _serial = one_training_at_a_time();
    let (train_set, val_set, config) = two_epoch_task();
    let mut running = config.clone().with_weight_average(Some(0.9));
    running.model.batch_norm = true;
    let recomputed = running
        .clone()
        .with_norm_statistics(NormStatistics::Recomputed);
    let plain = train_and_discard(&running, &train_set, &val_set, "bn-running");
    let whole = train_and_discard(&recomputed, &train_set, &val_set, "bn-recomputed");
    // The same steps (the statistics are recomputed for validation and the published
    // weights, never fed back into training), other validation figures.
    assert_same_training_steps(&whole, &plain);
    for (r, p) in whole.history.iter().zip(&plain.history) {
        assert_ne!(r.val_loss, p.val_loss);
    }

    // Killed after epoch 1 and resumed: the same second epoch as unstopped.
    let cut = temp_dir("bn-recomputed-cut");
    let cut = cut.path();
    train_one_epoch(&recomputed, &train_set, &val_set, cut);
    assert_eq!(
        run_dir::read_config_json(cut).unwrap()["norm_statistics"],
        "recomputed"
    );
    let resumed = resume(&recomputed, &train_set, &val_set, cut).unwrap();
    assert_eq!(resumed.history[1].val_loss, whole.history[1].val_loss);
    assert_eq!(resumed.history[1].val_auc, whole.history[1].val_auc);
    // The published weights carry the recomputed statistics: they score as validation did,
    // probabilities and all (the loss, not only the ranking).
    let best = resumed.best_epoch - 1;
    let matcher = Matcher::load(cut).unwrap();
    let labels: Vec<bool> = val_set.pairs.iter().map(|p| p.label).collect();
    let scores = val_scores(&matcher, &val_set);
    let auc = metrics::auc(&scores, &labels).unwrap();
    assert!((auc - resumed.history[best].val_auc).abs() < 1e-9);
    let loss = metrics::log_loss(&scores, &labels);
    assert!(
        (loss - resumed.history[best].val_loss).abs() < 1e-5,
        "{loss} {:?}",
        resumed.history[best]
    );
    // They were gathered under the kept (averaged) weights: gathered again under
    // model.bpk's weights from the same epoch's items, they change no score.
    let device = burn::prelude::Device::flex();
    let kept = run_dir::load_weights(
        recomputed.model.init(&device),
        &cut.join(run_dir::WEIGHTS_FILE),
    )
    .unwrap();
    let batcher = PairBatcher::new(device.clone());
    let mut stats = BatchStatistics::default();
    // Seed 3, no restart; every item of the epoch (96 of them, under the 8,192 read).
    for items in epoch_batches(train_set.len(), true, false, 32, 3, best) {
        let batch = batcher.batch(&pair_items(&train_set, &items));
        kept.add_batch_statistics(batch.a, batch.b, &mut stats)
            .unwrap();
    }
    let before = predict(&kept, &val_set, 32, &device);
    let again = kept.with_batch_statistics(&stats).unwrap();
    for (b, a) in before.iter().zip(predict(&again, &val_set, 32, &device)) {
        assert!((b - a).abs() < 1e-5, "{b} {a}");
    }
    // Resuming with burn's running statistics instead is refused.
    let err = resume(&running, &train_set, &val_set, cut).unwrap_err();
    assert!(err.to_string().contains("/norm_statistics"), "{err}");

    // A network without normalisation has no statistics to recompute.
    let bare = config.with_norm_statistics(NormStatistics::Recomputed);
    let dir = temp_dir("bn-none");
    let err = train(
        &bare,
        &train_set,
        &val_set,
        dir.path(),
        &TrainOptions::default(),
        &Silent,
    )
    .unwrap_err();
    assert!(err.to_string().contains("no batch normalisation"), "{err}");
}
