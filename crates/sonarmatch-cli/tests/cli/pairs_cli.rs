//! The `pairs` and `inspect` commands on small hand-made data sets in a temp dir,
//! including every kind of bad input the issue lists.

use crate::common::sonarmatch;

use std::path::Path;

use predicates::prelude::*;

const FRAME_W: u32 = 120;
const FRAME_H: u32 = 100;

/// Writes frame `name` with the given (class, x, y, w, h) boxes in the water-tank layout.
fn write_frame(root: &Path, name: &str, boxes: &[(&str, u32, u32, u32, u32)]) {
    std::fs::create_dir_all(root.join("Images")).unwrap();
    std::fs::create_dir_all(root.join("BoxAnnotations")).unwrap();
    let seed = name.len() as u32;
    let image = image::GrayImage::from_fn(FRAME_W, FRAME_H, |x, y| {
        image::Luma([(20 + (x * 7 + y * 13 + seed) % 200) as u8])
    });
    image
        .save(root.join("Images").join(format!("{name}.png")))
        .unwrap();
    let objects: String = boxes
        .iter()
        .map(|(c, x, y, w, h)| {
            format!("<object><name>{c}</name><bndbox><x>{x}</x><y>{y}</y><w>{w}</w><h>{h}</h></bndbox></object>")
        })
        .collect();
    let xml = format!(
        "<annotation><filename>{name}.png</filename><size><width>{FRAME_W}</width>\
         <height>{FRAME_H}</height><depth>1</depth></size>{objects}</annotation>"
    );
    std::fs::write(root.join("BoxAnnotations").join(format!("{name}.xml")), xml).unwrap();
}

/// Twelve frames, three objects each of classes A, B (train) and C, D (test), each small
/// enough to leave room for background.
fn small_dataset(root: &Path) {
    for i in 0..12u32 {
        let class = ["A", "B", "C", "D"][i as usize % 4];
        write_frame(
            root,
            &format!("f{i}"),
            &[(class, 10 + i, 10, 20, 18), ("Wall", 0, 80, 120, 20)],
        );
    }
}

/// `pairs info --json FILE` (with `extra` flags before the file), parsed.
fn info_json(file: &Path, extra: &[&std::ffi::OsStr]) -> serde_json::Value {
    let out = sonarmatch()
        .args(["pairs", "info", "--json"])
        .args(extra)
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn d_args(data: &Path, out: &Path) -> Vec<String> {
    [
        "pairs",
        "--data",
        data.to_str().unwrap(),
        "--split",
        "d",
        "--out",
        out.to_str().unwrap(),
        "--train-classes",
        "A,B",
        "--test-classes",
        "C,D",
        "--val-fraction",
        "0",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn makes_split_d_and_the_same_seed_gives_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    small_dataset(&data);
    let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
    sonarmatch().args(d_args(&data, &one)).assert().success();
    sonarmatch().args(d_args(&data, &two)).assert().success();
    for side in ["train", "test"] {
        let a = std::fs::read(one.join(format!("{side}.pairs"))).unwrap();
        let b = std::fs::read(two.join(format!("{side}.pairs"))).unwrap();
        assert_eq!(a, b, "{side}.pairs differs between two runs with one seed");
    }
    // Train side: A and B have 3 objects each: 6 x 20 pairs, half positive, 6 x 5 background.
    let info = info_json(&one.join("train.pairs"), &[]);
    // Files made without the newer options record none of them, so that their
    // fingerprints are those of files made before the options existed.
    let params = info["meta"]["params"].as_object().unwrap();
    for newer in ["val_classes", "background_check", "background_place"] {
        assert!(!params.contains_key(newer), "{newer}");
    }
    assert_eq!(info["pairs"], 120);
    assert_eq!(info["positives"], 60);
    assert_eq!(info["kinds"]["obj-bg-"], 30);
    assert_eq!(info["classes"]["A"], 3);
    let sheet = tmp.path().join("sheet.png");
    sonarmatch()
        .args(["pairs", "sheet"])
        .arg(one.join("train.pairs"))
        .arg("--out")
        .arg(&sheet)
        .assert()
        .success();
    assert!(image::open(&sheet).is_ok());
}

#[test]
fn inspect_lists_classes_and_problems() {
    let tmp = tempfile::tempdir().unwrap();
    small_dataset(tmp.path());
    write_frame(
        tmp.path(),
        "outside",
        &[("A", 500, 10, 20, 20), ("B", 5, 5, 0, 9)],
    );
    sonarmatch()
        .arg("inspect")
        .arg(tmp.path())
        .assert()
        .success()
        .stdout(predicate::str::contains("frames      13"))
        .stdout(predicate::str::contains("problems    2"))
        .stdout(predicate::str::contains(
            "outside.xml: object 0 (A) lies outside",
        ))
        .stdout(predicate::str::contains("zero size"));
}

fn assert_fails_naming(args: Vec<String>, needle: &str) {
    sonarmatch()
        .args(args)
        .assert()
        .failure()
        .stderr(predicate::str::contains(needle))
        .stderr(predicate::str::contains("panicked").not());
}

#[test]
fn corrupt_png_names_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    small_dataset(&data);
    std::fs::write(data.join("Images/f2.png"), b"\x89PNG\r\n\x1a\ntruncated").unwrap();
    assert_fails_naming(d_args(&data, &tmp.path().join("o")), "f2.png");
}

#[test]
fn malformed_xml_names_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    small_dataset(&data);
    std::fs::write(
        data.join("BoxAnnotations/f3.xml"),
        "<annotation><filename>f3.png</file",
    )
    .unwrap();
    assert_fails_naming(d_args(&data, &tmp.path().join("o")), "f3.xml");
}

#[test]
fn unknown_split_class_and_single_object_class_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    small_dataset(&data);
    let mut args = d_args(&data, &tmp.path().join("o"));
    let i = args.iter().position(|a| a == "C,D").unwrap();
    args[i] = "Nope".into();
    assert_fails_naming(args, "\"Nope\"");

    // One more class E with a single object, put on the test side.
    write_frame(&data, "g", &[("E", 40, 40, 20, 20)]);
    let mut args = d_args(&data, &tmp.path().join("o"));
    let i = args.iter().position(|a| a == "C,D").unwrap();
    args[i] = "C,D,E".into();
    assert_fails_naming(args, "single object");
}

#[test]
fn empty_folder_and_missing_folder_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tmp.path().join("empty/BoxAnnotations")).unwrap();
    assert_fails_naming(
        d_args(&tmp.path().join("empty"), &tmp.path().join("o")),
        "no .xml",
    );
    assert_fails_naming(
        d_args(&tmp.path().join("absent"), &tmp.path().join("o")),
        "absent",
    );
}

#[test]
fn csv_import_and_missing_file() {
    let tmp = tempfile::tempdir().unwrap();
    image::GrayImage::from_pixel(50, 40, image::Luma([90]))
        .save(tmp.path().join("a.png"))
        .unwrap();
    image::GrayImage::from_pixel(96, 96, image::Luma([10]))
        .save(tmp.path().join("b.png"))
        .unwrap();
    let csv = tmp.path().join("pairs.csv");
    std::fs::write(
        &csv,
        "a,b,label,kind\na.png,b.png,0,obj-bg-\na.png,a.png,1,obj-obj+\n",
    )
    .unwrap();
    let out = tmp.path().join("imported.pairs");
    sonarmatch()
        .args(["pairs", "import-csv"])
        .arg(&csv)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    sonarmatch()
        .args(["pairs", "info"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("pairs      2 (1 positive"));
    std::fs::write(&csv, "a.png,gone.png,1\n").unwrap();
    sonarmatch()
        .args(["pairs", "import-csv"])
        .arg(&csv)
        .arg("--out")
        .arg(&out)
        .assert()
        .failure()
        .stderr(predicate::str::contains("gone.png"));
    // A first data line with a bad label is an error naming the line, not a header; the
    // quoted first line of real data is kept.
    std::fs::write(&csv, "a.png,b.png,yes\na.png,a.png,1\n").unwrap();
    sonarmatch()
        .args(["pairs", "import-csv"])
        .arg(&csv)
        .arg("--out")
        .arg(&out)
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "line 1: label \"yes\" is not 0 or 1",
        ));
    std::fs::write(&csv, "\"a.png\",\"b.png\",\"0\"\na.png,a.png,1\n").unwrap();
    sonarmatch()
        .args(["pairs", "import-csv", "--no-header"])
        .arg(&csv)
        .arg("--out")
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("2 pairs"));
}

#[test]
fn truncated_pair_file_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    small_dataset(&data);
    let out = tmp.path().join("o");
    sonarmatch().args(d_args(&data, &out)).assert().success();
    let path = out.join("train.pairs");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    sonarmatch()
        .args(["pairs", "info"])
        .arg(&path)
        .assert()
        .failure()
        .stderr(predicate::str::contains("train.pairs"))
        .stderr(predicate::str::contains("truncated"));
}

#[test]
fn crop_folders_make_pairs() {
    let tmp = tempfile::tempdir().unwrap();
    let crops = tmp.path().join("crops");
    for (class, n) in [("A", 4), ("B", 3), ("C", 3), ("D", 2), ("background", 6)] {
        std::fs::create_dir_all(crops.join(class)).unwrap();
        for i in 0..n {
            image::GrayImage::from_pixel(30 + i, 25, image::Luma([(40 * i) as u8]))
                .save(crops.join(class).join(format!("{i}.png")))
                .unwrap();
        }
    }
    let out = tmp.path().join("o");
    sonarmatch().args(d_args(&crops, &out)).assert().success();
    assert!(out.join("train.pairs").is_file() && out.join("test.pairs").is_file());
    // Held-out validation classes need frames to keep their background apart.
    let mut args = d_args(&crops, &tmp.path().join("held"));
    args.truncate(args.len() - 2); // --val-fraction conflicts with --val-classes
    sonarmatch()
        .args(&args)
        .args(["--object-negatives", "0", "--val-classes", "A"])
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "validation classes need box-labelled frames",
        ));
}

#[test]
fn val_classes_hold_out_whole_train_classes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    // Eighteen frames, three objects each of A, B (train), C, D (validation) and E, F
    // (test): each side needs two classes for its non-matching object pairs.
    for i in 0..18u32 {
        let class = ["A", "B", "C", "D", "E", "F"][i as usize % 6];
        write_frame(
            &data,
            &format!("f{i}"),
            &[(class, 10 + i, 10, 20, 18), ("Wall", 0, 80, 120, 20)],
        );
    }
    let out = tmp.path().join("held");
    let make = |val_classes: &str| {
        let mut cmd = sonarmatch();
        cmd.args(["pairs", "--data"])
            .arg(&data)
            .args(["--split", "d", "--out"])
            .arg(&out)
            .args(["--train-classes", "A,B,C,D", "--test-classes", "E,F"])
            .args(["--val-classes", val_classes]);
        cmd
    };
    make("C,D").assert().success();
    let classes =
        |side: &str| info_json(&out.join(format!("{side}.pairs")), &[])["classes"].clone();
    assert_eq!(classes("train"), serde_json::json!({"A": 3, "B": 3}));
    assert_eq!(classes("val"), serde_json::json!({"C": 3, "D": 3}));
    assert_eq!(classes("test"), serde_json::json!({"E": 3, "F": 3}));
    let params = info_json(&out.join("val.pairs"), &[])["meta"]["params"].clone();
    assert_eq!(params["val_classes"], serde_json::json!(["C", "D"]));
    assert_eq!(params["val_fraction"], 0.0);

    make("E")
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "validation class \"E\" is not a train class",
        ));
}

#[test]
fn info_with_data_audits_backgrounds_and_the_cut_check_clears_them() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    // Flat 40x6 boxes, so that a patch is a 40x40 square reaching far above and below its
    // box, and a fan that ends at x = 90 (black beyond, as outside a sonar's fan).
    for i in 0..12u32 {
        let class = ["A", "B", "C", "D"][i as usize % 4];
        let name = format!("f{i}");
        write_frame(&data, &name, &[(class, 10 + 2 * i, 40, 40, 6)]);
        let path = data.join("Images").join(format!("{name}.png"));
        let mut image = image::open(&path).unwrap().to_luma8();
        for (x, _, p) in image.enumerate_pixels_mut() {
            p.0[0] = if x < 90 { p.0[0].max(1) } else { 0 };
        }
        image.save(&path).unwrap();
    }
    let audit = |out: &Path| {
        let flags = ["--data".as_ref(), data.as_os_str()];
        info_json(&out.join("train.pairs"), &flags)["background_audit"].clone()
    };
    let make = |out: &Path, check: &str| {
        sonarmatch()
            .args(d_args(&data, out))
            .args(["--background-check", check])
            .assert()
            .success();
    };
    let (boxed, cut) = (tmp.path().join("box"), tmp.path().join("cut"));
    make(&boxed, "box");
    make(&cut, "cut");
    // Tested as a box, some squares around the boxes leave the frame (and so the fan).
    let a = audit(&boxed);
    assert_eq!(a["patches"], 30, "6 train objects x 5 background pairs");
    assert!(a["cut_leaves_fan"].as_u64().unwrap() > 0, "{a}");
    // Tested as cut, none does, and none overlaps a box by IoU 0.1.
    let a = audit(&cut);
    assert_eq!(a["patches"], 30);
    assert_eq!(a["crop"], "square");
    assert_eq!(a["cut_leaves_fan"], 0);
    assert_eq!(a["cut_overlaps_box"], 0);
    assert_eq!(a["objects"], 6);
    let params = info_json(&cut.join("train.pairs"), &[])["meta"]["params"].clone();
    assert_eq!(params["background_check"], "cut");

    // Edge-matched backgrounds are recorded, and refused with the cut check, which
    // keeps every background's cut inside the fan.
    let matched = tmp.path().join("matched");
    sonarmatch()
        .args(d_args(&data, &matched))
        .args(["--background-place", "edge-matched"])
        .assert()
        .success();
    let params = info_json(&matched.join("train.pairs"), &[])["meta"]["params"].clone();
    assert_eq!(params["background_place"], "edge-matched");
    sonarmatch()
        .args(d_args(&data, &tmp.path().join("refused")))
        .args([
            "--background-place",
            "edge-matched",
            "--background-check",
            "cut",
        ])
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "need square crops and the box check",
        ));
    assert!(!tmp.path().join("refused").exists());

    // The text form says the same.
    sonarmatch()
        .args(["pairs", "info", "--data"])
        .arg(&data)
        .arg(cut.join("train.pairs"))
        .assert()
        .success()
        .stdout(predicate::str::contains("leave the fan       0 of 30"));
}
