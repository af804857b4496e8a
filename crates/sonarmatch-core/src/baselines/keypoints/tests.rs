//! Behaviour every matcher must show: a patch and its slightly shifted copy give more
//! good matches than two unrelated patches, and a blank patch scores 0 without error.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::PATCH_SIZE;

/// Side of the synthetic scene patches are cut from.
const SCENE: usize = 128;

/// A scene of random bright and dark Gaussian blobs on mid grey with mild speckle:
/// corners, blobs and edges at many scales, as every detector needs something.
fn scene(seed: u64) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut values = vec![110.0f32; SCENE * SCENE];
    for _ in 0..60 {
        let (cx, cy) = (
            rng.random_range(0.0..SCENE as f32),
            rng.random_range(0.0..SCENE as f32),
        );
        let sigma = rng.random_range(1.5f32..6.0);
        let amplitude = rng.random_range(-90.0f32..120.0);
        for (i, v) in values.iter_mut().enumerate() {
            let (x, y) = ((i % SCENE) as f32 - cx, (i / SCENE) as f32 - cy);
            *v += amplitude * (-(x * x + y * y) / (2.0 * sigma * sigma)).exp();
        }
    }
    values
        .iter()
        .map(|v| (v + rng.random_range(-8.0f32..8.0)).clamp(0.0, 255.0) as u8)
        .collect()
}

fn cut(scene: &[u8], x0: usize, y0: usize) -> Patch {
    let pixels = (0..PATCH_SIZE)
        .flat_map(|y| (0..PATCH_SIZE).map(move |x| (x, y)))
        .map(|(x, y)| scene[(y0 + y) * SCENE + x0 + x])
        .collect();
    Patch::from_pixels(pixels).unwrap()
}

/// Thresholds low enough for synthetic 96x96 patches (the defaults find few keypoints).
fn test_matcher(method: KeypointMethod) -> KeypointMatcher {
    let mut params = KeypointParams::default_for(method);
    params.detector_threshold /= match method {
        KeypointMethod::Sift => 4.0,
        KeypointMethod::Surf => 4.0,
        KeypointMethod::Orb => 2.0,
        KeypointMethod::Akaze => 10.0,
    };
    KeypointMatcher::new(method, params).unwrap()
}

fn check_shift_beats_unrelated(a: &Patch, shifted: &Patch, unrelated: &Patch) {
    for method in KeypointMethod::ALL {
        let m = test_matcher(method);
        let kp = m.keypoint_count(a).unwrap();
        let same = m.score(a, shifted).unwrap();
        let other = m.score(a, unrelated).unwrap();
        println!("{method}: {kp} keypoints; shifted {same} good matches, unrelated {other}");
        assert!(kp > 0, "{method} finds no keypoint");
        assert!(
            same > other,
            "{method}: shifted {same} <= unrelated {other}"
        );
    }
}

#[test]
fn shifted_copy_matches_better_than_unrelated_patch() {
    let s = scene(1);
    let a = cut(&s, 10, 12);
    let shifted = cut(&s, 13, 14); // 3 right, 2 down
    let unrelated = cut(&scene(2), 10, 12);
    check_shift_beats_unrelated(&a, &shifted, &unrelated);
}

#[test]
fn blank_patch_scores_zero() {
    let blank = Patch::zeros();
    let textured = cut(&scene(3), 0, 0);
    for method in KeypointMethod::ALL {
        let m = test_matcher(method);
        assert_eq!(m.keypoint_count(&blank).unwrap(), 0, "{method}");
        assert_eq!(m.score(&blank, &blank).unwrap(), 0.0, "{method}");
        assert_eq!(m.score(&blank, &textured).unwrap(), 0.0, "{method}");
        assert_eq!(m.score(&textured, &blank).unwrap(), 0.0, "{method}");
    }
}

#[test]
fn batch_equals_one_by_one_and_names_match() {
    let s = scene(4);
    let patches = [cut(&s, 0, 0), cut(&s, 2, 1), cut(&scene(5), 5, 5)];
    let pairs = [
        (&patches[0], &patches[1]),
        (&patches[0], &patches[2]),
        (&patches[1], &patches[0]),
        (&patches[2], &patches[2]),
    ];
    for method in KeypointMethod::ALL {
        let m = test_matcher(method);
        assert_eq!(m.name(), method.name());
        assert_eq!(m.threshold(), 0.5);
        let one_by_one: Vec<f32> = pairs.iter().map(|(a, b)| m.score(a, b).unwrap()).collect();
        assert_eq!(m.score_batch(&pairs).unwrap(), one_by_one, "{method}");
        let refs: Vec<&Patch> = patches.iter().collect();
        let mean = keypoints_per_patch(&m, &refs).unwrap();
        let by_hand = refs
            .iter()
            .map(|p| m.keypoint_count(p).unwrap())
            .sum::<usize>() as f64
            / 3.0;
        assert_eq!(mean, by_hand);
    }
}

#[test]
fn invalid_params_are_refused() {
    let params = KeypointParams {
        detector_threshold: -1.0,
        ratio: 0.75,
    };
    assert!(KeypointMatcher::new(KeypointMethod::Sift, params).is_err());
}

/// Real sonar: a patch around an annotated object in a water-tank frame, the same
/// window 3 pixels right and 2 down, and a window around a different object.
#[test]
fn watertank_shifted_copy_matches_better() {
    let Ok(root) = std::env::var("SONARMATCH_WATERTANK") else {
        println!("SONARMATCH_WATERTANK unset: skipping the real-frame keypoint test");
        return;
    };
    let path = std::path::Path::new(&root).join("Images/marine-debris-aris3k-100.png");
    let frame = image::open(&path).unwrap().to_luma8();
    let crop = |x0: u32, y0: u32| {
        let pixels = (0..PATCH_SIZE as u32)
            .flat_map(|y| (0..PATCH_SIZE as u32).map(move |x| (x, y)))
            .map(|(x, y)| frame.get_pixel(x0 + x, y0 + y)[0])
            .collect();
        Patch::from_pixels(pixels).unwrap()
    };
    // marine-debris-aris3k-100.xml: Valve at x 189, y 114, w 70, h 23 (centre 224, 125);
    // Bottle at x 50, y 148 (window from its top-left corner).
    let a = crop(176, 77);
    let shifted = crop(179, 79);
    let unrelated = crop(40, 140);
    check_shift_beats_unrelated(&a, &shifted, &unrelated);
}

/// Patches 0 and 1 are shifted cuts of one scene, 2 and 3 of others; pairs (0,1) and
/// (2,3)... are labelled by whether both come from the same scene.
fn small_pair_set() -> crate::pairs::PairSet {
    use crate::pairs::{Pair, PairKind, PairSet, PatchInfo};
    let (s1, s2) = (scene(6), scene(7));
    let patches = vec![
        cut(&s1, 4, 4),
        cut(&s1, 6, 5),
        cut(&s2, 4, 4),
        cut(&s2, 7, 6),
    ];
    let info = |i: usize| PatchInfo {
        source: format!("synthetic-{i}"),
        class: Some(if i < 2 { "one" } else { "two" }.into()),
        bbox: None,
        box_index: None,
    };
    let pair = |a: u32, b: u32| Pair {
        a,
        b,
        label: (a < 2) == (b < 2),
        kind: if (a < 2) == (b < 2) {
            PairKind::ObjObjPos
        } else {
            PairKind::ObjObjNeg
        },
    };
    PairSet {
        patch_info: (0..patches.len()).map(info).collect(),
        patches,
        pairs: vec![pair(0, 1), pair(2, 3), pair(0, 2), pair(1, 3), pair(0, 3)],
        meta: serde_json::Value::Null,
    }
}

#[test]
fn pair_set_scores_equal_batch_scores_and_tuning_uses_them() {
    let set = small_pair_set();
    for method in KeypointMethod::ALL {
        let m = test_matcher(method);
        let pairs: Vec<_> = (0..set.len()).map(|i| set.patches_of(i)).collect();
        let scored = score_pair_set(&m, &set).unwrap();
        assert_eq!(scored.scores, m.score_batch(&pairs).unwrap(), "{method}");
        let refs: Vec<&Patch> = set.patches.iter().collect();
        assert_eq!(
            scored.keypoints_per_patch,
            keypoints_per_patch(&m, &refs).unwrap()
        );
    }
    // AUC tuning on these pairs: the chosen threshold is a grid point with the best AUC.
    let (best, points) = tune_threshold_by_auc(KeypointMethod::Surf, &set).unwrap();
    let top = points.iter().map(|p| p.auc).fold(f64::MIN, f64::max);
    assert!(points.iter().any(|p| p.params == best && p.auc == top));
}

/// OpenCV's matchers behind the same interface: the same behaviour as the native ones,
/// and close to them where both follow the same paper step by step.
#[cfg(feature = "opencv")]
mod opencv_backend {
    use super::*;

    /// The OpenCV methods, at the test thresholds.
    fn opencv_matchers() -> Vec<KeypointMatcher> {
        [
            KeypointMethod::Sift,
            KeypointMethod::Orb,
            KeypointMethod::Akaze,
        ]
        .into_iter()
        .map(|m| {
            KeypointMatcher::with_backend(m, *test_matcher(m).params(), KeypointBackend::OpenCv)
                .unwrap()
        })
        .collect()
    }

    #[test]
    fn shifted_copy_beats_unrelated_and_blank_scores_zero() {
        let s = scene(1);
        let (a, shifted, unrelated) = (cut(&s, 10, 12), cut(&s, 13, 14), cut(&scene(2), 10, 12));
        let blank = Patch::zeros();
        for m in opencv_matchers() {
            let name = m.name();
            assert!(name.starts_with("opencv-"), "{name}");
            let (kp, same, other) = (
                m.keypoint_count(&a).unwrap(),
                m.score(&a, &shifted).unwrap(),
                m.score(&a, &unrelated).unwrap(),
            );
            println!("{name}: {kp} keypoints; shifted {same} good matches, unrelated {other}");
            assert!(kp > 0, "{name} finds no keypoint");
            assert!(same > other, "{name}: shifted {same} <= unrelated {other}");
            assert_eq!(m.keypoint_count(&blank).unwrap(), 0, "{name}");
            assert_eq!(m.score(&blank, &a).unwrap(), 0.0, "{name}");
        }
    }

    /// Our SIFT follows OpenCV's step by step: on the same patches the keypoint
    /// counts agree within a few percent (float summation order differs, so a keypoint
    /// right at the contrast threshold can go either way).
    #[test]
    fn sift_keypoint_counts_agree_with_native() {
        let native = test_matcher(KeypointMethod::Sift);
        let opencv = &opencv_matchers()[0];
        let (mut ours, mut theirs) = (0usize, 0usize);
        for seed in 10..16 {
            let p = cut(&scene(seed), 8, 8);
            ours += native.keypoint_count(&p).unwrap();
            theirs += opencv.keypoint_count(&p).unwrap();
        }
        println!("SIFT keypoints on 6 patches: native {ours}, OpenCV {theirs}");
        let gap = ours.abs_diff(theirs) as f64 / theirs.max(1) as f64;
        assert!(theirs > 0 && gap < 0.05, "native {ours} vs OpenCV {theirs}");
    }

    #[test]
    fn pair_sets_and_names_work_as_for_native() {
        let set = small_pair_set();
        for m in opencv_matchers() {
            let pairs: Vec<_> = (0..set.len()).map(|i| set.patches_of(i)).collect();
            let scored = score_pair_set(&m, &set).unwrap();
            assert_eq!(
                scored.scores,
                m.score_batch(&pairs).unwrap(),
                "{}",
                m.name()
            );
            assert_eq!(
                KeypointBackend::parse_scorer_name(&m.name()),
                Some((m.method(), KeypointBackend::OpenCv))
            );
        }
        let surf = KeypointMatcher::with_backend(
            KeypointMethod::Surf,
            KeypointParams::default_for(KeypointMethod::Surf),
            KeypointBackend::OpenCv,
        );
        assert!(surf.is_err());
    }
}
