//! `reproduce` end to end on a small synthetic data set: every kind of step, the report,
//! and resuming without redoing finished steps.

use assert_cmd::Command;
use predicates::prelude::*;

fn sonarmatch() -> Command {
    let mut cmd = Command::cargo_bin("sonarmatch").unwrap();
    cmd.env("SONARMATCH_NO_PROGRESS", "1");
    cmd
}

#[test]
fn reproduce_runs_steps_writes_the_report_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let report = tmp.path().join("report");
    sonarmatch()
        .args(["synth", "--frames", "40", "--seed", "5", "--out"])
        .arg(&data)
        .assert()
        .success();
    let reproduce = |steps: &str| {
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
        .arg(&data)
        .arg("--out")
        .arg(&report);
        cmd
    };
    reproduce("orb,rf-class,two-chan-class")
        .assert()
        .success()
        .stdout(predicate::str::contains("two-chan-class"))
        .stdout(predicate::str::contains("report:"));

    let results: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report.join("results.json")).unwrap()).unwrap();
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

    // A second run keeps the finished steps.
    reproduce("orb,two-chan-class")
        .assert()
        .success()
        .stderr(predicate::str::contains("orb: done already"))
        .stderr(predicate::str::contains("two-chan-class: done already"));
    reproduce("nonsense")
        .assert()
        .failure()
        .stderr(predicate::str::contains("unknown step"));
}
