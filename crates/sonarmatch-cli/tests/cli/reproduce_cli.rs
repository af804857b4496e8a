//! `reproduce` end to end on a small synthetic data set: every kind of step, the report,
//! and resuming without redoing finished steps.

use std::path::PathBuf;

use crate::common::{json, sonarmatch, synth};
use predicates::prelude::*;

/// A temporary folder with 40 synthetic frames of `seed` in `data/`, and the path of a
/// report beside them (not created).
fn synthetic_report(seed: u64) -> (tempfile::TempDir, PathBuf, PathBuf) {
    synthetic_report_of(seed, 40)
}

/// [`synthetic_report`] of `frames` frames: 20 give a third of 40's test pairs, so a test
/// that scores its runs many times takes half as long.
fn synthetic_report_of(seed: u64, frames: usize) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let report = tmp.path().join("report");
    synth(&data, frames, seed);
    (tmp, data, report)
}

/// A JSON array of numbers as numbers.
fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// A step that fails after earlier steps of the same run wrote their records: the report
/// is rebuilt from what stands before the error, not left as the run before it wrote it.
#[test]
fn a_failed_step_after_new_records_leaves_a_report_of_them() {
    let (_tmp, data, report) = synthetic_report(6);
    let out = sonarmatch()
        .args([
            "reproduce",
            "--quick",
            "--max-val-pairs",
            "60",
            "--max-test-pairs",
            "100",
        ])
        .args(["--steps", "orb,network-ensemble", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&report)
        .assert()
        .failure();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(
        stderr.contains("report rebuilt from the finished steps, without network-ensemble"),
        "{stderr}"
    );
    assert!(
        stderr.contains("run the pairs step and every network's"),
        "{stderr}"
    );
    let results = json(&report.join("results.json"));
    assert!(results["d"]["orb"]["auc"].is_number(), "{results}");
}

#[test]
fn reproduce_runs_steps_writes_the_report_and_resumes() {
    let (tmp, data, report) = synthetic_report(5);
    let reproduce_on = |data: &std::path::Path, steps: &str| {
        let mut cmd = sonarmatch();
        cmd.args([
            "reproduce",
            "--quick",
            "--epochs",
            "1",
            "--max-train-pairs",
            "400",
        ])
        .args([
            "--max-val-pairs",
            "120",
            "--max-test-pairs",
            "200",
            "--steps",
            steps,
        ])
        .arg("--data")
        .arg(data)
        .arg("--out")
        .arg(&report);
        cmd
    };
    let reproduce = |steps: &str| reproduce_on(&data, steps);
    reproduce("orb,rf-class,two-chan-class")
        .assert()
        .success()
        .stdout(predicate::str::contains("two-chan-class"))
        .stdout(predicate::str::contains("report:"));

    let results = json(&report.join("results.json"));
    for scorer in ["orb", "rf-class", "two-chan-class"] {
        let auc = results["d"][scorer]["auc"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&auc), "{scorer}: AUC {auc}");
        assert!(results["d"][scorer]["per_kind"]["obj-bg-"].is_number());
    }
    assert!(
        results["s"]["two-chan-class"]["auc"].is_number(),
        "networks are evaluated on S too"
    );
    assert!(results["s"].get("orb").is_none());
    let readme = std::fs::read_to_string(report.join("README.md")).unwrap();
    assert!(
        readme.contains("Table 1") && readme.contains("Incomplete"),
        "{readme}"
    );
    assert!(report.join("steps/pairs.json").is_file());
    assert!(report.join("work/pairs/d/train.pairs").is_file());
    assert!(report.join("roc-d-all.png").is_file());

    // The report names its data relative to itself, never by an absolute path.
    assert!(
        readme.contains("- Data: `../data` (relative to this report)"),
        "{readme}"
    );

    // A second run keeps the finished steps, the network's too (its run folder hashes as
    // it did when its figures were measured).
    let out = reproduce("orb,two-chan-class").assert().success();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    for step in ["orb", "two-chan-class"] {
        assert!(
            stderr.lines().any(|l| l.contains(&format!("] {step}: AUC"))
                && l.ends_with("(kept from an earlier run)")),
            "{step}: {stderr}"
        );
    }
    reproduce("nonsense")
        .assert()
        .failure()
        .stderr(predicate::str::contains("invalid value 'nonsense'"))
        // The list comes from the registry, so it names the newest network too.
        .stderr(predicate::str::contains("siamese-descriptor"));

    // Other data: the pairs and every step made from them are redone, never relabelled.
    let other = tmp.path().join("other");
    synth(&other, 40, 6);
    let before = json(&report.join("steps/orb.json"));
    reproduce_on(&other, "orb")
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "pairs: the data set's files changed; redoing it",
        ))
        .stderr(predicate::str::contains(
            "orb: the pair files changed; redoing it",
        ))
        .stderr(predicate::str::contains("rf-class: left out of the report"));
    let after = json(&report.join("steps/orb.json"));
    assert_ne!(before["inputs"], after["inputs"]);
    let results = json(&report.join("results.json"));
    assert!(
        results["d"].get("rf-class").is_none(),
        "a stale step is not reported"
    );
    assert!(results["d"]["orb"]["auc"].is_number());
    // The report tells the stale step (run, on the old pairs) from those never run.
    let readme = std::fs::read_to_string(report.join("README.md")).unwrap();
    let line = readme
        .lines()
        .find(|l| l.starts_with("**Incomplete**"))
        .unwrap_or_default();
    // "**Incomplete**: steps not run yet: a, b; steps out of date (...): c, d. `...`"
    let lists = line.split(". `sonarmatch").next().unwrap_or_default();
    let labels = |kind: &str| -> Vec<String> {
        lists
            .split("; ")
            .find(|part| part.contains(kind))
            .and_then(|part| part.rsplit(": ").next())
            .map(|l| l.split(", ").map(str::to_string).collect())
            .unwrap_or_default()
    };
    let (not_run, out_of_date) = (labels("not run yet"), labels("out of date"));
    for stale in ["rf-class", "two-chan-class"] {
        assert!(
            out_of_date.iter().any(|l| l == stale) && !not_run.iter().any(|l| l == stale),
            "{line}"
        );
    }
    assert!(not_run.iter().any(|l| l == "sift"), "{line}");
}

#[test]
fn seeds_give_each_network_its_spread_the_best_and_the_ensemble() {
    let (tmp, data, report) = synthetic_report(5);
    let reproduce = || {
        let mut cmd = sonarmatch();
        cmd.args(["reproduce", "--quick", "--epochs", "1", "--seeds", "2"])
            .args(["--max-train-pairs", "200", "--max-val-pairs", "100"])
            .args(["--steps", "two-chan-class", "--data"])
            .arg(&data)
            .arg("--out")
            .arg(&report);
        cmd
    };
    reproduce()
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "two-chan-class.seeds: ensemble of the seeds",
        ));
    assert!(report.join("steps/two-chan-class.seeds.json").is_file());
    let other = report.join("work/runs/two-chan-class.seed43");
    assert!(other.join("model.bpk").is_file());

    let results = json(&report.join("results.json"));
    let best = &results["d"]["best"];
    assert_eq!(best["method"], "two-chan-class");
    assert_eq!(best["seeds"], serde_json::json!([42, 43]));
    let per_seed = floats(&best["per_seed"]);
    assert_eq!(per_seed.len(), 2);
    // Table 1's row is the first seed's run.
    assert_eq!(
        per_seed[0],
        results["d"]["two-chan-class"]["auc"].as_f64().unwrap()
    );
    let mean = best["auc"].as_f64().unwrap();
    assert!((mean - (per_seed[0] + per_seed[1]) / 2.0).abs() < 1e-12);
    assert!(results["s"]["best"]["auc"].is_number());
    assert_eq!(
        results["seeds"]["two-chan-class"]["d_auc"],
        best["per_seed"]
    );

    // The ensemble is the mean of both runs' probabilities: `evaluate` with the ensemble
    // scorer of the same two run directories on the same test pairs agrees.
    let check = tmp.path().join("check.json");
    sonarmatch()
        .arg("evaluate")
        .arg("--scorer")
        .arg(format!(
            "ensemble:{},{}",
            report.join("work/runs/two-chan-class").display(),
            other.display()
        ))
        .arg("--pairs")
        .arg(report.join("work/pairs/d/test.pairs"))
        .arg("--json")
        .arg(&check)
        // The report's bootstrap is seeded with the plan's seed.
        .args(["--seed", "42"])
        .assert()
        .success();
    let ensemble = results["d"]["ensemble"]["auc"].as_f64().unwrap();
    let direct = json(&check)["auc"].as_f64().unwrap();
    // The step evaluated every test pair (the set is under the quick budget's cap), as
    // `evaluate` did.
    assert_eq!(
        results["d"]["two-chan-class"]["pairs"],
        json(&check)["pairs"]
    );
    // The step averaged the scores each run's evaluation kept, without scoring again;
    // `evaluate` scored every pair with both runs: the same scores, to the bit.
    assert!(report
        .join("work/scores/two-chan-class.seed43.json")
        .is_file());
    assert_eq!(ensemble, direct);
    // Threshold-dependent figures and the bootstrap interval too, not only the ranking.
    for field in ["accuracy", "fpr95", "auc_ci"] {
        assert_eq!(
            results["d"]["ensemble"][field],
            json(&check)[field],
            "{field}"
        );
    }

    let readme = std::fs::read_to_string(report.join("README.md")).unwrap();
    assert!(
        readme.contains("what one training run is worth"),
        "{readme}"
    );
    assert!(readme.contains("**sonarmatch best**"), "{readme}");
    // Table 1 keeps one row a method: the seeds step is not a scorer of its own, only a
    // line of the steps' times.
    assert!(results["d"].get("two-chan-class.seeds").is_none());
    assert_eq!(
        readme.matches("| two-chan-class.seeds |").count(),
        1,
        "{readme}"
    );

    // Run again: both steps are kept.
    reproduce()
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "two-chan-class.seeds: ensemble of the seeds",
        ))
        .stderr(predicate::str::contains("(kept from an earlier run)"));

    // Without --seeds the seeds record is left out, and said so, naming what redoes it.
    sonarmatch()
        .args(["reproduce", "--quick", "--epochs", "1"])
        .args(["--max-train-pairs", "200", "--max-val-pairs", "100"])
        .args(["--steps", "two-chan-class", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&report)
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "two-chan-class.seeds: left out of the report, it was made with --seeds 2",
        ))
        .stderr(predicate::str::contains(
            "`--steps two-chan-class` redoes it",
        ));
    assert!(json(&report.join("results.json"))["d"]
        .get("best")
        .is_none());
}

#[test]
fn the_presets_train_three_seeds_each_and_are_sonarmatch_best_and_ensemble() {
    let (tmp, data, report) = synthetic_report_of(5, 20);
    let reproduce_steps = |steps: &str| {
        let mut cmd = sonarmatch();
        cmd.args(["reproduce", "--quick", "--steps", steps])
            .args([
                "--descriptor-train-pairs",
                "150",
                "--max-train-pairs",
                "150",
            ])
            .args(["--max-val-pairs", "100"])
            .arg("--data")
            .arg(&data)
            .arg("--out")
            .arg(&report);
        cmd
    };
    let reproduce = || reproduce_steps("best,best-descriptor,best-ensemble");
    let out = reproduce().assert().success();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    for line in [
        "best: ensemble of the seeds: AUC",
        "best-descriptor: ensemble of the seeds: AUC",
        "best-ensemble: ensemble of the presets' runs: AUC",
    ] {
        assert!(stderr.contains(line), "{line}: {stderr}");
    }
    // Not a row of the headline table: the ensemble of the preset's seeds is no method.
    let stdout = String::from_utf8_lossy(&out.get_output().stdout).to_string();
    assert!(!stdout.contains("ensemble("), "{stdout}");
    // The record holds the budget the preset trained with, not the quick budget's.
    let record = json(&report.join("steps/best.json"));
    assert_eq!(record["budget"]["epochs"], 1);
    assert_eq!(record["budget"]["batch_size"], 128);
    assert_eq!(record["budget"]["weight_average"], 0.998);
    assert_eq!(record["budget"]["test_views"], "mirrored");
    assert_eq!(record["budget"]["batch_norm"], true);
    assert_eq!(record["budget"]["norm_statistics"], "recomputed");
    // Three seeds (the plan's and the next two), each trained with the preset's recipe,
    // not the quick budget's (two epochs, batch 32, a constant rate).
    let dirs: Vec<_> = [42, 43, 44]
        .iter()
        .map(|s| report.join(format!("work/runs/best.seed{s}")))
        .collect();
    for dir in &dirs {
        assert!(dir.join("model.bpk").is_file(), "{}", dir.display());
        let config = json(&dir.join("config.json"));
        assert_eq!(config["model"]["architecture"], "two-chan-class");
        assert_eq!(config["model"]["batch_norm"], true);
        assert_eq!(config["norm_statistics"], "recomputed");
        assert_eq!(config["epochs"], 1);
        assert_eq!(config["batch_size"], 128);
        assert_eq!(config["lr_schedule"], "cosine");
        assert_eq!(config["weight_average"], 0.998);
        assert_eq!(config["test_views"], "mirrored");
        assert_eq!(config["data"]["train_pairs"], 150);
    }
    // The partner: the same schedule on siamese-descriptor, its own three seeds.
    let partners: Vec<_> = [42, 43, 44]
        .iter()
        .map(|s| report.join(format!("work/runs/best-descriptor.seed{s}")))
        .collect();
    for dir in &partners {
        let config = json(&dir.join("config.json"));
        assert_eq!(config["model"]["architecture"], "siamese-descriptor");
        assert_eq!(config["model"]["batch_norm"], false);
        assert_eq!(
            (
                &config["epochs"],
                &config["lr_schedule"],
                &config["test_views"]
            ),
            (
                &serde_json::json!(1),
                &serde_json::json!("cosine"),
                &serde_json::json!("mirrored")
            )
        );
    }

    let results = json(&report.join("results.json"));
    let best = &results["d"]["best"];
    assert_eq!(best["method"], "best");
    assert_eq!(best["network"], "two-chan-class");
    assert_eq!(best["seeds"], serde_json::json!([42, 43, 44]));
    assert!(
        best["chosen_by"]
            .as_str()
            .unwrap()
            .contains("optimistic, since their classes chose the recipe"),
        "{best}"
    );
    let per_seed = floats(&best["per_seed"]);
    assert_eq!(per_seed.len(), 3);
    let mean = best["auc"].as_f64().unwrap();
    assert!((mean - per_seed.iter().sum::<f64>() / 3.0).abs() < 1e-12);
    assert!(results["s"]["best"]["auc"].is_number());

    // Each seed's figure is what `evaluate` gives its run on the same test pairs, and
    // "sonarmatch ensemble" that of the ensemble scorer of the six runs of both presets.
    let check = tmp.path().join("check.json");
    let members: Vec<String> = dirs
        .iter()
        .chain(&partners)
        .map(|d| d.display().to_string())
        .collect();
    sonarmatch()
        .arg("evaluate")
        .arg("--scorer")
        .arg(&dirs[1])
        .arg("--scorer")
        .arg(format!("ensemble:{}", members.join(",")))
        .arg("--pairs")
        .arg(report.join("work/pairs/d/test.pairs"))
        .arg("--json")
        .arg(&check)
        .args(["--seed", "42"])
        .assert()
        .success();
    let checked = json(&check);
    assert_eq!(per_seed[1], checked[0]["auc"].as_f64().unwrap());
    assert_eq!(results["d"]["ensemble"]["auc"], checked[1]["auc"]);
    assert_eq!(results["d"]["ensemble"]["members"], 6);
    assert_eq!(results["d"]["ensemble"]["method"], "best-ensemble");

    let readme = std::fs::read_to_string(report.join("README.md")).unwrap();
    assert!(
        readme.contains("| `--model best` (two-chan-class) | 42, 43, 44 |"),
        "{readme}"
    );
    assert!(
        readme.contains("**sonarmatch best**, the preset, whose recipe"),
        "{readme}"
    );
    assert!(
        readme.contains("**sonarmatch ensemble**, the presets' 6 runs averaged"),
        "{readme}"
    );
    assert!(
        readme.contains("| `--model best-descriptor` (siamese-descriptor) | 42, 43, 44 |"),
        "{readme}"
    );
    // Not scorers of Table 1: only lines of the steps' times.
    assert_eq!(readme.matches("| best |").count(), 1, "{readme}");
    assert_eq!(readme.matches("| best-ensemble |").count(), 1, "{readme}");
    // The descriptor recipe names its dropout, not the paper's.
    for (recipe, dropout) in [
        (
            "(batch normalisation with recomputed statistics, 1 epoch, ",
            "",
        ),
        ("(1 epoch, ", ", dropout 0"),
    ] {
        assert!(
            readme.contains(&format!(
                "{recipe}batch 128, Adam learning rate 0.001 with a cosine schedule, weights \
                 averaged with decay 0.998{dropout}, scored mirrored), trained with seeds 42, \
                 43, 44, at most 150 training pairs"
            )),
            "{recipe}: {readme}"
        );
    }

    // Run again: kept.
    let out = reproduce().assert().success();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    for step in ["best", "best-descriptor", "best-ensemble"] {
        assert!(
            stderr
                .lines()
                .any(|l| l.contains(&format!("] {step}: ensemble of the"))
                    && l.ends_with("(kept from an earlier run)")),
            "{step}: {stderr}"
        );
    }

    // A record edited by hand (a member dropped, still valid JSON) is not trusted: redone,
    // and the report's ensemble is again that of the six runs.
    let path = report.join("steps/best-ensemble.json");
    let mut edited = json(&path);
    edited["details"]["members"].as_array_mut().unwrap().pop();
    edited["d"]["auc"] = serde_json::json!(0.999);
    std::fs::write(&path, serde_json::to_string(&edited).unwrap()).unwrap();
    let out = reproduce().assert().success();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(
        stderr.contains("best-ensemble: its record does not hold every seed's or member's"),
        "{stderr}"
    );
    let results = json(&report.join("results.json"));
    assert_eq!(results["d"]["ensemble"]["auc"], checked[1]["auc"]);
    assert_eq!(results["d"]["ensemble"]["members"], 6);

    // A run folder changed after its figures were measured (seed 42's weights copied over
    // seed 43's): its preset's step is redone, that run retrained (no other: the two intact
    // seeds are resumed without an epoch), and the ensemble redone on it.
    std::fs::copy(dirs[0].join("model.bpk"), dirs[1].join("model.bpk")).unwrap();
    let out = reproduce().assert().success();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(
        stderr.contains("best: its run work/runs/best.seed43 changed since its figures were"),
        "{stderr}"
    );
    assert!(
        stderr.contains("best-ensemble: the pair files or a preset's run changed"),
        "{stderr}"
    );
    let epochs = stderr.lines().filter(|l| l.starts_with("epoch ")).count();
    let resumed = stderr.lines().filter(|l| l.ends_with(", resuming")).count();
    assert_eq!((epochs, resumed), (1, 2), "{stderr}");
    let results = json(&report.join("results.json"));
    assert_eq!(results["d"]["ensemble"]["auc"], checked[1]["auc"]);

    // A fourth seed trains only that seed, in each preset: the first three runs are the
    // same pairs' and recipe's, so they are resumed (already finished: no epoch trained),
    // not trained again.
    let out = reproduce().args(["--seeds", "4"]).assert().success();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    let epochs = stderr.lines().filter(|l| l.starts_with("epoch ")).count();
    let resumed = stderr.lines().filter(|l| l.ends_with(", resuming")).count();
    assert_eq!((epochs, resumed), (2, 6), "{stderr}");
    let results = json(&report.join("results.json"));
    assert_eq!(
        results["d"]["best"]["seeds"],
        serde_json::json!([42, 43, 44, 45])
    );
    assert_eq!(results["d"]["ensemble"]["members"], 8);
    let per_seed = floats(&results["d"]["best"]["per_seed"]);
    assert_eq!(per_seed[1], checked[0]["auc"].as_f64().unwrap());

    // A member's run removed: the ensemble alone refuses (its preset's step is stale), and
    // the report is rebuilt from what stands (best's own seeds as the ensemble), not left
    // showing the removed record's figures; the presets' steps then repair it.
    std::fs::remove_dir_all(report.join("work/runs/best-descriptor.seed44")).unwrap();
    let out = reproduce_steps("best-ensemble")
        .args(["--seeds", "4"])
        .assert()
        .failure();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(
        stderr.contains("report rebuilt from the finished steps"),
        "{stderr}"
    );
    assert!(
        stderr.contains("run the pairs step and every preset's"),
        "{stderr}"
    );
    let results = json(&report.join("results.json"));
    assert_eq!(results["d"]["ensemble"]["method"], "best");
    assert_eq!(results["d"]["ensemble"]["members"], 4);
    reproduce().args(["--seeds", "4"]).assert().success();
    let results = json(&report.join("results.json"));
    assert_eq!(results["d"]["ensemble"]["members"], 8);
    assert!(report
        .join("work/runs/best-descriptor.seed44/model.bpk")
        .is_file());
}

#[test]
fn an_odd_batch_for_swaps_batched_together_is_refused_before_any_step() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    synth(&data, 40, 3);
    let out = tmp.path().join("report");
    // --quick batches the siamese classifiers' swaps together: half pairs, half swaps.
    sonarmatch()
        .args(["reproduce", "--quick", "--batch", "33", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "--swap-batching siamese-together needs an even --batch",
        ));
    assert!(!out.join("steps").exists(), "no step ran");
    // Apart, any batch goes.
    sonarmatch()
        .args([
            "reproduce",
            "--quick",
            "--batch",
            "33",
            "--swap-batching",
            "apart",
        ])
        .args(["--steps", "pairs", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
}

#[test]
fn a_weight_average_outside_zero_to_one_is_refused_before_any_step() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    synth(&data, 40, 3);
    let out = tmp.path().join("report");
    for decay in ["1", "0", "-0.5"] {
        sonarmatch()
            .args(["reproduce", "--quick"])
            .arg(format!("--weight-average={decay}"))
            .arg("--data")
            .arg(&data)
            .arg("--out")
            .arg(&out)
            .assert()
            .failure()
            .stderr(predicate::str::contains(format!(
                "decay must be in (0, 1), got {decay}"
            )));
        assert!(!out.join("steps").exists(), "no step ran");
    }
}

#[test]
fn a_dropout_or_hard_negative_weight_out_of_range_is_refused_before_any_step() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    synth(&data, 40, 3);
    let out = tmp.path().join("report");
    for (arg, error) in [
        ("--dropout=1", "dropout must be in [0, 1), got 1"),
        ("--dropout=-0.1", "dropout must be in [0, 1), got -0.1"),
        ("--dropout=NaN", "dropout must be in [0, 1), got NaN"),
        (
            "--hard-negative-weight=0",
            "hard-negative weight must be positive and finite (as an f32), got 0",
        ),
        (
            "--hard-negative-weight=NaN",
            "hard-negative weight must be positive and finite (as an f32), got NaN",
        ),
        (
            "--hard-negative-weight=1e39",
            "hard-negative weight must be positive and finite (as an f32), got 1000",
        ),
    ] {
        sonarmatch()
            .args(["reproduce", "--quick", arg, "--data"])
            .arg(&data)
            .arg("--out")
            .arg(&out)
            .assert()
            .failure()
            .stderr(predicate::str::contains(error))
            .stderr(predicate::str::contains(arg.split('=').next().unwrap()));
        assert!(!out.join("steps").exists(), "no step ran for {arg}");
    }
}

#[test]
fn the_descriptor_networks_share_is_recorded_and_reported() {
    let (_tmp, data, report) = synthetic_report(5);
    // The quick budget's own share (6,000) needs more pairs than a test can afford; a
    // share of its own on a small scale: 300 pairs for every method, 600 for the descriptor.
    sonarmatch()
        .args([
            "reproduce",
            "--quick",
            "--epochs",
            "1",
            "--max-train-pairs",
            "300",
        ])
        .args(["--descriptor-train-pairs", "600"])
        .args(["--max-val-pairs", "60", "--max-test-pairs", "100"])
        .args(["--steps", "rf-class,siamese-descriptor", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&report)
        .assert()
        .success()
        .stderr(predicate::str::contains("left out of the report").not());
    let descriptor = json(&report.join("steps/siamese-descriptor.json"));
    assert_eq!(descriptor["budget"]["max_train_pairs"], 600);
    assert_eq!(descriptor["inputs"]["settings"]["max_train_pairs"], 600);
    // A forest reads the training pairs under the same caps as a network, in a second.
    let other = json(&report.join("steps/rf-class.json"));
    assert_eq!(other["budget"]["max_train_pairs"], 300);
    assert!(other["budget"].get("descriptor_train_pairs").is_none());
    // What each method was fed: its own cap (the forest's rows are the pairs and their
    // swapped copies).
    assert_eq!(other["details"]["train"]["fitted_rows"], 600);
    assert_eq!(descriptor["details"]["config"]["data"]["train_pairs"], 600);
    let results = json(&report.join("results.json"));
    for scorer in ["rf-class", "siamese-descriptor"] {
        assert!(results["d"][scorer]["auc"].is_number(), "{scorer} reported");
    }
    let readme = std::fs::read_to_string(report.join("README.md")).unwrap();
    assert!(
        readme.contains("train pairs at most 300 (at most 600 for siamese-descriptor)"),
        "{readme}"
    );
}
