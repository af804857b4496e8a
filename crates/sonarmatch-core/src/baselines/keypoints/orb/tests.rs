//! This ORB against kornia-imgproc's `detect_and_extract_u8`, the implementation it
//! replaces: the same keypoints (positions, angles, levels) and descriptors, bit for bit,
//! in the same order, on sonar-like patches, other image sizes and real frames.

use kornia_image::{Image, ImageError, ImageSize};
use kornia_imgproc::features::OrbDetector;

use super::brief::{brief, pack_bits, round_ties_even_small};
use super::orientation::{centroid_angle, RowSums};
use super::pattern::PATTERN;
use super::*;
use crate::baselines::keypoints::fixtures::{sonar_patch, watertank_windows};

/// FAST thresholds of the reports (OpenCV's default and the tuned 10) and a low one.
const THRESHOLDS: [f64; 3] = [DEFAULT_FAST_THRESHOLD, 10.0, 4.0];

type Bits = (Vec<[u32; 4]>, Vec<[u8; 32]>);

/// kornia's ORB with one FAST threshold for both of its tiers, as ours has.
fn kornia_orb(
    pixels: &[u8],
    w: usize,
    h: usize,
    threshold: f64,
) -> std::result::Result<kornia_imgproc::features::OrbFeatures, ImageError> {
    let fraction = (threshold / GREY_MAX) as f32;
    let detector = OrbDetector {
        ini_fast_threshold: fraction,
        min_fast_threshold: fraction,
        ..OrbDetector::default()
    };
    let size = ImageSize {
        width: w,
        height: h,
    };
    detector.detect_and_extract_u8(&Image::<u8, 1>::new(size, pixels.to_vec())?)
}

fn kornia(pixels: &[u8], w: usize, h: usize, threshold: f64) -> Bits {
    let f = kornia_orb(pixels, w, h, threshold).unwrap();
    let kps = (0..f.len())
        .map(|i| {
            [
                f.keypoints_xy[i][0].to_bits(),
                f.keypoints_xy[i][1].to_bits(),
                f.orientations[i].to_bits(),
                u32::from(f.octaves[i]),
            ]
        })
        .collect();
    (kps, f.descriptors)
}

fn ours(pixels: &[u8], w: usize, h: usize, threshold: f64) -> Bits {
    let (kps, descriptors) = detect_and_describe(pixels, w, h, threshold).unwrap();
    let kps = kps
        .iter()
        .map(|k| {
            [
                k.xy[0].to_bits(),
                k.xy[1].to_bits(),
                k.angle.to_bits(),
                u32::from(k.octave),
            ]
        })
        .collect();
    (kps, descriptors)
}

/// Asserts that ours and kornia's agree at every threshold; returns the keypoints found.
fn assert_as_kornia(pixels: &[u8], w: usize, h: usize, what: &str) -> usize {
    let mut found = 0;
    for threshold in THRESHOLDS {
        let want = kornia(pixels, w, h, threshold);
        let got = ours(pixels, w, h, threshold);
        assert_eq!(got.0.len(), want.0.len(), "{what}, FAST {threshold}");
        assert_eq!(got, want, "{what}, FAST {threshold}");
        found += got.0.len();
    }
    found
}

fn as_grey(values: &[f32]) -> Vec<u8> {
    values.iter().map(|&v| v as u8).collect()
}

#[test]
fn keypoints_and_descriptors_are_kornias_bit_for_bit() {
    let mut total = 0;
    for seed in 0..24 {
        let pixels = as_grey(&sonar_patch(seed));
        total += assert_as_kornia(&pixels, PATCH_SIZE, PATCH_SIZE, &format!("patch {seed}"));
    }
    assert!(
        total > 2_000,
        "only {total} keypoints: the patches test little"
    );
}

#[test]
fn other_sizes_are_kornias_bit_for_bit() {
    // Wider than high, odd sides, 48 (whose second level, 40, is the smallest with room
    // for a descriptor), 40 and 39 at that limit, and too small for a corner.
    let patch = as_grey(&sonar_patch(7));
    let mut found = 0;
    for (w, h) in [(96, 61), (61, 96), (90, 47), (48, 48), (40, 40)] {
        let cut: Vec<u8> = (0..w * h)
            .map(|i| patch[(i / w) * PATCH_SIZE + i % w])
            .collect();
        found += assert_as_kornia(&cut, w, h, &format!("{w}x{h}"));
    }
    assert!(found > 300, "only {found} keypoints over the odd sizes");
    for (w, h) in [(39, 60), (33, 33), (12, 40), (1, 1), (2, 3)] {
        let cut: Vec<u8> = (0..w * h)
            .map(|i| patch[(i / w) * PATCH_SIZE + i % w])
            .collect();
        assert_eq!(assert_as_kornia(&cut, w, h, &format!("{w}x{h}")), 0);
    }
    // One pixel wide or high: kornia's pyramid fails at its first reduction, and so does ours.
    for (w, h) in [(1, 100), (100, 1)] {
        let thin = vec![50u8; w * h];
        assert!(kornia_orb(&thin, w, h, 10.0).is_err(), "kornia {w}x{h}");
        assert!(
            detect_and_describe(&thin, w, h, 10.0).is_err(),
            "ours {w}x{h}"
        );
    }
    // Twice a patch side by side: 192 x 96 starts with two columns of cells.
    let wide: Vec<u8> = (0..192 * PATCH_SIZE)
        .map(|i| patch[(i / 192) * PATCH_SIZE + (i % 192) % PATCH_SIZE])
        .collect();
    assert!(assert_as_kornia(&wide, 192, PATCH_SIZE, "192x96") > 0);
}

#[test]
fn a_flat_patch_has_no_keypoint() {
    let flat = vec![90u8; PATCH_SIZE * PATCH_SIZE];
    let (kps, descriptors) = detect_and_describe(&flat, PATCH_SIZE, PATCH_SIZE, 10.0).unwrap();
    assert!(kps.is_empty() && descriptors.is_empty());
}

#[test]
fn a_96_pixel_patch_has_eight_levels_and_budgets_summing_to_500() {
    let base = ImageSize {
        width: PATCH_SIZE,
        height: PATCH_SIZE,
    };
    // 96 / 1.2^k rounded half to even: 80, 66.7, 55.6, 46.3, 38.6, 32.2, 26.8.
    let sides: Vec<usize> = (1..LEVELS).map(|k| level_size(base, k).width).collect();
    assert_eq!(sides, vec![80, 67, 56, 46, 39, 32, 27]);
    // 500 (1 - 1/1.2) / (1 - 1.2^-8) = 83.33 / 0.7674 = 108.6 on the first level, then
    // each 1/1.2 of the one before (90.5, 75.4), rounded; the last takes the rest.
    let budgets = features_per_level();
    assert_eq!(budgets.iter().sum::<usize>(), FEATURES);
    assert_eq!(budgets[..3], [109, 90, 75]);
}

#[test]
fn the_descriptor_compares_the_rotated_pairs() {
    // An image brighter to the right: a pair's bit is set when its first point lies left
    // of its second. Unrotated, a point (x, y) of the pattern is column x, row y.
    let w = 64;
    let ramp: Vec<u8> = (0..w * w).map(|i| (i % w) as u8 * 3).collect();
    let centre = (32 * w + 32) as isize;
    let d = brief(&ramp, w, centre, 0.0);
    for (j, p) in PATTERN.iter().enumerate() {
        let set = d[j / 8] >> (j % 8) & 1 == 1;
        assert_eq!(set, p[0] < p[2], "pair {j}: {p:?}");
    }
    // Turned by a right angle (sin 1, cos about 0) the column becomes -y: the bit is set
    // when the first point's y is the larger.
    let d = brief(&ramp, w, centre, std::f32::consts::FRAC_PI_2);
    for (j, p) in PATTERN.iter().enumerate() {
        let set = d[j / 8] >> (j % 8) & 1 == 1;
        assert_eq!(set, p[1] > p[3], "pair {j} turned: {p:?}");
    }
}

#[test]
fn the_shift_rounds_half_to_even_as_round_ties_even() {
    for v in [
        0.0f32, 0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 18.49, -18.51, 0.49999997, 7.0,
    ] {
        assert_eq!(round_ties_even_small(v), v.round_ties_even() as i32, "{v}");
    }
    // Every rotation of the pattern a degree apart, as kornia converts it.
    for degree in 0..360 {
        let angle = (degree as f32).to_radians();
        let (sin, cos) = (angle.sin(), angle.cos());
        for p in PATTERN.iter() {
            let (x, y) = (f32::from(p[0]), f32::from(p[1]));
            let v = sin * x + cos * y;
            assert_eq!(round_ties_even_small(v), v.round_ties_even() as i32);
        }
    }
}

#[test]
fn packing_puts_the_first_flag_in_the_lowest_bit() {
    for value in 0..=255u8 {
        let bits: Vec<u8> = (0..8).map(|i| value >> i & 1).collect();
        assert_eq!(pack_bits(&bits), value);
    }
}

#[test]
fn the_centroid_of_a_bright_right_half_points_along_the_columns() {
    let w = 40;
    let right: Vec<u8> = (0..w * w)
        .map(|i| if i % w > 20 { 200 } else { 10 })
        .collect();
    assert_eq!(centroid_angle(&RowSums::new(&right, w), 20, 20), 0.0);
    let below: Vec<u8> = (0..w * w)
        .map(|i| if i / w > 20 { 200 } else { 10 })
        .collect();
    let angle = centroid_angle(&RowSums::new(&below, w), 20, 20);
    assert!((angle - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
    // A single bright pixel 3 right and 4 down of the centre: m10 = 3 * 250 + the
    // background's 0, m01 = 4 * 250, so the angle is atan2(4, 3).
    let mut dot = vec![0u8; w * w];
    dot[24 * w + 23] = 250;
    let angle = centroid_angle(&RowSums::new(&dot, w), 20, 20);
    assert_eq!(angle, 1000f32.atan2(750.0));
}

/// The same comparison on real sonar, with `SONARMATCH_WATERTANK`.
#[test]
fn watertank_windows_are_kornias_bit_for_bit() {
    let Ok(root) = std::env::var("SONARMATCH_WATERTANK") else {
        println!("SONARMATCH_WATERTANK unset: skipping the real-frame ORB comparison");
        return;
    };
    let (mut windows, mut total) = (0, 0);
    for (what, window) in watertank_windows(std::path::Path::new(&root)) {
        total += assert_as_kornia(&window, PATCH_SIZE, PATCH_SIZE, &what);
        windows += 1;
    }
    println!("{windows} windows, {total} keypoints, all identical");
    assert!(windows >= 200 && total > 5_000);
}
