//! Checks on the real water-tank data (PROTOCOL.md's figures). They need the data, which
//! never enters the repository: set SONARMATCH_WATERTANK to its folder (`.ci/run` does).

use sonarmatch_core::progress::Silent;
use std::path::PathBuf;

use sonarmatch_core::data::Dataset;
use sonarmatch_core::fan::FanMask;
use sonarmatch_core::pairs::make::{make_from_frames, PairParams};
use sonarmatch_core::pairs::split::SplitKind;
use sonarmatch_core::pairs::PairKind;

fn data_dir() -> Option<PathBuf> {
    match std::env::var_os("SONARMATCH_WATERTANK") {
        Some(dir) => Some(PathBuf::from(dir)),
        None => {
            eprintln!("SONARMATCH_WATERTANK is not set: skipping the real-data test");
            None
        }
    }
}

#[test]
fn watertank_split_d_matches_the_protocol() {
    let Some(dir) = data_dir() else { return };
    let (dataset, report) = Dataset::load(&dir, &Silent).expect("the water-tank data loads");
    assert_eq!(dataset.frames.len(), 1868);
    let counts = dataset.class_counts();
    assert_eq!(counts.values().sum::<usize>(), 3882);
    assert_eq!(counts["Wall"], 1056);
    assert_eq!(counts["Tire"], 615);
    assert_eq!(counts.len(), 11);
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);

    let params = PairParams::watertank(SplitKind::D, 42).check().unwrap();
    let (sets, warnings) = make_from_frames(&dataset, &params, &Silent).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let names: Vec<&str> = sets.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["train", "val", "test"]);
    let objects = |i: usize| -> usize { sets[i].1.class_counts().iter().map(|(_, n)| n).sum() };
    // 2,826 objects: 2,410 on the train side (train + validation), 416 on the test side.
    assert_eq!(objects(0) + objects(1), 2410);
    assert_eq!(objects(2), 416);
    // 20 pairs an object, half of them positive.
    assert_eq!(sets[0].1.len() + sets[1].1.len(), 48_200);
    assert_eq!(sets[2].1.len(), 8_320);
    for (_, set) in &sets {
        assert_eq!(2 * set.positives(), set.len());
    }
    // The test side holds only the unseen classes, and the train side none of them.
    let test_classes: Vec<String> = sets[2]
        .1
        .class_counts()
        .into_iter()
        .map(|(c, _)| c)
        .collect();
    assert_eq!(test_classes, ["Shampoo-bottle", "Standing-bottle", "Valve"]);

    let frame_of = |name: &str| dataset.frames.iter().position(|f| f.name == name).unwrap();
    let test_frames: std::collections::BTreeSet<usize> = dataset
        .frames
        .iter()
        .enumerate()
        .filter(|(_, f)| {
            f.objects
                .iter()
                .any(|o| params.test_classes.contains(&o.class))
        })
        .map(|(i, _)| i)
        .collect();
    let mut fans = std::collections::HashMap::new();
    for (side, set) in &sets {
        for (i, pair) in set.pairs.iter().enumerate() {
            if pair.kind != PairKind::ObjBgNeg {
                continue;
            }
            let info = &set.patch_info[pair.b as usize];
            assert!(
                info.class.is_none(),
                "pair {i}: background patch has a class"
            );
            let f = frame_of(&info.source);
            if *side != "test" {
                assert!(
                    !test_frames.contains(&f),
                    "train-side background from a test frame"
                );
            }
            let bbox = info.bbox.unwrap();
            let frame = &dataset.frames[f];
            for gt in &frame.objects {
                assert!(
                    gt.bbox.iou(&bbox) < 0.1,
                    "{}: background overlaps {}",
                    frame.name,
                    gt.class
                );
            }
            let fan = fans
                .entry(f)
                .or_insert_with(|| FanMask::from_frame(&frame.load_image().unwrap()));
            for (x, y) in bbox.corners() {
                assert!(
                    fan.contains(x, y),
                    "{}: background corner outside the fan",
                    frame.name
                );
            }
        }
    }
}

#[test]
fn watertank_split_s_holds_out_frames() {
    let Some(dir) = data_dir() else { return };
    let (dataset, _) = Dataset::load(&dir, &Silent).unwrap();
    let params = PairParams::watertank(SplitKind::S, 42).check().unwrap();
    let (sets, _) = make_from_frames(&dataset, &params, &Silent).unwrap();
    assert_eq!(sets.len(), 1);
    let test = &sets[0].1;
    // round(0.15 * 1868) = 280 frames; about 15% of the 2,826 objects, 20 pairs each.
    let objects: usize = test.class_counts().iter().map(|(_, n)| n).sum();
    assert_eq!(test.len(), 20 * objects);
    assert!(
        (300..560).contains(&objects),
        "{objects} objects on S's test side"
    );
    assert_eq!(test.class_counts().len(), 10, "S keeps every object class");
}
