//! Fault injection on the real binary: a `train` killed with SIGKILL after its first
//! checkpoint and resumed ends exactly where an uninterrupted run does, leaves no temporary
//! file, re-derives `model.bpk` from the committed checkpoint, and refuses a checkpoint that
//! names a file outside its folder or training data that changed under the same name.

use crate::common::{small_pairs_args, sonarmatch, synth};

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use predicates::prelude::*;

/// Tiny synthetic data: 40 frames, few pairs an object, so that an epoch takes a second.
fn make_pairs(root: &Path, seed: &str) -> PathBuf {
    let seed: u64 = seed.parse().expect("a numeric seed");
    let data = root.join(format!("data-{seed}"));
    synth(&data, 40, seed);
    let pairs = root.join(format!("d-{seed}"));
    sonarmatch()
        .args(small_pairs_args(&data, &pairs, seed))
        .assert()
        .success();
    pairs
}

fn train_args(pairs: &Path, out: &Path, epochs: &str) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> = ["train", "--model", "two-chan-score", "--train"]
        .iter()
        .map(Into::into)
        .collect();
    args.push(pairs.join("train.pairs").into());
    args.push("--val".into());
    args.push(pairs.join("val.pairs").into());
    args.push("--out".into());
    args.push(out.into());
    for a in ["--epochs", epochs, "--batch", "32", "--seed", "7"] {
        args.push(a.into());
    }
    args
}

/// `log.csv` without the timing columns (pairs a second, seconds), which differ run to run.
fn log_without_timing(run: &Path) -> Vec<String> {
    std::fs::read_to_string(run.join("log.csv"))
        .unwrap()
        .lines()
        .map(|l| l.split(',').take(7).collect::<Vec<_>>().join(","))
        .collect()
}

/// Every file under `dir`, relative, sorted.
fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push(
                    path.strip_prefix(dir)
                        .unwrap()
                        .to_string_lossy()
                        .into_owned(),
                );
            }
        }
    }
    out.sort();
    out
}

/// Runs `sonarmatch args` and kills it with SIGKILL (no destructor, no cleanup runs) as
/// soon as `path` exists (or when it ends by itself first).
fn kill_when_written(args: Vec<std::ffi::OsString>, path: &Path) {
    let bin = assert_cmd::cargo::cargo_bin("sonarmatch");
    let mut child = std::process::Command::new(bin)
        .args(args)
        .env("SONARMATCH_NO_PROGRESS", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !path.exists() {
        assert!(
            started.elapsed() < Duration::from_secs(600),
            "no checkpoint after 10 minutes"
        );
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill();
    child.wait().unwrap();
}

fn state(run: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(run.join("checkpoint/state.json")).unwrap()).unwrap()
}

#[test]
fn a_killed_training_resumes_to_the_uninterrupted_result() {
    let tmp = tempfile::tempdir().unwrap();
    let pairs = make_pairs(tmp.path(), "3");

    let whole = tmp.path().join("whole");
    sonarmatch()
        .args(train_args(&pairs, &whole, "3"))
        .assert()
        .success();
    // model.bpk is the committed best epoch's weights.
    let best_file = state(&whole)["best_file"].as_str().unwrap().to_string();
    assert_eq!(
        std::fs::read(whole.join("model.bpk")).unwrap(),
        std::fs::read(whole.join("checkpoint").join(&best_file)).unwrap()
    );

    let killed = tmp.path().join("killed");
    kill_when_written(
        train_args(&pairs, &killed, "3"),
        &killed.join("checkpoint/state.json"),
    );
    let at_kill = state(&killed)["epoch"].as_u64().unwrap();
    eprintln!("killed after epoch {at_kill} was committed");
    // What a kill between the state's commit and the copy to model.bpk leaves: a stale
    // model.bpk. The resume must re-derive it from the committed state.
    std::fs::write(killed.join("model.bpk"), b"stale weights").unwrap();

    sonarmatch()
        .args(train_args(&pairs, &killed, "3"))
        .arg("--resume")
        .assert()
        .success();
    assert_eq!(log_without_timing(&killed), log_without_timing(&whole));
    let (a, b) = (state(&whole), state(&killed));
    for key in [
        "epoch",
        "best_epoch",
        "best_val_auc",
        "best_file",
        "model_file",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
    // The selected weights score the validation pairs identically (the files' bytes differ:
    // burnpack records per-process parameter ids).
    let scores = |run: &Path| {
        let csv = tmp.path().join(format!(
            "{}.csv",
            run.file_name().unwrap().to_string_lossy()
        ));
        sonarmatch()
            .args(["score", "--model"])
            .arg(run)
            .arg("--pairs")
            .arg(pairs.join("val.pairs"))
            .arg("--out")
            .arg(&csv)
            .assert()
            .success();
        let text = std::fs::read_to_string(&csv).unwrap();
        std::fs::remove_file(&csv).unwrap();
        text
    };
    assert!(
        scores(&killed) == scores(&whole),
        "the resumed run's selected weights score differently"
    );
    // Nothing temporary or stale is left: the same files as the uninterrupted run.
    assert_eq!(files_under(&killed), files_under(&whole));
    let leftovers: Vec<String> = files_under(tmp.path())
        .into_iter()
        .filter(|f| f.contains(".tmp") || f.contains(".staging-") || f.ends_with(".lock"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // Training data changed under the same file name: refused.
    let other = make_pairs(tmp.path(), "4");
    let changed = tmp.path().join("changed");
    std::fs::create_dir_all(&changed).unwrap();
    for f in ["train.pairs", "val.pairs"] {
        std::fs::copy(pairs.join(f), changed.join(f)).unwrap();
    }
    let run = tmp.path().join("run-changed");
    sonarmatch()
        .args(train_args(&changed, &run, "1"))
        .assert()
        .success();
    std::fs::copy(other.join("train.pairs"), changed.join("train.pairs")).unwrap();
    sonarmatch()
        .args(train_args(&changed, &run, "2"))
        .arg("--resume")
        .assert()
        .failure()
        .stderr(predicate::str::contains("training data changed"))
        .stderr(predicate::str::contains("config.json"));

    // A checkpoint that names a file outside its folder is refused, and the file survives.
    let precious = tmp.path().join("V").join("precious.bpk");
    std::fs::create_dir_all(precious.parent().unwrap()).unwrap();
    std::fs::write(&precious, b"precious").unwrap();
    let mut edited = state(&killed);
    edited["model_file"] = "../../V/precious.bpk".into();
    std::fs::write(
        killed.join("checkpoint/state.json"),
        serde_json::to_vec(&edited).unwrap(),
    )
    .unwrap();
    sonarmatch()
        .args(train_args(&pairs, &killed, "4"))
        .arg("--resume")
        .assert()
        .failure()
        .stderr(predicate::str::contains("state.json"))
        .stderr(predicate::str::contains("model_file"))
        .stderr(predicate::str::contains("panicked").not());
    assert_eq!(std::fs::read(&precious).unwrap(), b"precious");
}

fn reproduce_args(data: &Path, out: &Path) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> = [
        "reproduce",
        "--quick",
        "--epochs",
        "2",
        "--max-train-pairs",
        "300",
        "--max-val-pairs",
        "100",
        "--max-test-pairs",
        "150",
        "--steps",
        "orb,two-chan-score",
        "--data",
    ]
    .iter()
    .map(Into::into)
    .collect();
    args.push(data.into());
    args.push("--out".into());
    args.push(out.into());
    args
}

/// A report's results.json (evaluations only; step times live in the step records).
fn results_of(report: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(report.join("results.json")).unwrap()).unwrap()
}

#[test]
fn a_killed_reproduce_resumes_to_the_uninterrupted_report() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    synth(&data, 40, 8);
    let whole = tmp.path().join("whole");
    sonarmatch()
        .args(reproduce_args(&data, &whole))
        .assert()
        .success();

    // Killed while the network trains (after its first checkpoint), then rerun.
    let killed = tmp.path().join("killed");
    kill_when_written(
        reproduce_args(&data, &killed),
        &killed.join("work/runs/two-chan-score/checkpoint/state.json"),
    );
    assert!(
        !killed.join("steps/two-chan-score.json").exists(),
        "killed before the network's step finished"
    );
    sonarmatch()
        .args(reproduce_args(&data, &killed))
        .assert()
        .success()
        .stderr(predicate::str::contains("orb: AUC"))
        .stderr(predicate::str::contains("(kept from an earlier run)"));
    let (a, b) = (results_of(&whole), results_of(&killed));
    for split in ["d", "s"] {
        for m in ["orb", "two-chan-score"] {
            if split == "s" && m == "orb" {
                continue;
            }
            assert_eq!(a[split][m]["auc"], b[split][m]["auc"], "{split} {m}");
            assert_eq!(
                a[split][m]["accuracy"], b[split][m]["accuracy"],
                "{split} {m}"
            );
        }
    }
    let leftovers: Vec<String> = files_under(&killed)
        .into_iter()
        .filter(|f| f.contains(".tmp") || f.contains(".staging-") || f.ends_with(".lock"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
