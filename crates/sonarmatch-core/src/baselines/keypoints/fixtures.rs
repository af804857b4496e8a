//! Test images shared by the keypoint matchers' comparisons with kornia-imgproc.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::PATCH_SIZE;

/// A sonar-like patch: dark background with multiplicative speckle, a few bright
/// elongated echoes with shadows beside them, and a gain falling with range (rows).
pub(crate) fn sonar_patch(seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = PATCH_SIZE;
    let mut v = vec![18.0f32; n * n];
    for _ in 0..rng.random_range(1..5) {
        let (cx, cy) = (
            rng.random_range(10.0..86.0f32),
            rng.random_range(10.0..86.0f32),
        );
        let (sx, sy) = (
            rng.random_range(2.0..14.0f32),
            rng.random_range(1.5..6.0f32),
        );
        let amplitude = rng.random_range(60.0..200.0f32);
        for (i, p) in v.iter_mut().enumerate() {
            let (x, y) = ((i % n) as f32 - cx, (i / n) as f32 - cy);
            *p += amplitude * (-(x * x) / (2.0 * sx * sx) - (y * y) / (2.0 * sy * sy)).exp();
            // The acoustic shadow behind the echo, further in range.
            if y > sy && x.abs() < sx {
                *p *= 0.6;
            }
        }
    }
    v.iter()
        .enumerate()
        .map(|(i, p)| {
            let speckle = -rng.random_range(1e-3..1.0f32).ln();
            let gain = 1.0 - 0.3 * (i / n) as f32 / n as f32;
            (p * speckle * gain).clamp(0.0, 255.0).round()
        })
        .collect()
}

/// 96 x 96 windows on a grid over 10 water-tank frames under `root` (fan edges, objects,
/// background and the black outside of the fan), each named by frame and corner.
pub(crate) fn watertank_windows(root: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let dir = root.join("Images");
    let mut frames: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    frames.sort();
    let mut windows = Vec::new();
    for path in frames.iter().step_by((frames.len() / 10).max(1)).take(10) {
        let frame = image::open(path).unwrap().to_luma8();
        let (fw, fh) = (frame.width() as usize, frame.height() as usize);
        for y0 in (0..fh - PATCH_SIZE).step_by(70) {
            for x0 in (0..fw - PATCH_SIZE).step_by(70) {
                let pixels = (0..PATCH_SIZE * PATCH_SIZE)
                    .map(|i| {
                        let (x, y) = (x0 + i % PATCH_SIZE, y0 + i / PATCH_SIZE);
                        frame.get_pixel(x as u32, y as u32)[0]
                    })
                    .collect();
                windows.push((format!("{} at ({x0}, {y0})", path.display()), pixels));
            }
        }
    }
    windows
}
