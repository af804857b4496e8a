//! ORB (Rublee et al. 2011) for small patches: FAST-9 corners on an eight-level pyramid
//! (scale 1.2), spread over each level by ORB-SLAM's octree, oriented by their intensity
//! centroid and described by rotated BRIEF (256 bits).
//!
//! This is kornia-imgproc's ORB (the ORB-SLAM3 flavour its `detect_and_extract_u8` runs)
//! without its frame-sized machinery, which on a 96 x 96 patch cost more than the work
//! (issue 17): there every level is a rayon task, its orientations and descriptors
//! parallel iterators, and a Harris response is computed for every kept corner and then
//! dropped. Here the levels run in order on the calling thread. The steps kornia
//! publishes and runs serially are called as they are (FAST detection and ranking, the
//! 7 x 7 blur before BRIEF); the rest (the pyramid's bilinear reduction, the octree, the
//! orientation, the descriptor) is computed here as kornia computes it, so that
//! keypoints and descriptors are bit for bit kornia's (`tests.rs` compares them).

mod brief;
mod octree;
mod orientation;
mod pattern;
mod pyramid;
#[cfg(test)]
mod tests;

use kornia_image::{Image, ImageError, ImageSize};
use kornia_imgproc::features::{fast_detect_rows_u8_serial, suppress_direct_standalone};
use kornia_imgproc::filter::gaussian_blur_u8;

use super::matching::Descriptors;
use crate::{Error, Patch, Result, PATCH_SIZE};
use brief::brief;
use octree::Candidate;
use orientation::{centroid_angle, RowSums};

/// OpenCV's default FAST threshold (`fastThreshold = 20` grey levels).
pub const DEFAULT_FAST_THRESHOLD: f64 = 20.0;
/// Bytes in one rotated-BRIEF descriptor.
pub const ORB_DESCRIPTOR_BYTES: usize = 32;
/// kornia's FAST rounds thresholds to whole grey levels and clamps them at 1.
pub const MIN_FAST_THRESHOLD: f64 = 1.0;
/// Largest grey value; kornia's FAST takes thresholds as fractions of it.
const GREY_MAX: f64 = 255.0;

/// Pyramid levels and the scale between two of them (ORB's defaults).
const LEVELS: usize = 8;
const SCALE_FACTOR: f32 = 1.2;
/// Keypoints wanted over all levels, shared out in proportion to each level's area.
const FEATURES: usize = 500;
/// FAST-9: nine contiguous ring pixels brighter or darker than the centre.
const FAST_ARC: usize = 9;
/// Corners are searched this far from a level's border (ORB-SLAM's `EDGE_THRESHOLD`).
const EDGE: usize = 19;
/// A descriptor needs this much room: kornia keeps a keypoint `k` with
/// `DESCRIBE_BORDER - 1 < k < side - DESCRIBE_BORDER + 1` (the rotated pattern reaches 18).
const DESCRIBE_BORDER: i32 = 20;
/// The 7 x 7 Gaussian (sigma 2) that smooths a level before BRIEF compares its pixels.
const BRIEF_BLUR: ((usize, usize), (f32, f32)) = ((7, 7), (2.0, 2.0));

/// Keypoints and 256-bit descriptors of one patch, with the FAST threshold in grey levels.
pub(crate) fn describe(patch: &Patch, fast_threshold: f64) -> Result<Descriptors> {
    let fail = |e: ImageError| Error::Scorer {
        scorer: crate::method::Method::Orb.name().into(),
        message: format!("ORB failed (FAST threshold {fast_threshold}): {e}"),
    };
    let (_, descriptors) =
        detect_and_describe(patch.pixels(), PATCH_SIZE, PATCH_SIZE, fast_threshold)
            .map_err(fail)?;
    Ok(Descriptors::Binary {
        bytes: ORB_DESCRIPTOR_BYTES,
        data: descriptors.into_iter().flatten().collect(),
    })
}

/// One described keypoint, as kornia reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Keypoint {
    /// Column and row at full resolution (the level's position times its scale).
    pub xy: [f32; 2],
    /// Orientation in radians (`atan2` of the intensity centroid).
    pub angle: f32,
    /// Pyramid level, 0 at full resolution.
    pub octave: u8,
}

/// Keypoints and descriptors of a `width x height` grey image, level by level and, within
/// a level, in the octree's order (kornia's order).
pub(crate) fn detect_and_describe(
    pixels: &[u8],
    width: usize,
    height: usize,
    fast_threshold: f64,
) -> std::result::Result<(Vec<Keypoint>, Vec<[u8; 32]>), ImageError> {
    // kornia's FAST takes the threshold as a fraction of 255 (in f32) and rounds it back.
    let fraction = (fast_threshold / GREY_MAX) as f32;
    let budgets = features_per_level();
    let base = ImageSize { width, height };
    let mut keypoints = Vec::new();
    let mut descriptors = Vec::new();
    let mut level = Image::<u8, 1>::new(base, pixels.to_vec())?;
    for (octave, &budget) in budgets.iter().enumerate() {
        if octave > 0 {
            let target = level_size(base, octave);
            if target == level.size() || target.width == 0 || target.height == 0 {
                break;
            }
            // kornia's bilinear resize refuses a source one pixel wide or high.
            if level.width() < 2 || level.height() < 2 {
                return Err(ImageError::InvalidImageSize(
                    level.width(),
                    level.height(),
                    2,
                    2,
                ));
            }
            // No keypoint of a level this small could be described, so kornia reports
            // none from it or from the smaller ones after it (on a 96-pixel patch, the
            // last three of eight).
            if target.width.min(target.height) < 2 * DESCRIBE_BORDER as usize {
                break;
            }
            let pixels = pyramid::reduce(level.as_slice(), level.size(), target);
            level = Image::new(target, pixels)?;
        }
        describe_level(
            &level,
            octave,
            budget,
            fraction,
            &mut keypoints,
            &mut descriptors,
        )?;
    }
    Ok((keypoints, descriptors))
}

/// Detects, spreads, orients and describes one level's corners, appending them.
fn describe_level(
    level: &Image<u8, 1>,
    octave: usize,
    budget: usize,
    fraction: f32,
    keypoints: &mut Vec<Keypoint>,
    descriptors: &mut Vec<[u8; 32]>,
) -> std::result::Result<(), ImageError> {
    let (width, height) = (level.width(), level.height());
    // kornia retries with its lower threshold when fewer than ten corners are found; ours
    // are one threshold, so the retry finds the same corners and adds none of them.
    let corners = fast_detect_rows_u8_serial(level, fraction, FAST_ARC, EDGE, 0..height);
    if corners.is_empty() {
        return Ok(());
    }
    // Ranked by FAST score, best first, and cut to twenty times the level's budget.
    let cap = budget.saturating_mul(20).max(512);
    let ranked = suppress_direct_standalone(corners, cap, width, height, 1);
    let candidates: Vec<Candidate> = ranked
        .iter()
        .map(|&([row, col], response)| Candidate { row, col, response })
        .collect();
    // The octree's bounds: three pixels outside the band FAST searched.
    let margin = EDGE as i32 - 3;
    let kept = octree::distribute(
        &candidates,
        [margin, width as i32 - margin],
        [margin, height as i32 - margin],
        budget,
    );

    // kornia scales each position to full resolution and back to the level, rounding, and
    // describes those whose level position leaves the pattern room.
    let scale = std::hint::black_box(SCALE_FACTOR).powi(octave as i32);
    let inv_scale = 1.0 / scale;
    let inside = |k: i32, side: usize| {
        DESCRIBE_BORDER - 1 < k && (k as isize) < side as isize - DESCRIBE_BORDER as isize + 1
    };
    let described: Vec<_> = kept
        .iter()
        .filter_map(|candidate| {
            let full = (candidate.row as f32 * scale, candidate.col as f32 * scale);
            let local = (
                (full.0 * inv_scale).round() as i32,
                (full.1 * inv_scale).round() as i32,
            );
            (inside(local.0, height) && inside(local.1, width)).then_some((candidate, full, local))
        })
        .collect();
    if described.is_empty() {
        return Ok(());
    }
    let sums = RowSums::new(level.as_slice(), width);
    let mut blurred = Image::from_size_val(level.size(), 0u8)?;
    gaussian_blur_u8(level, &mut blurred, BRIEF_BLUR.0, BRIEF_BLUR.1)?;
    for (candidate, full, local) in described {
        let angle = centroid_angle(&sums, candidate.row, candidate.col);
        let centre = local.0 as isize * width as isize + local.1 as isize;
        descriptors.push(brief(blurred.as_slice(), width, centre, angle));
        keypoints.push(Keypoint {
            xy: [full.1, full.0],
            angle,
            octave: octave as u8,
        });
    }
    Ok(())
}

/// Keypoints wanted on each level: a geometric share of [`FEATURES`], the last level
/// taking what rounding left (computed in f32, as kornia and ORB-SLAM do).
fn features_per_level() -> [usize; LEVELS] {
    // black_box: the same runtime `powi` kornia calls (a constant-folded one may round
    // differently).
    let factor = 1.0f32 / std::hint::black_box(SCALE_FACTOR);
    let mut wanted = (FEATURES as f32) * (1.0 - factor)
        / (1.0 - factor.powi(std::hint::black_box(LEVELS) as i32));
    let mut budgets = [0usize; LEVELS];
    let mut sum = 0usize;
    for budget in budgets.iter_mut().take(LEVELS - 1) {
        *budget = wanted.round().max(0.0) as usize;
        sum += *budget;
        wanted *= factor;
    }
    budgets[LEVELS - 1] = FEATURES.saturating_sub(sum);
    budgets
}

/// A level's size: the base size over 1.2^octave, rounded half to even in f64 (computed
/// from the base at every level, not chained, as ORB-SLAM3 does).
fn level_size(base: ImageSize, octave: usize) -> ImageSize {
    let inv_scale = (std::hint::black_box(SCALE_FACTOR) as f64).powi(-(octave as i32));
    ImageSize {
        width: (base.width as f64 * inv_scale).round_ties_even() as usize,
        height: (base.height as f64 * inv_scale).round_ties_even() as usize,
    }
}
