//! Which objects and frames belong to which side of a split (PROTOCOL.md, "Splits").
//!
//! - **D** (unseen objects): train classes on one side, test classes on the other; frames
//!   that hold any test-class object give no background to the train side.
//! - **S** (same objects): a seeded share of the frames forms the test side.
//! - Validation: a seeded 10% of D's train-side objects, per class, for early stopping; or
//!   whole train classes held out, so that validation, like the test side, is classes the
//!   network never saw (issue 13, section 3); their frames, like the test classes',
//!   then give no background to the train side.

use std::collections::{BTreeMap, BTreeSet};

use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// PROTOCOL.md's train classes for split D on the water-tank data.
pub const WATERTANK_D_TRAIN: &[&str] = &[
    "Bottle",
    "Can",
    "Chain",
    "Drink-carton",
    "Hook",
    "Propeller",
    "Tire",
];
/// PROTOCOL.md's test (unseen) classes for split D on the water-tank data.
pub const WATERTANK_D_TEST: &[&str] = &["Valve", "Shampoo-bottle", "Standing-bottle"];
/// Classes that are ground truth for background overlap but never objects.
pub const DEFAULT_IGNORED: &[&str] = &["Wall"];
/// Share of frames in S's test side.
pub const DEFAULT_S_TEST_FRACTION: f64 = 0.15;
/// Share of D's train-side objects held out for validation.
pub const DEFAULT_VAL_FRACTION: f64 = 0.10;

/// Which split to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitKind {
    D,
    S,
}

/// One side of a split: the objects whose pairs it holds, and the frames it may take
/// background patches from. Both hold indices into the caller's object and frame lists.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Side {
    pub name: &'static str,
    pub objects: Vec<usize>,
    pub background_frames: Vec<usize>,
}

/// The minimal view of an object that splitting needs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjectKey {
    pub class: String,
    pub frame: usize,
}

/// How split D chooses its validation side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Validation<'a> {
    /// `round(f * n)` objects of each train class (at least 2 where the class has 4 or
    /// more, so each keeps positives on both sides); 0 for no validation side.
    Fraction(f64),
    /// Every object of these train classes: they leave training, and like the test
    /// classes' frames, their frames give no background to training (and give it to the
    /// validation side unless the test side owns them).
    Classes(&'a [String]),
}

/// Checks validation classes against the train classes: each a train class, none twice,
/// at least one held out and at least one left to train on. The one copy of these rules:
/// [`crate::pairs::make::PairParams`] calls it before any frame is read, [`split_d`] for
/// callers that come to it directly.
///
/// # Errors
/// Naming the class, or the counts.
pub fn check_held_out(held: &[String], train_classes: &[String]) -> Result<()> {
    for (i, c) in held.iter().enumerate() {
        if held[..i].contains(c) {
            return Err(Error::Config(format!(
                "validation class {c:?} is given twice"
            )));
        }
        if !train_classes.contains(c) {
            return Err(Error::Config(format!(
                "validation class {c:?} is not a train class (train classes: {})",
                train_classes.join(", ")
            )));
        }
    }
    if held.is_empty() || held.len() >= train_classes.len() {
        return Err(Error::Config(format!(
            "validation classes must be at least one and fewer than the {} train \
             classes, got {}",
            train_classes.len(),
            held.len()
        )));
    }
    Ok(())
}

/// Split D: train side (less the validation objects), validation side, test side.
///
/// Every class in either list must exist; objects of classes in neither list are left out
/// (and counted by the caller).
pub fn split_d(
    objects: &[ObjectKey],
    frame_count: usize,
    train_classes: &[String],
    test_classes: &[String],
    validation: Validation<'_>,
    rng: &mut impl Rng,
) -> Result<Vec<Side>> {
    match validation {
        Validation::Fraction(f) if !(0.0..1.0).contains(&f) => {
            return Err(Error::Config(format!(
                "validation fraction must be in [0, 1), got {f}"
            )));
        }
        Validation::Classes(held) => check_held_out(held, train_classes)?,
        Validation::Fraction(_) => {}
    }
    let present: BTreeSet<&str> = objects.iter().map(|o| o.class.as_str()).collect();
    for class in train_classes.iter().chain(test_classes) {
        if !present.contains(class.as_str()) {
            return Err(Error::Config(format!(
                "class {class:?} in the split lists has no object in the data (classes: {})",
                present.iter().copied().collect::<Vec<_>>().join(", ")
            )));
        }
    }
    if let Some(c) = train_classes.iter().find(|c| test_classes.contains(c)) {
        return Err(Error::Config(format!(
            "class {c:?} is in both the train and the test list"
        )));
    }
    let test_frames: BTreeSet<usize> = objects
        .iter()
        .filter(|o| test_classes.contains(&o.class))
        .map(|o| o.frame)
        .collect();

    let mut by_class: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, o) in objects.iter().enumerate() {
        if train_classes.contains(&o.class) {
            by_class.entry(o.class.as_str()).or_default().push(i);
        }
    }
    let mut train = Vec::new();
    let mut val = Vec::new();
    let mut val_frames = BTreeSet::new();
    for (class, members) in &by_class {
        match validation {
            Validation::Fraction(f) => {
                let mut members = members.clone();
                members.shuffle(rng);
                let mut n_val = (f * members.len() as f64).round() as usize;
                if f > 0.0 && members.len() >= 4 {
                    n_val = n_val.max(2);
                }
                val.extend_from_slice(&members[..n_val]);
                train.extend_from_slice(&members[n_val..]);
            }
            Validation::Classes(held) if held.iter().any(|h| h == class) => {
                val.extend_from_slice(members);
                val_frames.extend(members.iter().map(|&i| objects[i].frame));
            }
            Validation::Classes(_) => train.extend_from_slice(members),
        }
    }
    train.sort_unstable();
    val.sort_unstable();
    let test: Vec<usize> = (0..objects.len())
        .filter(|&i| test_classes.contains(&objects[i].class))
        .collect();
    let train_frames: Vec<usize> = (0..frame_count)
        .filter(|f| !test_frames.contains(f) && !val_frames.contains(f))
        .collect();
    // Held-out classes keep their frames' background, minus frames the test side owns;
    // a fraction of objects shares the train side's frames.
    let val_background: Vec<usize> = match validation {
        Validation::Classes(_) => val_frames
            .iter()
            .copied()
            .filter(|f| !test_frames.contains(f))
            .collect(),
        Validation::Fraction(_) => train_frames.clone(),
    };
    let mut sides = vec![Side {
        name: "train",
        objects: train,
        background_frames: train_frames,
    }];
    if !val.is_empty() {
        sides.push(Side {
            name: "val",
            objects: val,
            background_frames: val_background,
        });
    }
    sides.push(Side {
        name: "test",
        objects: test,
        background_frames: test_frames.into_iter().collect(),
    });
    Ok(sides)
}

/// Split S: a seeded `test_fraction` of the frames; only the test side is returned.
pub fn split_s(
    objects: &[ObjectKey],
    frame_count: usize,
    test_fraction: f64,
    rng: &mut impl Rng,
) -> Result<Vec<Side>> {
    if !(test_fraction > 0.0 && test_fraction <= 1.0) {
        return Err(Error::Config(format!(
            "S test fraction must be in (0, 1], got {test_fraction}"
        )));
    }
    let mut frames: Vec<usize> = (0..frame_count).collect();
    frames.shuffle(rng);
    let n_test = ((test_fraction * frame_count as f64).round() as usize).clamp(1, frame_count);
    let mut test_frames = frames[..n_test].to_vec();
    test_frames.sort_unstable();
    let chosen: BTreeSet<usize> = test_frames.iter().copied().collect();
    let test = (0..objects.len())
        .filter(|&i| chosen.contains(&objects[i].frame))
        .collect();
    Ok(vec![Side {
        name: "test",
        objects: test,
        background_frames: test_frames,
    }])
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn objects() -> Vec<ObjectKey> {
        // Frames 0..10 hold 2 "A" each, frames 10..15 hold one "B" each, frame 15 one "C".
        let mut v = Vec::new();
        for f in 0..10 {
            v.push(ObjectKey {
                class: "A".into(),
                frame: f,
            });
            v.push(ObjectKey {
                class: "A".into(),
                frame: f,
            });
        }
        for f in 10..15 {
            v.push(ObjectKey {
                class: "B".into(),
                frame: f,
            });
        }
        v.push(ObjectKey {
            class: "C".into(),
            frame: 15,
        });
        v
    }

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn d_separates_classes_and_frames() {
        let objs = objects();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let sides = split_d(
            &objs,
            17,
            &names(&["A"]),
            &names(&["B"]),
            Validation::Fraction(0.1),
            &mut rng,
        )
        .unwrap();
        let (train, val, test) = (&sides[0], &sides[1], &sides[2]);
        // 20 A objects: round(0.1 * 20) = 2 to validation, 18 stay.
        assert_eq!((train.objects.len(), val.objects.len()), (18, 2));
        assert_eq!(test.objects.len(), 5);
        // C is in neither list: left out.
        assert!(!train.objects.contains(&25) && !test.objects.contains(&25));
        // Frames 10..15 hold B: they give no background to train; 17 - 5 = 12 remain.
        assert_eq!(train.background_frames.len(), 12);
        assert!(train
            .background_frames
            .iter()
            .all(|f| !(10..15).contains(f)));
        assert_eq!(test.background_frames, vec![10, 11, 12, 13, 14]);
    }

    #[test]
    fn d_rejects_unknown_and_overlapping_classes() {
        let objs = objects();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let e = split_d(
            &objs,
            17,
            &names(&["A"]),
            &names(&["Z"]),
            Validation::Fraction(0.1),
            &mut rng,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("\"Z\""), "{e}");
        assert!(split_d(
            &objs,
            17,
            &names(&["A"]),
            &names(&["A"]),
            Validation::Fraction(0.1),
            &mut rng
        )
        .is_err());
    }

    #[test]
    fn d_can_hold_out_whole_classes_for_validation() {
        // Train classes A (frames 0..10, 2 each) and C (frame 15); B (frames 10..15) is
        // the test class; C is held out for validation.
        let objs = objects();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let held = names(&["C"]);
        let sides = split_d(
            &objs,
            17,
            &names(&["A", "C"]),
            &names(&["B"]),
            Validation::Classes(&held),
            &mut rng,
        )
        .unwrap();
        let (train, val, test) = (&sides[0], &sides[1], &sides[2]);
        // Every A object trains (no fraction is taken), C's one object validates.
        assert_eq!(train.objects, (0..20).collect::<Vec<_>>());
        assert_eq!(val.objects, vec![25]);
        assert_eq!(test.objects.len(), 5);
        // 17 frames less B's five and C's one give train background; C's frame is the
        // validation side's.
        assert_eq!(train.background_frames.len(), 11);
        assert!(!train.background_frames.contains(&15));
        assert_eq!(val.background_frames, vec![15]);
    }

    #[test]
    fn d_refuses_validation_classes_outside_training() {
        let objs = objects();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let train = names(&["A", "C"]);
        let test = names(&["B"]);
        let unknown = names(&["B"]);
        let e = split_d(
            &objs,
            17,
            &train,
            &test,
            Validation::Classes(&unknown),
            &mut rng,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("\"B\" is not a train class"), "{e}");
        let all = names(&["A", "C"]);
        let e = split_d(
            &objs,
            17,
            &train,
            &test,
            Validation::Classes(&all),
            &mut rng,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("fewer than the 2 train classes"), "{e}");
    }

    #[test]
    fn held_out_classes_are_checked_once_for_both_callers() {
        let train = names(&["A", "B", "C"]);
        let err = |held: &[&str]| {
            check_held_out(&names(held), &train)
                .unwrap_err()
                .to_string()
        };
        assert!(err(&["A", "A"]).contains("\"A\" is given twice"));
        assert!(err(&["D"]).contains("\"D\" is not a train class (train classes: A, B, C)"));
        assert!(err(&[]).contains("at least one and fewer than the 3 train classes, got 0"));
        assert!(err(&["A", "B", "C"]).contains("got 3"));
        assert!(check_held_out(&names(&["A", "B"]), &train).is_ok());
    }

    #[test]
    fn s_takes_a_share_of_frames() {
        let objs = objects();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let sides = split_s(&objs, 20, 0.15, &mut rng).unwrap();
        // round(0.15 * 20) = 3 frames.
        assert_eq!(sides[0].background_frames.len(), 3);
        for &o in &sides[0].objects {
            assert!(sides[0].background_frames.contains(&objs[o].frame));
        }
    }
}
