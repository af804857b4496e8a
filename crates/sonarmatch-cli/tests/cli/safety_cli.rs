//! Data safety on the command line (issue #14): outputs never replace inputs or a run of
//! another kind, output sets are written whole under a lock, `inspect` decodes every image,
//! and a frame set without annotations is not read as a crop set.

use crate::common::{small_pairs_args, sonarmatch, synth};

use predicates::prelude::*;
use predicates::str::contains;

#[test]
fn pair_sets_are_replaced_whole_and_a_second_writer_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    synth(&data, 40, 1);
    let out = tmp.path().join("d");
    sonarmatch()
        .args(small_pairs_args(&data, &out, 1))
        .assert()
        .success();
    let first: Vec<Vec<u8>> = ["train", "val", "test"]
        .iter()
        .map(|s| std::fs::read(out.join(format!("{s}.pairs"))).unwrap())
        .collect();

    // Another writer holds the output's lock: refused, naming the lock file; nothing changed.
    let lock = sonarmatch::core::io::OutputLock::acquire(&out).unwrap();
    sonarmatch()
        .args(small_pairs_args(&data, &out, 2))
        .assert()
        .failure()
        .stderr(contains(".d.lock"))
        .stderr(contains("another sonarmatch"));
    drop(lock);
    for (s, bytes) in ["train", "val", "test"].iter().zip(&first) {
        assert_eq!(
            &std::fs::read(out.join(format!("{s}.pairs"))).unwrap(),
            bytes
        );
    }

    // A second seed replaces all three files, never some.
    sonarmatch()
        .args(small_pairs_args(&data, &out, 2))
        .assert()
        .success();
    for (s, bytes) in ["train", "val", "test"].iter().zip(&first) {
        assert_ne!(
            &std::fs::read(out.join(format!("{s}.pairs"))).unwrap(),
            bytes
        );
    }
    let beside: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(beside.is_empty(), "left beside the output: {beside:?}");

    // A folder holding other files is refused rather than replaced.
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    sonarmatch()
        .args(small_pairs_args(&data, &out, 3))
        .assert()
        .failure()
        .stderr(contains("notes.txt"));
    assert!(out.join("notes.txt").exists() && out.join("train.pairs").exists());
}

#[test]
fn outputs_never_replace_inputs_or_another_kind_of_run() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    synth(&data, 40, 1);
    let d = tmp.path().join("d");
    sonarmatch()
        .args(small_pairs_args(&data, &d, 1))
        .assert()
        .success();
    let val = d.join("val.pairs");
    let val_bytes = std::fs::read(&val).unwrap();
    let refused = |args: &[&std::ffi::OsStr]| {
        sonarmatch()
            .args(args)
            .assert()
            .failure()
            .stderr(contains("is the input").or(contains("holds the input")))
            .stderr(contains("panicked").not());
    };
    // The same file under another spelling, too.
    let dotted = d.join(".").join("val.pairs");
    refused(&[
        "score".as_ref(),
        "--model".as_ref(),
        "sift".as_ref(),
        "--pairs".as_ref(),
        val.as_os_str(),
        "--out".as_ref(),
        dotted.as_os_str(),
    ]);
    for flag in ["--scores", "--json", "--roc"] {
        let out = if flag == "--roc" {
            // --roc picks the format from the extension: refused for being the input first.
            d.join("val.pairs")
        } else {
            dotted.clone()
        };
        let mut cmd = sonarmatch();
        cmd.args(["evaluate", "--scorer", "sift", "--pairs"])
            .arg(&val)
            .arg(flag)
            .arg(&out);
        let assert = cmd.assert().failure();
        if flag != "--roc" {
            assert.stderr(contains("is the input"));
        }
    }
    refused(&[
        "pairs".as_ref(),
        "sheet".as_ref(),
        val.as_os_str(),
        "--out".as_ref(),
        val.as_os_str(),
    ]);
    assert_eq!(std::fs::read(&val).unwrap(), val_bytes);

    // A learned baseline's run directory is not replaced by a network run, nor the reverse.
    let rf = tmp.path().join("rf");
    sonarmatch()
        .args([
            "baseline", "train", "--method", "rf-class", "--trees", "3", "--train",
        ])
        .arg(d.join("train.pairs"))
        .arg("--out")
        .arg(&rf)
        .assert()
        .success();
    let rf_config = std::fs::read(rf.join("config.json")).unwrap();
    // A second fit into a run directory another one is writing is refused, naming the
    // lock, and leaves the first's files alone.
    let lock = sonarmatch::core::io::OutputLock::acquire(&rf).unwrap();
    sonarmatch()
        .args([
            "baseline", "train", "--method", "rf-class", "--trees", "3", "--seed", "2", "--train",
        ])
        .arg(d.join("train.pairs"))
        .arg("--out")
        .arg(&rf)
        .assert()
        .failure()
        .stderr(contains(".rf.lock"))
        .stderr(contains("another sonarmatch"));
    drop(lock);
    assert_eq!(std::fs::read(rf.join("config.json")).unwrap(), rf_config);
    // Nor are the files a scorer loads from its run directory outputs of that scorer.
    sonarmatch()
        .args(["evaluate", "--scorer"])
        .arg(&rf)
        .arg("--pairs")
        .arg(&val)
        .arg("--json")
        .arg(rf.join("config.json"))
        .assert()
        .failure()
        .stderr(contains("is the input"));
    sonarmatch()
        .args(["score", "--model"])
        .arg(&rf)
        .arg("--pairs")
        .arg(&val)
        .arg("--out")
        .arg(rf.join("model.postcard"))
        .assert()
        .failure()
        .stderr(contains("is the input"));
    sonarmatch()
        .args([
            "train",
            "--model",
            "two-chan-score",
            "--epochs",
            "1",
            "--train",
        ])
        .arg(d.join("train.pairs"))
        .arg("--val")
        .arg(&val)
        .arg("--out")
        .arg(&rf)
        .assert()
        .failure()
        .stderr(contains("holds a learned-baseline run"));
    assert_eq!(std::fs::read(rf.join("config.json")).unwrap(), rf_config);
    let net = tmp.path().join("net");
    std::fs::create_dir_all(&net).unwrap();
    std::fs::write(
        net.join("config.json"),
        br#"{"scorer_kind":"network","format_version":1}"#,
    )
    .unwrap();
    sonarmatch()
        .args([
            "baseline", "train", "--method", "rf-class", "--trees", "3", "--train",
        ])
        .arg(d.join("train.pairs"))
        .arg("--out")
        .arg(&net)
        .assert()
        .failure()
        .stderr(contains("holds a network run"));
}

#[test]
fn inspect_decodes_every_image_and_names_each_bad_one() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    synth(&data, 5, 1);
    let images = data.join("Images");
    std::fs::write(images.join("synth-00000.png"), b"").unwrap();
    let good = std::fs::read(images.join("synth-00001.png")).unwrap();
    std::fs::write(images.join("synth-00001.png"), &good[..good.len() / 2]).unwrap();
    std::fs::write(images.join("synth-00002.png"), b"this is text, not a PNG").unwrap();
    sonarmatch()
        .arg("inspect")
        .arg(&data)
        .assert()
        .success()
        .stdout(contains("box-labelled frames (Images/ + BoxAnnotations/)"))
        .stdout(contains("problems    3"))
        .stdout(contains("synth-00000.png"))
        .stdout(contains("synth-00001.png"))
        .stdout(contains("synth-00002.png"))
        .stdout(contains("synth-00003.png").not());
}

#[test]
fn a_frame_set_without_annotations_is_refused_not_read_as_crops() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    synth(&data, 5, 1);
    std::fs::remove_dir_all(data.join("BoxAnnotations")).unwrap();
    for cmd in ["inspect", "pairs"] {
        let mut c = sonarmatch();
        if cmd == "inspect" {
            c.arg("inspect").arg(&data);
        } else {
            c.args(small_pairs_args(&data, &tmp.path().join("o"), 1));
        }
        c.assert()
            .failure()
            .stderr(contains("has Images/ but no BoxAnnotations/"));
    }
}

#[test]
fn inspect_lists_every_bad_crop_of_a_crop_set() {
    let tmp = tempfile::tempdir().unwrap();
    let crops = tmp.path().join("crops");
    for class in ["A", "B"] {
        std::fs::create_dir_all(crops.join(class)).unwrap();
        image::GrayImage::from_pixel(20, 20, image::Luma([50]))
            .save(crops.join(class).join("0.png"))
            .unwrap();
    }
    std::fs::write(crops.join("A").join("zero.png"), b"").unwrap();
    std::fs::write(crops.join("B").join("text.png"), b"text").unwrap();
    sonarmatch()
        .arg("inspect")
        .arg(&crops)
        .assert()
        .success()
        .stdout(contains("crop set"))
        .stdout(contains("problems    2"))
        .stdout(contains("zero.png"))
        .stdout(contains("text.png"));
}
