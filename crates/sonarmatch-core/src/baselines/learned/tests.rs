//! The four learned baselines end to end on an easy synthetic task: two patch classes
//! (bright left half, bright top half, both with noise); a pair matches when both patches
//! are of the same class.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::pairs::{Pair, PairKind, PatchInfo};
use crate::PATCH_SIZE;

const BRIGHT: u8 = 200;
const NOISE: u8 = 40;

fn noisy_patch(class: usize, rng: &mut ChaCha8Rng) -> Patch {
    let half = PATCH_SIZE / 2;
    let mut px = Vec::with_capacity(PATCH_SIZE * PATCH_SIZE);
    for y in 0..PATCH_SIZE {
        for x in 0..PATCH_SIZE {
            let lit = if class == 0 { x < half } else { y < half };
            let base = if lit { BRIGHT } else { 0 };
            px.push(base.saturating_add(rng.random_range(0..NOISE)));
        }
    }
    Patch::from_pixels(px).unwrap()
}

/// `n` pairs, half matching, over 40 noisy patches of two classes.
fn easy_set(n: usize, seed: u64) -> PairSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let classes: Vec<usize> = (0..40).map(|i| i % 2).collect();
    let patches: Vec<Patch> = classes.iter().map(|&c| noisy_patch(c, &mut rng)).collect();
    let patch_info = classes
        .iter()
        .map(|c| PatchInfo {
            source: "synthetic".into(),
            class: Some(format!("class{c}")),
            bbox: None,
            box_index: None,
        })
        .collect();
    let pairs = (0..n)
        .map(|i| {
            let a = rng.random_range(0..40u32);
            // Even i: a patch of the same class (same parity); odd i: the other class.
            let mut b = rng.random_range(0..20u32) * 2 + (a % 2);
            if i % 2 == 1 {
                b = (b + 1) % 40;
            }
            let label = i % 2 == 0;
            Pair {
                a,
                b,
                label,
                kind: if label {
                    PairKind::ObjObjPos
                } else {
                    PairKind::ObjObjNeg
                },
            }
        })
        .collect();
    PairSet {
        patches,
        patch_info,
        pairs,
        meta: serde_json::json!({"test": "easy"}),
    }
}

fn fast_params() -> LearnedParams {
    LearnedParams {
        // Side 6: 72 features, fewer than the SVM's 200 rows (see `svm::fit_svc`).
        features: FeatureParams { side: 6 },
        forest: ForestParams {
            n_trees: 15,
            ..ForestParams::default()
        },
        svm: SvmParams {
            subset: 200,
            ..SvmParams::default()
        },
        ..LearnedParams::default()
    }
}

fn accuracy(model: &LearnedModel, set: &PairSet) -> f64 {
    let scores = model.score_set(set).unwrap();
    let right = scores
        .iter()
        .zip(&set.pairs)
        .filter(|(s, p)| (**s > model.threshold()) == p.label)
        .count();
    right as f64 / set.len() as f64
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sm-learned-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn every_method_learns_the_easy_task_and_reloads_identically() {
    let train_set = easy_set(300, 1);
    let val_set = easy_set(100, 2);
    let test_set = easy_set(200, 3);
    for method in LearnedMethod::ALL {
        let model = train(method, &fast_params(), &train_set, Some(&val_set), 5).unwrap();
        let acc = accuracy(&model, &test_set);
        assert!(acc > 0.9, "{method}: accuracy {acc}");
        let val_auc = model.info().val_auc.unwrap();
        assert!(val_auc > 0.95, "{method}: validation AUC {val_auc}");

        let dir = temp_dir(method.name());
        model.save(&dir).unwrap();
        let loaded = load(&dir).unwrap();
        assert_eq!(loaded.method(), method);
        assert_eq!(loaded.params(), model.params());
        assert_eq!(
            loaded.score_set(&test_set).unwrap(),
            model.score_set(&test_set).unwrap(),
            "{method}: scores changed through save/load"
        );
        let config: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join(CONFIG_FILE)).unwrap()).unwrap();
        assert_eq!(config["scorer_kind"], SCORER_KIND);
        assert_eq!(config["method"], method.name());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn svm_class_without_validation_calibrates_on_held_out_pairs() {
    let train_set = easy_set(300, 1);
    let model = train(LearnedMethod::SvmClass, &fast_params(), &train_set, None, 5).unwrap();
    // 10% of 300 pairs = 30 held out; the subset of 200 rows is 100 pairs and their swaps.
    assert_eq!(model.info().calibration_pairs, 30);
    assert_eq!(model.info().fitted_rows, 200);
    assert!(accuracy(&model, &easy_set(200, 3)) > 0.9);
}

#[test]
fn training_is_seeded() {
    let train_set = easy_set(200, 1);
    let test_set = easy_set(50, 3);
    let a = train(LearnedMethod::RfClass, &fast_params(), &train_set, None, 9).unwrap();
    let b = train(LearnedMethod::RfClass, &fast_params(), &train_set, None, 9).unwrap();
    assert_eq!(
        a.score_set(&test_set).unwrap(),
        b.score_set(&test_set).unwrap()
    );
}

#[test]
fn blank_patches_get_a_valid_score() {
    let train_set = easy_set(200, 1);
    let blank = Patch::zeros();
    for method in LearnedMethod::ALL {
        let model = train(method, &fast_params(), &train_set, None, 5).unwrap();
        let s = model.score(&blank, &blank).unwrap();
        assert!(s.is_finite(), "{method}: {s}");
        if method == LearnedMethod::RfClass || method == LearnedMethod::SvmClass {
            assert!((0.0..=1.0).contains(&s), "{method}: {s}");
        }
    }
}

#[test]
fn method_names_round_trip() {
    for m in LearnedMethod::ALL {
        assert_eq!(LearnedMethod::from_name(m.name()).unwrap(), m);
    }
    assert!(LearnedMethod::from_name("rf").is_err());
}

#[test]
fn bad_run_directories_give_clear_errors() {
    let train_set = easy_set(100, 1);
    let model = train(LearnedMethod::RfScore, &fast_params(), &train_set, None, 5).unwrap();
    let dir = temp_dir("bad");
    model.save(&dir).unwrap();
    let model_path = dir.join(MODEL_FILE);
    let config_path = dir.join(CONFIG_FILE);
    let good_model = std::fs::read(&model_path).unwrap();
    let good_config = std::fs::read_to_string(&config_path).unwrap();

    // Truncated model file.
    std::fs::write(&model_path, &good_model[..good_model.len() / 2]).unwrap();
    let e = load(&dir).unwrap_err().to_string();
    assert!(e.contains(MODEL_FILE) && e.contains("truncated"), "{e}");
    std::fs::write(&model_path, &good_model).unwrap();

    // Config says another method than the model holds.
    std::fs::write(
        &config_path,
        good_config.replace("\"rf-score\"", "\"rf-class\""),
    )
    .unwrap();
    let e = load(&dir).unwrap_err().to_string();
    assert!(
        e.contains(MODEL_FILE) && e.contains("rf-score model"),
        "{e}"
    );

    // A config naming a model file outside its directory.
    std::fs::write(
        &config_path,
        good_config.replace("\"model.postcard\"", "\"../../V/precious.postcard\""),
    )
    .unwrap();
    let e = load(&dir).unwrap_err().to_string();
    assert!(e.contains(CONFIG_FILE) && e.contains("model_file"), "{e}");

    // A newer format version.
    let newer = good_config.replace(
        &format!("\"format_version\": {FORMAT_VERSION}"),
        &format!("\"format_version\": {}", FORMAT_VERSION + 1),
    );
    assert_ne!(newer, good_config);
    std::fs::write(&config_path, newer).unwrap();
    let e = load(&dir).unwrap_err().to_string();
    assert!(e.contains(CONFIG_FILE) && e.contains("newer"), "{e}");

    // A forest of version 1 (smartcore's trees, another encoding): refused by its version,
    // not by a decoding error about bytes.
    let older = good_config.replace(
        &format!("\"format_version\": {FORMAT_VERSION}"),
        "\"format_version\": 1",
    );
    std::fs::write(&config_path, older).unwrap();
    let e = load(&dir).unwrap_err().to_string();
    assert!(
        e.contains(CONFIG_FILE) && e.contains("smartcore trees") && e.contains("train it again"),
        "{e}"
    );

    // A model whose tree points outside itself: refused on loading, not a panic on scoring.
    std::fs::write(&config_path, &good_config).unwrap();
    let mut body: Body =
        postcard::from_bytes(&std::fs::read(dir.join(MODEL_FILE)).unwrap()).unwrap();
    if let Body::RfScore(forest) = &mut body {
        forest.corrupt_first_branch_for_tests();
    } else {
        panic!("expected an rf-score model");
    }
    std::fs::write(dir.join(MODEL_FILE), postcard::to_stdvec(&body).unwrap()).unwrap();
    let e = load(&dir).unwrap_err().to_string();
    assert!(
        e.contains(MODEL_FILE) && e.contains("points to node"),
        "{e}"
    );

    // Not a learned baseline.
    std::fs::write(&config_path, r#"{"scorer_kind": "network"}"#).unwrap();
    let e = load(&dir).unwrap_err().to_string();
    assert!(e.contains(CONFIG_FILE) && e.contains("network"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_config_that_disagrees_with_its_model_is_refused() {
    let train_set = easy_set(100, 1);
    let test_set = easy_set(20, 3);
    for method in LearnedMethod::ALL {
        let model = train(method, &fast_params(), &train_set, None, 5).unwrap();
        let dir = temp_dir(&format!("agree-{method}"));
        model.save(&dir).unwrap();
        let config_path = dir.join(CONFIG_FILE);
        let good = std::fs::read_to_string(&config_path).unwrap();
        // Side 6 is what the model was fitted on (72 features); 3 gives fewer features (every
        // row would be refused), 12 more (silently wrong).
        for side in [3, 12] {
            let edited = good.replace("\"side\": 6", &format!("\"side\": {side}"));
            assert_ne!(edited, good);
            std::fs::write(&config_path, edited).unwrap();
            let e = load(&dir).unwrap_err().to_string();
            assert!(
                e.contains(CONFIG_FILE)
                    && e.contains(&format!("feature side {side}"))
                    && e.contains("72 features"),
                "{method}: {e}"
            );
        }
        if !method.is_kernel_machine() {
            let edited = good.replace("\"n_trees\": 15", "\"n_trees\": 16");
            assert_ne!(edited, good);
            std::fs::write(&config_path, edited).unwrap();
            let e = load(&dir).unwrap_err().to_string();
            assert!(
                e.contains("16 trees") && e.contains("holds 15"),
                "{method}: {e}"
            );
        }
        std::fs::write(&config_path, &good).unwrap();
        assert!(load(&dir).unwrap().score_set(&test_set).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn invalid_params_are_refused_before_training() {
    let set = easy_set(20, 1);
    let mut p = fast_params();
    p.features.side = 7;
    assert!(train(LearnedMethod::RfClass, &p, &set, None, 1).is_err());
    let mut p = fast_params();
    p.calibration_fraction = 1.0;
    assert!(train(LearnedMethod::SvmClass, &p, &set, None, 1).is_err());
}
