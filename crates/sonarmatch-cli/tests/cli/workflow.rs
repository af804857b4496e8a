//! `train`, `baseline train`, `score` and `evaluate` together at tiny budgets: every
//! family fits into a run directory that the others load, and the registry's names are
//! what `--help` lists and a typo is answered with.

use crate::common::{first_epoch, json, sonarmatch, Fixture};
use predicates::prelude::*;

/// `sonarmatch score --model MODEL` on the fixture's test pairs: the CSV's header checked,
/// its scores in pair order.
fn test_scores(fx: &Fixture, model: &std::ffi::OsStr) -> Vec<f64> {
    let csv = fx.path("scores.csv");
    sonarmatch()
        .args(["score", "--model"])
        .arg(model)
        .arg("--pairs")
        .arg(fx.side("test"))
        .arg("--out")
        .arg(&csv)
        .assert()
        .success();
    let mut reader = csv::Reader::from_path(&csv).unwrap();
    assert_eq!(
        reader.headers().unwrap().iter().collect::<Vec<_>>(),
        ["scorer", "index", "label", "kind", "score"]
    );
    reader
        .records()
        .map(|r| r.unwrap()[4].parse().unwrap())
        .collect()
}

/// Sets `pointer` (which must exist) to `value` in `run`'s config.json, as a user editing
/// the file by hand would.
fn set_in_config(run: &std::path::Path, pointer: &str, value: &str) {
    let path = run.join("config.json");
    let mut config = json(&path);
    *config
        .pointer_mut(pointer)
        .unwrap_or_else(|| panic!("{}: no {pointer}", path.display())) = value.into();
    std::fs::write(&path, config.to_string()).unwrap();
}

/// `sonarmatch evaluate --scorer PREFIX RUN` on the fixture's test pairs.
fn evaluate_with_prefix(
    fx: &Fixture,
    prefix: &str,
    run: &std::path::Path,
) -> assert_cmd::assert::Assert {
    let mut spec = std::ffi::OsString::from(prefix);
    spec.push(run);
    fx.evaluate(&spec).assert()
}

#[test]
fn train_score_and_evaluate_a_network() {
    let fx = Fixture::new(40);
    let run = fx.path("run");
    fx.train(
        &[
            "--model",
            "two-chan-score",
            "--epochs",
            "1",
            "--batch",
            "64",
        ],
        &run,
    )
    .assert()
    .success()
    .stdout(predicate::str::contains("best epoch 1 of 1"));
    let config = json(&run.join("config.json"));
    assert_eq!(config["scorer_kind"], "network");
    assert_eq!(config["model"]["architecture"], "two-chan-score");
    assert!(run.join("loss.png").is_file() && run.join("log.csv").is_file());

    let scores = test_scores(&fx, run.as_os_str());
    assert!(!scores.is_empty() && scores.iter().all(|s| (0.0..=1.0).contains(s)));

    // The same scores give the same AUC through `evaluate`.
    let out = fx.path("eval.json");
    fx.evaluate(&run).arg("--json").arg(&out).assert().success();
    assert_eq!(json(&out)["pairs"].as_u64().unwrap() as usize, scores.len());
}

/// Copies the files of run directory `from` (and its checkpoint folder) into `to`.
fn copy_run(from: &std::path::Path, to: &std::path::Path) {
    for entry in walk(from) {
        let target = to.join(entry.strip_prefix(from).unwrap());
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        std::fs::copy(&entry, &target).unwrap();
    }
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(walk(&path));
        } else {
            files.push(path);
        }
    }
    files
}

#[test]
fn the_best_preset_trains_two_chan_class_with_recomputed_batch_statistics() {
    let fx = Fixture::small(40);
    let run = fx.path("best");
    fx.train(&["--model", "best", "--batch", "64"], &run)
        .assert()
        .success()
        .stdout(predicate::str::contains("best epoch 1 of 1"));
    let config = json(&run.join("config.json"));
    assert_eq!(config["model"]["architecture"], "two-chan-class");
    assert_eq!(config["model"]["batch_norm"], true);
    assert_eq!(config["norm_statistics"], "recomputed");
    assert_eq!(config["epochs"], 1);
    assert_eq!(config["weight_average"], 0.998);
    assert_eq!(config["lr_schedule"], "cosine");
    assert_eq!(config["test_views"], "mirrored");
    assert_eq!(config["batch_size"], 64);
    // --batch-norm given as well changes nothing; --norm-statistics replaces the preset's.
    let running = fx.path("best-running");
    fx.train(
        &[
            "--model",
            "best",
            "--batch",
            "64",
            "--batch-norm",
            "--norm-statistics",
            "running",
        ],
        &running,
    )
    .assert()
    .success();
    let config = json(&running.join("config.json"));
    assert_eq!(config["model"]["batch_norm"], true);
    assert_eq!(config["norm_statistics"], "running");

    // A record that says what is not so is refused by name wherever the run is loaded:
    // statistics that are no choice, or recomputed ones on a network without
    // normalisation, and an architecture that is none.
    let edited = fx.path("edited");
    copy_run(&run, &edited);
    let original = json(&run.join("config.json"));
    for (pointer, value, message) in [
        (
            "/norm_statistics",
            serde_json::json!("bogus"),
            "malformed \"norm_statistics\"",
        ),
        (
            "/model/batch_norm",
            serde_json::json!(false),
            "norm_statistics \"recomputed\" on a network without batch normalisation",
        ),
        (
            "/model/architecture",
            serde_json::json!("bogus"),
            "unknown network \"bogus\"",
        ),
    ] {
        let mut config = original.clone();
        *config.pointer_mut(pointer).unwrap() = value;
        std::fs::write(edited.join("config.json"), config.to_string()).unwrap();
        fx.evaluate(&edited)
            .assert()
            .failure()
            .stderr(predicate::str::contains("config.json"))
            .stderr(predicate::str::contains(message));
    }
}

#[test]
fn the_descriptor_preset_trains_its_recipe_and_its_run_scores_mirrored() {
    let fx = Fixture::small(40);
    let run = fx.path("best-descriptor");
    fx.train(&["--model", "best-descriptor", "--batch", "64"], &run)
        .assert()
        .success()
        .stdout(predicate::str::contains("best epoch 1 of 1"));
    let config = json(&run.join("config.json"));
    assert_eq!(config["model"]["architecture"], "siamese-descriptor");
    assert_eq!(config["model"]["batch_norm"], false);
    assert_eq!(config["epochs"], 1);
    assert_eq!(config["weight_average"], 0.998);
    assert_eq!(config["lr_schedule"], "cosine");
    assert_eq!(config["test_views"], "mirrored");
    // An option given with the preset changes its setting.
    assert_eq!(config["batch_size"], 64);

    // The same weights recorded as plain (as a run saved before the setting reads) and
    // named with `mirrored:` score every pair as the preset's run does.
    let plain = fx.path("plain");
    copy_run(&run, &plain);
    let mut edited = config.clone();
    edited.as_object_mut().unwrap().remove("test_views");
    std::fs::write(plain.join("config.json"), edited.to_string()).unwrap();
    let best = test_scores(&fx, run.as_os_str());
    let as_given = test_scores(&fx, plain.as_os_str());
    let mut spec = std::ffi::OsString::from("mirrored:");
    spec.push(&plain);
    assert_eq!(best, test_scores(&fx, &spec));
    assert_ne!(best, as_given, "mirroring changed no score");

    // Its descriptors are each patch's and its mirror image's.
    let desc = fx.path("best.desc");
    sonarmatch()
        .args(["embed", "--model"])
        .arg(&run)
        .arg("--pairs")
        .arg(fx.side("test"))
        .arg("--out")
        .arg(&desc)
        .assert()
        .success();
    let retrieval = fx.path("retrieval.json");
    sonarmatch()
        .args(["evaluate", "--descriptors"])
        .arg(&desc)
        .arg("--json")
        .arg(&retrieval)
        .assert()
        .success();
    assert_eq!(
        json(&retrieval)["model"]["name"],
        "mirrored(siamese-descriptor)"
    );

    // Mirroring the preset's run once more is refused, by name.
    evaluate_with_prefix(&fx, "mirrored:", &run)
        .failure()
        .stderr(predicate::str::contains(
            "already scores (and a siamese run describes) mirrored",
        ));
    // A test_views that names no view is an error naming config.json.
    edited["test_views"] = "sideways".into();
    std::fs::write(plain.join("config.json"), edited.to_string()).unwrap();
    fx.evaluate(&plain)
        .assert()
        .failure()
        .stderr(predicate::str::contains("config.json"))
        .stderr(predicate::str::contains("malformed \"test_views\""));
}

#[test]
fn a_run_recorded_in_four_views_scores_as_the_spec_does_and_refuses_them_twice() {
    let fx = Fixture::small(40);
    let run = fx.path("four");
    let train = |model: &str, out: &std::path::Path| {
        fx.train(&["--model", model, "--epochs", "1", "--batch", "64"], out)
            .args(["--test-views", "mirrored-both-orders"])
            .assert()
    };
    train("two-chan-class", &run)
        .success()
        .stdout(predicate::str::contains(
            "mirrored and in both orders as well",
        ));
    let config = json(&run.join("config.json"));
    assert_eq!(config["test_views"], "mirrored-both-orders");

    // The same weights recorded as plain, named with the two prefixes, score alike.
    let plain = fx.path("plain");
    copy_run(&run, &plain);
    let mut edited = config.clone();
    edited.as_object_mut().unwrap().remove("test_views");
    std::fs::write(plain.join("config.json"), edited.to_string()).unwrap();
    let four = test_scores(&fx, run.as_os_str());
    let mut spec = std::ffi::OsString::from("mirrored:both-orders:");
    spec.push(&plain);
    assert_eq!(four, test_scores(&fx, &spec));
    let mut mirrored_only = std::ffi::OsString::from("mirrored:");
    mirrored_only.push(&plain);
    assert_ne!(
        four,
        test_scores(&fx, &mirrored_only),
        "both orders changed no score"
    );

    // Either view once more is refused, naming the recorded views and what it repeats.
    for (prefix, what) in [
        (
            "mirrored:",
            "already scores (and a siamese run describes) mirrored",
        ),
        ("both-orders:", "already scores in both orders"),
    ] {
        evaluate_with_prefix(&fx, prefix, &run)
            .failure()
            .stderr(predicate::str::contains(what))
            .stderr(predicate::str::contains(
                "\"test_views\": \"mirrored-both-orders\"",
            ));
    }
    // Both orders before a run recorded as mirrored only is allowed and gives the same four
    // views, averaged in the other order (so to rounding).
    let mirrored = fx.path("mirrored");
    copy_run(&run, &mirrored);
    edited["test_views"] = "mirrored".into();
    std::fs::write(mirrored.join("config.json"), edited.to_string()).unwrap();
    let mut spec = std::ffi::OsString::from("both-orders:");
    spec.push(&mirrored);
    let other_order = test_scores(&fx, &spec);
    assert_eq!(four.len(), other_order.len());
    for (x, y) in four.iter().zip(&other_order) {
        assert!((x - y).abs() < 1e-6, "{x} against {y}");
    }
    // Monte Carlo dropout over the four recorded views: seeded (the same scores twice),
    // with its dropout on (not the plain four views' scores); a view the run records
    // already is refused before it too.
    let mut mc = std::ffi::OsString::from("mc-dropout:");
    mc.push(&run);
    let mc_scores = test_scores(&fx, &mc);
    assert_eq!(mc_scores, test_scores(&fx, &mc));
    assert_eq!(mc_scores.len(), four.len());
    assert_ne!(mc_scores, four, "dropout changed no score");
    // The recorded views are applied around it, as the two prefixes before it do.
    let mut spelled = std::ffi::OsString::from("mirrored:both-orders:mc-dropout:");
    spelled.push(&plain);
    assert_eq!(mc_scores, test_scores(&fx, &spelled));
    evaluate_with_prefix(&fx, "mirrored:mc-dropout:", &run)
        .failure()
        .stderr(predicate::str::contains(
            "already scores (and a siamese run describes) mirrored",
        ));
    // The descriptor network is the same in both orders: refused before training.
    train("siamese-descriptor", &fx.path("desc"))
        .failure()
        .stderr(predicate::str::contains("same in both orders"));
    assert!(!fx.path("desc").exists());
}

#[test]
fn baseline_train_fits_a_forest_and_tunes_a_keypoint_matcher() {
    let fx = Fixture::new(40);
    for (method, extra) in [("rf-class", vec!["--trees", "3"]), ("orb", vec![])] {
        let run = fx.path(method);
        let report = fx.path(&format!("{method}.json"));
        sonarmatch()
            .args(["baseline", "train", "--method", method])
            .args(extra)
            .arg("--train")
            .arg(fx.side("train"))
            .arg("--val")
            .arg(fx.side("val"))
            .arg("--out")
            .arg(&run)
            .arg("--test")
            .arg(fx.side("test"))
            .arg("--report")
            .arg(&report)
            .assert()
            .success()
            .stdout(predicate::str::contains("test: AUC"));
        let auc = json(&report)["test_auc"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&auc), "{method}: {auc}");
        // The run directory is a scorer wherever one is taken.
        fx.evaluate(&run)
            .assert()
            .success()
            .stdout(predicate::str::contains(method));
    }
    // Two forests of other seeds as one ensemble: the mean of their scores, wherever a
    // scorer is taken; a keypoint run directory (match counts) is refused by name.
    let second = fx.path("rf-class-2");
    sonarmatch()
        .args([
            "baseline", "train", "--method", "rf-class", "--trees", "3", "--seed", "2",
        ])
        .arg("--train")
        .arg(fx.side("train"))
        .arg("--out")
        .arg(&second)
        .assert()
        .success();
    let scores = |scorer: &str| test_scores(&fx, scorer.as_ref());
    let first = fx.path("rf-class");
    let (a, b) = (first.to_str().unwrap(), second.to_str().unwrap());
    let both = scores(&format!("ensemble:{a},{b}"));
    let (sa, sb) = (scores(a), scores(b));
    assert_eq!(both.len(), sa.len());
    for i in 0..both.len() {
        assert!((both[i] - (sa[i] + sb[i]) / 2.0).abs() < 1e-6, "pair {i}");
    }
    let orb = fx.path("orb");
    sonarmatch()
        .args([
            "evaluate",
            "--scorer",
            &format!("ensemble:{a},{}", orb.display()),
            "--pairs",
        ])
        .arg(fx.side("test"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("another scale").and(predicate::str::contains("orb")));
    // A keypoint matcher cannot be tuned without validation pairs.
    sonarmatch()
        .args(["baseline", "train", "--method", "sift", "--train"])
        .arg(fx.side("train"))
        .arg("--out")
        .arg(fx.path("sift"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("needs validation pairs"));
}

#[test]
fn method_names_come_from_the_registry() {
    let help = sonarmatch().args(["train", "--help"]).output().unwrap();
    let help = String::from_utf8(help.stdout).unwrap();
    // The list may wrap; every network is named in it, in registry order.
    let names = [
        "two-chan-class",
        "two-chan-score",
        "siamese-class",
        "siamese-score",
    ];
    let at: Vec<usize> = names
        .iter()
        .map(|n| help.find(n).unwrap_or(usize::MAX))
        .collect();
    assert!(
        at.windows(2).all(|w| w[0] < w[1] && w[1] != usize::MAX),
        "{help}"
    );
    // Wrapped wherever the option column's width puts the break.
    let flat = help.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(flat.contains("[possible values: two-chan-class"), "{help}");
    // The presets follow the networks.
    assert!(
        flat.contains("siamese-descriptor, best, best-descriptor]"),
        "{help}"
    );
    sonarmatch()
        .args([
            "train",
            "--model",
            "siamese-scroe",
            "--train",
            "a",
            "--val",
            "b",
            "--out",
            "c",
        ])
        .assert()
        .failure()
        .stderr(predicate::str::contains("invalid value 'siamese-scroe'"))
        .stderr(predicate::str::contains("siamese-score"));
    sonarmatch()
        .args([
            "baseline",
            "train",
            "--method",
            "two-chan-class",
            "--train",
            "a",
            "--out",
            "c",
        ])
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "possible values: sift, surf, orb, akaze, rf-score",
        ));
    sonarmatch()
        .args(["reproduce", "--data", "d", "--out", "o", "--device", "tpu"])
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "possible values: cpu, wgpu, ndarray",
        ));
}

#[test]
fn demo_runs_end_to_end_on_a_tiny_budget() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    sonarmatch()
        .args([
            "demo",
            "--frames",
            "40",
            "--epochs",
            "1",
            // 120 pairs of each set: the keypoint matchers' threshold searches, most of
            // this test's time, score each validation pair once a grid point (with 700
            // the test took 2.5 times as long).
            "--max-pairs",
            "120",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success()
        .stderr(predicate::str::contains("synthetic sonar: 40 frames"))
        .stdout(predicate::str::contains("report:"));
    let results = json(&out.join("report/results.json"));
    for m in ["sift", "rf-class", "two-chan-class", "siamese-score"] {
        assert!(results["d"][m]["auc"].is_number(), "{m}");
    }
    // The networks' ensemble is a row of both splits, and its record names all five runs.
    for split in ["d", "s"] {
        assert!(
            results[split]["network-ensemble"]["auc"].is_number(),
            "{split}"
        );
    }
    let ensemble = json(&out.join("report/steps/network-ensemble.json"));
    assert_eq!(ensemble["details"]["members"].as_array().unwrap().len(), 5);
    // A first epoch that collapses starts again, at most twice, and the report says so.
    let step = json(&out.join("report/steps/two-chan-class.json"));
    assert_eq!(step["budget"]["collapse_restarts"], 2);
    // The demo trains with He weights in the siamese classifiers (BENCHMARKS.md), and its
    // report says so.
    let step = json(&out.join("report/steps/siamese-class.json"));
    assert_eq!(step["budget"]["init"], "siamese-he");
    // And it batches the siamese classifiers' swapped pairs with their pairs.
    assert_eq!(step["budget"]["swap_batching"], "siamese-together");
    // Without dropout, and with the obj-obj- pairs weighing 1.5, in every network.
    for network in ["siamese-class", "two-chan-class"] {
        let step = json(&out.join(format!("report/steps/{network}.json")));
        assert_eq!(step["budget"]["dropout"], 0.0, "{network}");
        assert_eq!(step["budget"]["hard_negative_weight"], 1.5, "{network}");
        let config = json(&out.join(format!("report/work/runs/{network}/config.json")));
        assert_eq!(config["model"]["dropout"], 0.0, "{network}");
        assert_eq!(config["hard_negative_weight"], 1.5, "{network}");
    }
    let report = std::fs::read_to_string(out.join("report/README.md")).unwrap();
    assert!(report.contains("initial weights siamese-he"), "{report}");
    assert!(
        report.contains("starts again from new weights, at most 2 times"),
        "{report}"
    );
    assert!(
        report.contains("swapped pairs batched siamese-together"),
        "{report}"
    );
    assert!(
        report.contains("each obj-obj- training pair weighs 1.5 in the networks' loss; dropout 0 (the paper's 0.5)"),
        "{report}"
    );
}

#[test]
fn watching_test_pairs_logs_their_auc_and_changes_nothing_else() {
    let fx = Fixture::small(40);
    let train = |run: &std::path::Path, watch: bool| {
        let mut cmd = fx.train(
            &[
                "--model",
                "two-chan-class",
                "--epochs",
                "1",
                "--batch",
                "64",
            ],
            run,
        );
        if watch {
            cmd.arg("--watch").arg(fx.side("test"));
        }
        cmd.assert().success()
    };
    let (plain, watched) = (fx.path("plain"), fx.path("watched"));
    train(&plain, false);
    train(&watched, true).stderr(predicate::str::contains("(not used for selection)"));
    let log = std::fs::read_to_string(watched.join("log.csv")).unwrap();
    let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    assert_eq!(header.last(), Some(&"watch_auc"));
    for row in log.lines().skip(1) {
        let auc: f64 = row.rsplit(',').next().unwrap().parse().unwrap();
        assert!((0.0..=1.0).contains(&auc), "{row}");
    }
    assert!(!std::fs::read_to_string(plain.join("log.csv"))
        .unwrap()
        .contains("watch_auc"));
    // A network trained without --lr-schedule keeps the paper's constant rate.
    assert_eq!(json(&plain.join("config.json"))["lr_schedule"], "constant");
    // Watching draws nothing and chooses nothing: the same weights, so the same scores to
    // the last digit (model.bpk's bytes are not compared: its header differs run to run).
    assert_eq!(
        test_scores(&fx, plain.as_os_str()),
        test_scores(&fx, watched.as_os_str())
    );
}

#[test]
fn a_cosine_schedule_is_recorded_overrides_the_preset_and_an_unknown_one_is_named() {
    let fx = Fixture::small(40);
    let train = |run: &std::path::Path, schedule: &str| {
        fx.train(
            &[
                "--model",
                "two-chan-score",
                "--epochs",
                "1",
                "--batch",
                "64",
            ],
            run,
        )
        .args(["--lr-schedule", schedule])
        .assert()
    };
    let run = fx.path("cosine");
    train(&run, "cosine").success();
    assert_eq!(json(&run.join("config.json"))["lr_schedule"], "cosine");
    // Given with the best preset (cosine), the option replaces the preset's schedule.
    let best = fx.path("best-constant");
    fx.train(
        &[
            "--model",
            "best",
            "--batch",
            "64",
            "--lr-schedule",
            "constant",
        ],
        &best,
    )
    .assert()
    .success();
    let config = json(&best.join("config.json"));
    assert_eq!(config["lr_schedule"], "constant");
    assert_eq!(config["weight_average"], 0.998);
    train(&fx.path("step"), "step")
        .failure()
        .stderr(predicate::str::contains(
            "invalid value 'step' for '--lr-schedule",
        ))
        .stderr(predicate::str::contains("cosine"));
    assert!(!fx.path("step").exists());
}

#[test]
fn batch_norm_recomputes_its_statistics_unless_told_and_recomputing_needs_batch_norm() {
    let fx = Fixture::small(40);
    let args = [
        "--model",
        "two-chan-class",
        "--epochs",
        "1",
        "--batch",
        "64",
        "--norm-statistics",
        "recomputed",
    ];
    let run = fx.path("recomputed");
    fx.train(&args, &run).arg("--batch-norm").assert().success();
    let config = json(&run.join("config.json"));
    assert_eq!(config["norm_statistics"], "recomputed");
    assert_eq!(config["model"]["batch_norm"], true);
    // --batch-norm alone recomputes them too; running ones are asked for by name, and a
    // network without normalisation records burn's default.
    for (extra, statistics) in [
        (&["--batch-norm"][..], "recomputed"),
        (
            &["--batch-norm", "--norm-statistics", "running"][..],
            "running",
        ),
        (&[][..], "running"),
    ] {
        let run = fx.path(&format!("stats-{}", extra.len()));
        fx.train(&args[..6], &run).args(extra).assert().success();
        let config = json(&run.join("config.json"));
        assert_eq!(config["norm_statistics"], statistics, "{extra:?}");
    }
    // Without batch normalisation there is nothing to recompute: refused before training,
    // and no run directory is left.
    let bare = fx.path("bare");
    fx.train(&args, &bare)
        .assert()
        .failure()
        .stderr(predicate::str::contains("norm statistics recomputed"))
        .stderr(predicate::str::contains("no batch normalisation"));
    assert!(!bare.exists());
}

#[test]
fn central_surround_trains_scores_and_is_refused_for_a_siamese_network() {
    let fx = Fixture::small(40);
    let args = [
        "--epochs",
        "1",
        "--batch",
        "64",
        "--input",
        "central-surround",
    ];
    let run = fx.path("cs");
    fx.train(&args, &run)
        .args(["--model", "two-chan-score"])
        .assert()
        .success();
    let config = json(&run.join("config.json"));
    assert_eq!(config["model"]["input"], "central-surround");
    // The run loads as what it trained: two streams, scored like any run.
    let report = fx.path("cs.json");
    fx.evaluate(&run)
        .arg("--json")
        .arg(&report)
        .assert()
        .success();
    assert!(json(&report)["auc"].as_f64().is_some());
    // Its config.json edited to the whole input names a network whose weights model.bpk
    // does not hold: refused by name, not scored.
    let saved = std::fs::read(run.join("config.json")).unwrap();
    set_in_config(&run, "/model/input", "whole");
    fx.evaluate(&run)
        .assert()
        .failure()
        .stderr(predicate::str::contains("model.bpk"));
    std::fs::write(run.join("config.json"), saved).unwrap();
    // A siamese branch sees one patch: refused before training, no run directory left.
    fx.refuses_training(
        &args,
        &["--model", "siamese-score"],
        "siamese-cs",
        &["input central-surround", "siamese-score"],
    );
    // So is an edited config.json that says a siamese run reads it.
    let plain = fx.path("siamese");
    fx.train(&args[..4], &plain)
        .args(["--model", "siamese-score"])
        .assert()
        .success();
    set_in_config(&plain, "/model/input", "central-surround");
    fx.evaluate(&plain)
        .assert()
        .failure()
        .stderr(predicate::str::contains("config.json"))
        .stderr(predicate::str::contains("model.input"));
}

#[test]
fn no_swap_trains_each_pair_once_and_refuses_a_swap_batching() {
    let fx = Fixture::small(40);
    let args = [
        "--model",
        "siamese-descriptor",
        "--epochs",
        "1",
        "--batch",
        "64",
    ];
    let items = |run: &std::path::Path| -> (u64, u64) {
        let config = json(&run.join("config.json"));
        (
            config["data"]["train_pairs"].as_u64().unwrap(),
            first_epoch(run, "train_items"),
        )
    };
    let swapped = fx.path("swapped");
    fx.train(&args, &swapped).assert().success();
    let (pairs, seen) = items(&swapped);
    assert_eq!(seen, 2 * pairs);
    let once = fx.path("once");
    fx.train(&args, &once).arg("--no-swap").assert().success();
    assert_eq!(json(&once.join("config.json"))["data"]["swap_pairs"], false);
    assert_eq!(items(&once), (pairs, pairs));
    // The last of --no-swap and --swap wins.
    let again = fx.path("again");
    fx.train(&args, &again)
        .args(["--no-swap", "--swap"])
        .assert()
        .success();
    assert_eq!(items(&again), (pairs, 2 * pairs));
    // Without swapped copies there is nothing to batch together.
    fx.refuses_training(
        &args,
        &["--no-swap", "--swap-batching", "together"],
        "together",
        &["needs swapped pairs"],
    );
}

#[test]
fn the_hinge_loss_trains_the_score_and_class_heads_and_is_refused_for_the_descriptor() {
    let fx = Fixture::small(40);
    let args = ["--epochs", "1", "--batch", "64", "--loss", "hinge"];
    let train_loss = |run: &std::path::Path| -> f64 { first_epoch(run, "train_loss") };
    for model in ["two-chan-score", "siamese-class"] {
        let run = fx.path(model);
        fx.train(&args, &run)
            .args(["--model", model])
            .assert()
            .success();
        assert_eq!(json(&run.join("config.json"))["loss"], "hinge", "{model}");
        // The same run with the paper's loss minimised another function.
        let paper = fx.path(&format!("{model}-paper"));
        fx.train(&args[..4], &paper)
            .args(["--model", model])
            .assert()
            .success();
        assert_ne!(train_loss(&run), train_loss(&paper), "{model}");
        let report = fx.path(&format!("{model}.json"));
        fx.evaluate(&run)
            .arg("--json")
            .arg(&report)
            .assert()
            .success();
        assert!(json(&report)["auc"].as_f64().is_some(), "{model}");
    }
    fx.refuses_training(
        &args,
        &["--model", "siamese-descriptor"],
        "descriptor",
        &["loss hinge", "siamese-descriptor"],
    );
}

#[test]
fn speckle_is_recorded_changes_training_and_is_refused_out_of_range() {
    let fx = Fixture::small(40);
    let args = [
        "--model",
        "two-chan-score",
        "--epochs",
        "1",
        "--batch",
        "64",
    ];
    let plain = fx.path("plain");
    fx.train(&args, &plain).assert().success();
    let speckled = fx.path("speckled");
    fx.train(&args, &speckled)
        .args(["--augment-speckle", "0.2"])
        .assert()
        .success();
    let augment = &json(&speckled.join("config.json"))["data"]["augment"];
    assert!(
        (augment["speckle"].as_f64().unwrap() - 0.2).abs() < 1e-6,
        "{augment}"
    );
    // Without the flag none is recorded (no field, as before the option existed), and
    // the speckled run saw other pixels.
    let plain_augment = &json(&plain.join("config.json"))["data"]["augment"];
    assert!(plain_augment.get("speckle").is_none(), "{plain_augment}");
    assert_ne!(
        first_epoch::<f64>(&speckled, "train_loss"),
        first_epoch::<f64>(&plain, "train_loss")
    );
    fx.refuses_training(
        &args,
        &["--augment-speckle", "0.9"],
        "refused",
        &["speckle must be in (0, 0.5]", "got 0.9"],
    );
}

#[test]
fn diff_product_pair_features_train_a_siamese_classifier_that_ignores_the_order() {
    let fx = Fixture::small(41);
    let args = [
        "--epochs",
        "1",
        "--batch",
        "64",
        "--pair-features",
        "diff-product",
    ];
    let run = fx.path("dp");
    fx.train(&args, &run)
        .args(["--model", "siamese-score"])
        .assert()
        .success();
    let config = json(&run.join("config.json"));
    assert_eq!(config["model"]["pair_features"], "diff-product");
    // Builds from before the setting read up to version 2 and would score it as concat.
    assert_eq!(config["format_version"], 3);
    // Each pair's score averaged with that of (b, a) is its score, pair by pair; the same
    // training with the paper's concatenation is not.
    let both = |run: &std::path::Path| {
        let mut spec = std::ffi::OsString::from("both-orders:");
        spec.push(run);
        spec
    };
    let scores = test_scores(&fx, run.as_os_str());
    assert_eq!(scores, test_scores(&fx, &both(&run)));
    let concat = fx.path("concat");
    fx.train(&args[..4], &concat)
        .args(["--model", "siamese-score"])
        .assert()
        .success();
    assert_ne!(
        test_scores(&fx, concat.as_os_str()),
        test_scores(&fx, &both(&concat))
    );
    // Both orders would score every pair twice for nothing.
    fx.refuses_training(
        &args,
        &[
            "--model",
            "siamese-score",
            "--test-views",
            "mirrored-both-orders",
        ],
        "dp-four-views",
        &["pair features diff-product", "mirrored"],
    );
    // The networks without a pair of branch outputs for FC layers: refused before training.
    for network in ["two-chan-class", "siamese-descriptor"] {
        fx.refuses_training(
            &args,
            &["--model", network],
            &format!("{network}-dp"),
            &["pair features diff-product", network],
        );
    }
    // fc1 has the same shape either way: a config.json edited to the other features is
    // refused by the weights' own tag, in both directions.
    set_in_config(&concat, "/model/pair_features", "diff-product");
    fx.evaluate(&concat)
        .assert()
        .failure()
        .stderr(predicate::str::contains("model.bpk"))
        .stderr(predicate::str::contains("pair features concat"));
    set_in_config(&run, "/model/pair_features", "concat");
    fx.evaluate(&run)
        .assert()
        .failure()
        .stderr(predicate::str::contains("pair features diff-product"));
    // Edited into a two-channel run's config.json, refused at load.
    let plain = fx.path("two-chan");
    fx.train(&args[..4], &plain)
        .args(["--model", "two-chan-class"])
        .assert()
        .success();
    set_in_config(&plain, "/model/pair_features", "diff-product");
    fx.evaluate(&plain)
        .assert()
        .failure()
        .stderr(predicate::str::contains("config.json"))
        .stderr(predicate::str::contains("model.pair_features"));
}

#[test]
fn the_five_stage_tower_trains_two_channel_networks_only() {
    let fx = Fixture::small(40);
    let args = ["--epochs", "1", "--batch", "64", "--stages", "five-3x3"];
    let run = fx.path("deep");
    fx.train(&args, &run)
        .args(["--model", "two-chan-class"])
        .assert()
        .success();
    assert_eq!(
        json(&run.join("config.json"))["model"]["stages"],
        "five-3x3"
    );
    fx.evaluate(&run).assert().success();
    // Its config.json edited to the paper's tower names a network model.bpk does not hold.
    set_in_config(&run, "/model/stages", "four-5x5");
    fx.evaluate(&run)
        .assert()
        .failure()
        .stderr(predicate::str::contains("model.bpk"));
    // A siamese branch keeps the paper's tower: refused before training...
    fx.refuses_training(
        &args,
        &["--model", "siamese-class"],
        "siamese-deep",
        &["stages five-3x3", "siamese-class"],
    );
    // ...and, edited into a siamese run's config.json, at load.
    let plain = fx.path("siamese");
    fx.train(&args[..4], &plain)
        .args(["--model", "siamese-class"])
        .assert()
        .success();
    set_in_config(&plain, "/model/stages", "five-3x3");
    fx.evaluate(&plain)
        .assert()
        .failure()
        .stderr(predicate::str::contains("config.json"))
        .stderr(predicate::str::contains("model.stages"));
}
