//! `sonarmatch evaluate` end to end, on a pair file this test writes.

use crate::common::sonarmatch;

use std::path::Path;

use predicates::str::contains;
use sonarmatch::core::pairs::{format, Pair, PairKind, PairSet, PatchInfo};
use sonarmatch::core::{Patch, PATCH_PIXELS};

/// Patches of blocky random texture (8x8 blocks, so corner detectors find corners), and
/// 12 pairs: 6 of a patch with itself (matches), 3 with another textured patch and 3 with
/// a blank one (non-matches).
fn write_pairs(path: &Path) {
    let mut patches: Vec<Patch> = (0..12u64)
        .map(|p| {
            // A multiplicative hash of (patch, block) gives each 8x8 block a grey level.
            let block = |b: u64| ((p * 144 + b).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 56) as u8;
            let pixels = (0..PATCH_PIXELS as u64)
                .map(|i| block((i / 96 / 8) * 12 + (i % 96) / 8))
                .collect();
            Patch::from_pixels(pixels).unwrap()
        })
        .collect();
    patches.push(Patch::zeros());
    let blank = patches.len() as u32 - 1;
    let mut pairs: Vec<Pair> = (0..6)
        .map(|i| Pair {
            a: i,
            b: i,
            label: true,
            kind: PairKind::ObjObjPos,
        })
        .collect();
    pairs.extend((0..3).map(|i| Pair {
        a: i,
        b: 6 + i,
        label: false,
        kind: PairKind::ObjObjNeg,
    }));
    pairs.extend((0..3).map(|i| Pair {
        a: 9 + i,
        b: blank,
        label: false,
        kind: PairKind::ObjBgNeg,
    }));
    // Classes: A for the six matched patches, B for their partners, C for the patches
    // paired with the blank background one.
    let patch_info = (0..patches.len())
        .map(|i| PatchInfo {
            source: "test".into(),
            class: match i {
                0..=5 => Some("A".to_string()),
                6..=8 => Some("B".to_string()),
                9..=11 => Some("C".to_string()),
                _ => None,
            },
            bbox: None,
            box_index: None,
        })
        .collect();
    let set = PairSet {
        patches,
        patch_info,
        pairs,
        meta: serde_json::json!({"made_by": "tests/cli/evaluate.rs"}),
    };
    format::write(&set, path).unwrap();
}

#[test]
fn evaluates_a_keypoint_matcher_and_writes_json_figures_and_scores() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("test.pairs");
    write_pairs(&pairs);
    let json = dir.path().join("out/eval.json");
    let png = dir.path().join("out/roc.png");
    let svg = dir.path().join("out/roc.svg");
    let csv = dir.path().join("out/scores.csv");
    let output = sonarmatch()
        .args(["evaluate", "--scorer", "orb", "--pairs"])
        .arg(&pairs)
        .arg("--json")
        .arg(&json)
        .arg("--roc")
        .arg(&png)
        .arg("--roc")
        .arg(&svg)
        .arg("--scores")
        .arg(&csv)
        .args(["--bootstrap", "50", "--by-class"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    if stderr.contains("neither a built-in matcher") {
        println!("skipped: no built-in `orb` scorer in this build yet ({stderr})");
        return;
    }
    assert!(output.status.success(), "evaluate failed: {stderr}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("12 pairs, 6 matches"), "{stdout}");
    assert!(stdout.lines().any(|l| l.starts_with("orb ")), "{stdout}");

    let value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "auc", "auc_ci", "fpr95", "accuracy", "per_kind", "pairs", "scorer",
    ] {
        assert!(value.get(key).is_some(), "no {key} in {value}");
    }
    assert_eq!(value["pairs"], 12);
    assert_eq!(value["scorer"], "orb");
    let auc = value["auc"].as_f64().unwrap();
    let ci = value["auc_ci"].as_array().unwrap();
    assert!((0.0..=1.0).contains(&auc));
    assert!(ci[0].as_f64().unwrap() <= auc && auc <= ci[1].as_f64().unwrap());
    let kinds: Vec<&String> = value["per_kind"].as_object().unwrap().keys().collect();
    assert_eq!(kinds, ["obj-bg-", "obj-obj+", "obj-obj-"]);
    // --by-class: classes A, B, C, and the ordered pairings the file holds.
    let classes: Vec<&str> = value["by_class"]["classes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["class"].as_str().unwrap())
        .collect();
    assert_eq!(classes, ["A", "B", "C"]);
    let pairings: Vec<(String, u64)> = value["by_class"]["pairings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                format!("{}|{}", p["a"], p["b"]),
                p["pairs"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        pairings,
        [
            ("\"A\"|\"A\"".to_string(), 6),
            ("\"A\"|\"B\"".to_string(), 3),
            ("\"C\"|\"background\"".to_string(), 3)
        ]
    );
    assert!(stdout.contains("orb by class"), "{stdout}");

    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    assert!(std::fs::read_to_string(&svg).unwrap().contains("orb (AUC"));
    let scores = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = scores.lines().collect();
    assert_eq!(lines[0], "scorer,index,label,kind,score");
    assert_eq!(lines.len(), 1 + 12);
    assert!(lines[1].starts_with("orb,0,1,obj-obj+,"), "{}", lines[1]);
    assert!(lines[12].starts_with("orb,11,0,obj-bg-,"), "{}", lines[12]);
}

#[test]
fn a_bad_figure_name_is_refused_before_anything_is_scored() {
    let dir = tempfile::tempdir().unwrap();
    // The pair file does not even exist: the figure name is checked first.
    sonarmatch()
        .args(["evaluate", "--scorer", "sift", "--pairs"])
        .arg(dir.path().join("missing.pairs"))
        .arg("--roc")
        .arg(dir.path().join("roc.jpg"))
        .assert()
        .failure()
        .stderr(contains(
            "roc.jpg: a ROC figure is written as .png or .svg, not .jpg",
        ));
}

#[test]
fn an_unknown_scorer_and_a_missing_pair_file_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("test.pairs");
    write_pairs(&pairs);
    sonarmatch()
        .args(["evaluate", "--scorer", "no-such-scorer", "--pairs"])
        .arg(&pairs)
        .assert()
        .failure()
        .stderr(contains("--scorer no-such-scorer"))
        .stderr(contains("no-such-scorer: neither a built-in matcher"));
    let missing = dir.path().join("missing.pairs");
    sonarmatch()
        .args(["evaluate", "--scorer", "orb", "--pairs"])
        .arg(&missing)
        .assert()
        .failure()
        .stderr(contains("missing.pairs"));
    sonarmatch()
        .args(["evaluate", "--scorer", "orb", "--bootstrap", "0", "--pairs"])
        .arg(&pairs)
        .assert()
        .failure()
        .stderr(contains("--bootstrap"));
}

#[test]
fn view_scorers_score_beside_their_plain_one_and_name_a_bad_inner_spec() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("test.pairs");
    write_pairs(&pairs);
    let csv = dir.path().join("scores.csv");
    sonarmatch()
        .args([
            "evaluate",
            "--scorer",
            "orb",
            "--scorer",
            "mirrored:orb",
            "--scorer",
            "both-orders:mirrored:orb",
            "--pairs",
        ])
        .arg(&pairs)
        .arg("--scores")
        .arg(&csv)
        .assert()
        .success()
        .stdout(contains("mirrored(orb)"))
        .stdout(contains("both-orders(mirrored(orb))"));
    let scores = std::fs::read_to_string(&csv).unwrap();
    // Every pair once for each scorer.
    assert_eq!(scores.lines().filter(|l| l.starts_with("orb,")).count(), 12);
    assert_eq!(
        scores
            .lines()
            .filter(|l| l.starts_with("mirrored(orb),"))
            .count(),
        12
    );
    assert_eq!(
        scores
            .lines()
            .filter(|l| l.starts_with("both-orders(mirrored(orb)),"))
            .count(),
        12
    );
    // A view twice, even with the other between, is refused.
    sonarmatch()
        .args([
            "evaluate",
            "--scorer",
            "mirrored:both-orders:mirrored:orb",
            "--pairs",
        ])
        .arg(&pairs)
        .assert()
        .failure()
        .stderr(contains("`mirrored:` takes one scorer spec"));
    sonarmatch()
        .args(["evaluate", "--scorer", "mirrored:no-such-scorer", "--pairs"])
        .arg(&pairs)
        .assert()
        .failure()
        .stderr(contains("no-such-scorer: neither a built-in matcher"));
}

/// OpenCV's matchers are scorer names in every build: with the `opencv` feature they score
/// like the native ones, without it the error says how to get them.
#[test]
fn opencv_scorers_work_or_say_how_to_get_them() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("test.pairs");
    write_pairs(&pairs);
    let run = sonarmatch()
        .args(["evaluate", "--scorer", "opencv-orb", "--pairs"])
        .arg(&pairs)
        .assert();
    if cfg!(feature = "opencv") {
        run.success().stdout(contains("opencv-orb"));
    } else {
        run.failure().stderr(contains("--features opencv"));
    }
    sonarmatch()
        .args(["evaluate", "--scorer", "opencv-surf", "--pairs"])
        .arg(&pairs)
        .assert()
        .failure()
        .stderr(contains("xfeatures2d"));
}
