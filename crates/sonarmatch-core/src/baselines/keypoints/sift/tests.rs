//! This SIFT against kornia-imgproc's, the implementation it replaces (itself checked
//! against OpenCV's keypoint counts and AUC on the real pairs): the same keypoints and
//! descriptors, bit for bit, on sonar-like patches at the two thresholds the reports
//! use.

use kornia_imgproc::features::{sift_detect_and_compute, FirstOctave, SiftConfig, SiftWorkspace};

use super::*;
use crate::baselines::keypoints::fixtures::{sonar_patch, watertank_windows};

/// Every field of every keypoint and every descriptor value as bit patterns, so that
/// comparing two results compares bits (not `==` on floats, for which -0 is 0).
fn bits(result: &(Vec<Keypoint>, Vec<f32>)) -> (Vec<[u32; 6]>, Vec<u32>) {
    let kps = result
        .0
        .iter()
        .map(|k| {
            [
                k.x.to_bits(),
                k.y.to_bits(),
                k.size.to_bits(),
                k.angle.to_bits(),
                k.response.to_bits(),
                k.octave as u32,
            ]
        })
        .collect();
    (kps, result.1.iter().map(|v| v.to_bits()).collect())
}

fn kornia(pixels: &[f32], w: usize, h: usize, contrast: f64) -> (Vec<Keypoint>, Vec<f32>) {
    let config = SiftConfig {
        contrast_threshold: contrast,
        ..SiftConfig::default()
    };
    let f = sift_detect_and_compute(
        &mut SiftWorkspace::new(),
        pixels,
        w,
        h,
        &config,
        FirstOctave::Double,
        usize::MAX,
        false,
    )
    .unwrap();
    let kps = f
        .keypoints
        .iter()
        .map(|k| Keypoint {
            x: k.x,
            y: k.y,
            size: k.size,
            angle: k.angle,
            response: k.response,
            octave: k.octave,
        })
        .collect();
    (kps, f.descriptors)
}

fn ours(pixels: &[f32], contrast: f64) -> (Vec<Keypoint>, Vec<f32>) {
    detect_and_describe(
        &mut Workspace::default(),
        pixels,
        PATCH_SIZE,
        PATCH_SIZE,
        &Config::with_contrast(contrast),
    )
}

/// Asserts that ours and kornia's give the same bits on a `w x h` image at both report
/// thresholds, naming `what` if not; returns the keypoints found.
fn assert_as_kornia(ws: &mut Workspace, pixels: &[f32], w: usize, h: usize, what: &str) -> usize {
    let mut found = 0;
    for contrast in [DEFAULT_CONTRAST_THRESHOLD, 0.0035] {
        let want = kornia(pixels, w, h, contrast);
        let got = detect_and_describe(ws, pixels, w, h, &Config::with_contrast(contrast));
        assert_eq!(got.0.len(), want.0.len(), "{what}, contrast {contrast}");
        assert_eq!(bits(&got), bits(&want), "{what}, contrast {contrast}");
        found += got.0.len();
    }
    found
}

#[test]
fn keypoints_and_descriptors_are_kornias_bit_for_bit() {
    let mut total = 0;
    // One workspace across patches and thresholds, as a thread reuses it.
    let mut ws = Workspace::default();
    for seed in 0..24 {
        let what = format!("seed {seed}");
        total += assert_as_kornia(&mut ws, &sonar_patch(seed), PATCH_SIZE, PATCH_SIZE, &what);
    }
    // The comparison compared something: sonar patches have keypoints at both thresholds.
    assert!(
        total > 24 * 20,
        "only {total} keypoints on 48 patch-thresholds"
    );
}

/// Other sizes than the patches': odd, not square, a narrow last octave.
#[test]
fn odd_sizes_are_kornias_bit_for_bit() {
    let patch = sonar_patch(5);
    let mut ws = Workspace::default();
    for (w, h) in [(61usize, 47usize), (33, 90), (8, 8), (12, 40)] {
        let pixels: Vec<f32> = (0..w * h)
            .map(|i| patch[(i / w) * PATCH_SIZE + i % w])
            .collect();
        assert_as_kornia(&mut ws, &pixels, w, h, &format!("{w} x {h}"));
    }
}

#[test]
fn a_flat_patch_has_no_keypoint() {
    let (kps, desc) = ours(&vec![77.0; PATCH_SIZE * PATCH_SIZE], 0.0035);
    assert!(kps.is_empty() && desc.is_empty());
}

#[test]
fn the_upsampled_patch_gives_seven_octaves_of_which_four_are_searched() {
    // 192: round(log2 192 - 2) + 1 = round(5.58) + 1 = 7; 192, 96, 48, 24 are >= 16.
    assert_eq!(octave_count(2 * PATCH_SIZE), 7);
    let (kps, _) = ours(&sonar_patch(3), 0.0035);
    let octaves: std::collections::BTreeSet<i32> =
        kps.iter().map(|k| (k.octave & 255) as i8 as i32).collect();
    assert!(octaves.iter().all(|o| (-1..=2).contains(o)), "{octaves:?}");
}

#[test]
fn layer_sigmas_compose_to_the_next_octave() {
    // Blurring layer 0 (sigma 1.6) by each increment in turn gives 1.6 * 2^(i/3).
    let s = layer_sigmas(1.6);
    let mut total = 1.6f64;
    for (i, inc) in s.iter().enumerate().skip(1) {
        total = (total * total + inc * inc).sqrt();
        assert!((total - 1.6 * 2f64.powf(i as f64 / 3.0)).abs() < 1e-12);
    }
}

#[test]
fn duplicates_are_dropped_and_the_order_is_opencvs() {
    let k = |x: f32, y: f32, size: f32, response: f32| Keypoint {
        x,
        y,
        size,
        angle: 10.0,
        response,
        octave: 0,
    };
    let kps = [
        k(2.0, 1.0, 3.0, 0.1),
        k(1.0, 5.0, 3.0, 0.1),
        k(2.0, 1.0, 3.0, 0.2),
        k(1.0, 5.0, 4.0, 0.1),
    ];
    // x ascending; at x = 1 the larger size first; at (2, 1) the two equal in position,
    // size and angle are one, the higher response kept.
    assert_eq!(sorted_unique(&kps), vec![3, 1, 2]);
}

/// The same comparison on real sonar: 96 x 96 windows on a grid over 10 water-tank
/// frames (fan edges, objects, background and the black outside of the fan).
#[test]
fn watertank_windows_are_kornias_bit_for_bit() {
    let Ok(root) = std::env::var("SONARMATCH_WATERTANK") else {
        println!("SONARMATCH_WATERTANK unset: skipping the real-frame SIFT comparison");
        return;
    };
    let mut ws = Workspace::default();
    let (mut windows, mut total) = (0, 0);
    for (what, window) in watertank_windows(std::path::Path::new(&root)) {
        let pixels: Vec<f32> = window.iter().map(|&p| f32::from(p)).collect();
        total += assert_as_kornia(&mut ws, &pixels, PATCH_SIZE, PATCH_SIZE, &what);
        windows += 1;
    }
    println!("{windows} windows, {total} keypoints, all identical");
    assert!(windows >= 200 && total > 5_000);
}
