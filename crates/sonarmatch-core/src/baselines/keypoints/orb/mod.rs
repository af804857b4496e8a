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

mod octree;
mod pattern;
mod pyramid;
#[cfg(test)]
mod tests;

use kornia_image::{Image, ImageError, ImageSize};
use kornia_imgproc::features::{fast_detect_rows_u8_serial, suppress_direct_standalone};
use kornia_imgproc::filter::gaussian_blur_u8;

use super::matching::Descriptors;
use crate::{Error, Patch, Result, PATCH_SIZE};
use octree::Candidate;
use pattern::PATTERN;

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
/// The intensity centroid is taken over a disk of this radius.
const CENTROID_RADIUS: i32 = 15;
/// The disk's half-width at each row offset 0..=15 (ORB's `umax`, made symmetric about
/// the diagonals).
const DISK_HALF_WIDTH: [i32; 16] = [15, 15, 15, 15, 14, 14, 14, 13, 13, 12, 11, 10, 9, 8, 6, 3];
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

    // kornia scales each position to full resolution and back to the level, rounding.
    let scale = std::hint::black_box(SCALE_FACTOR).powi(octave as i32);
    let inv_scale = 1.0 / scale;
    // Made for the first keypoint of the level that is described, if one is.
    let mut blurred: Option<Image<u8, 1>> = None;
    let mut sums: Option<RowSums> = None;
    for candidate in &kept {
        let full = (candidate.row as f32 * scale, candidate.col as f32 * scale);
        let local = (
            (full.0 * inv_scale).round() as i32,
            (full.1 * inv_scale).round() as i32,
        );
        let inside = |k: i32, side: usize| {
            DESCRIBE_BORDER - 1 < k && (k as isize) < side as isize - DESCRIBE_BORDER as isize + 1
        };
        if !(inside(local.0, height) && inside(local.1, width)) {
            continue;
        }
        let sums = sums.get_or_insert_with(|| RowSums::new(level.as_slice(), width));
        let angle = centroid_angle(sums, candidate.row, candidate.col);
        let blurred = match &mut blurred {
            Some(image) => &*image,
            None => {
                let mut image = Image::from_size_val(level.size(), 0u8)?;
                gaussian_blur_u8(level, &mut image, BRIEF_BLUR.0, BRIEF_BLUR.1)?;
                &*blurred.insert(image)
            }
        };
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

/// Each row's running sums of `I` and of `x * I` (integer, exact), from which any run of
/// a row gives its sum and its first moment in two subtractions: the intensity centroid
/// then costs 31 rows, not 700 pixels.
struct RowSums {
    width: usize,
    /// `(width + 1)` entries a row: the sums over the row's first `x` pixels.
    sums: Vec<i32>,
    moments: Vec<i32>,
}

impl RowSums {
    fn new(pixels: &[u8], width: usize) -> RowSums {
        let rows = pixels.len() / width;
        let mut sums = vec![0i32; rows * (width + 1)];
        let mut moments = vec![0i32; rows * (width + 1)];
        let runs = sums
            .chunks_exact_mut(width + 1)
            .zip(moments.chunks_exact_mut(width + 1));
        for (row, (sums, moments)) in pixels.chunks_exact(width).zip(runs) {
            let (mut sum, mut moment) = (0i32, 0i32);
            let outputs = sums[1..].iter_mut().zip(&mut moments[1..]);
            for (x, (&p, (s, m))) in row.iter().zip(outputs).enumerate() {
                sum += i32::from(p);
                moment += x as i32 * i32::from(p);
                *s = sum;
                *m = moment;
            }
        }
        RowSums {
            width,
            sums,
            moments,
        }
    }

    /// `(sum I, sum (x - col) I)` over columns `col - half ..= col + half` of `row`.
    fn span(&self, row: usize, col: usize, half: usize) -> (i32, i32) {
        let base = row * (self.width + 1);
        let (from, to) = (base + col - half, base + col + half + 1);
        let sum = self.sums[to] - self.sums[from];
        let moment = self.moments[to] - self.moments[from];
        (sum, moment - col as i32 * sum)
    }
}

/// The angle of the intensity centroid of the disk around `(row, col)`: `atan2(m01,
/// m10)` with `m10 = sum u * I` and `m01 = sum v * I` over the disk, `u` along the row
/// and `v` down the columns (integer moments, so the order of the sums cannot change
/// them). The caller keeps the disk inside the image.
fn centroid_angle(sums: &RowSums, row: usize, col: usize) -> f32 {
    let (_, mut m10) = sums.span(row, col, CENTROID_RADIUS as usize);
    let mut m01 = 0i32;
    for (v, &half) in DISK_HALF_WIDTH.iter().enumerate().skip(1) {
        let half = half as usize;
        let (below, below_moment) = sums.span(row + v, col, half);
        let (above, above_moment) = sums.span(row - v, col, half);
        m10 += below_moment + above_moment;
        m01 += v as i32 * (below - above);
    }
    (m01 as f32).atan2(m10 as f32)
}

/// The pattern's coordinates apart (x0, y0, x1, y1 of every pair), as f32 for
/// [`offsets`]'s vectorised loop.
struct Columns {
    x0: [f32; 256],
    y0: [f32; 256],
    x1: [f32; 256],
    y1: [f32; 256],
}

const COLUMNS: Columns = {
    let mut c = Columns {
        x0: [0.0; 256],
        y0: [0.0; 256],
        x1: [0.0; 256],
        y1: [0.0; 256],
    };
    let mut j = 0;
    while j < 256 {
        c.x0[j] = PATTERN[j][0] as f32;
        c.y0[j] = PATTERN[j][1] as f32;
        c.x1[j] = PATTERN[j][2] as f32;
        c.y1[j] = PATTERN[j][3] as f32;
        j += 1;
    }
    c
};

/// The pattern rotated by `angle`, as offsets in a row-major image `width` wide: each
/// point `(x, y)` becomes the row offset `round(sin x + cos y)` and the column offset
/// `round(cos x - sin y)`, rounded half to even, with kornia's f32 operations in kornia's
/// order. The rotated points stay within 19 pixels, so the conversions are exact.
fn offsets(angle: f32, width: usize) -> ([i32; 256], [i32; 256]) {
    let (sin, cos) = (angle.sin(), angle.cos());
    let width = width as i32;
    let mut first = [0i32; 256];
    let mut second = [0i32; 256];
    let rotate = |x: &[f32; 256], y: &[f32; 256], out: &mut [i32; 256]| {
        for ((o, &x), &y) in out.iter_mut().zip(x).zip(y) {
            let row = round_ties_even_small(sin * x + cos * y);
            let col = round_ties_even_small(cos * x - sin * y);
            *o = row * width + col;
        }
    };
    rotate(&COLUMNS.x0, &COLUMNS.y0, &mut first);
    rotate(&COLUMNS.x1, &COLUMNS.y1, &mut second);
    (first, second)
}

/// `v.round_ties_even() as i32` for `|v| < 2^22`, in a form that vectorises (LLVM leaves
/// the saturating float-to-int conversion scalar): adding 1.5 * 2^23 puts `v` where the
/// spacing of f32 is 1, so the addition itself rounds it half to even, and the integer
/// sits in the low bits of the sum.
#[inline(always)]
fn round_ties_even_small(v: f32) -> i32 {
    const SHIFT: f32 = 12_582_912.0;
    (v + SHIFT).to_bits() as i32 - SHIFT.to_bits() as i32
}

/// Rotated BRIEF at the pixel `centre` of a blurred level: bit `i` of byte `k` is set when
/// the first point of pair `8k + i` is darker than its second.
fn brief(blurred: &[u8], width: usize, centre: isize, angle: f32) -> [u8; 32] {
    let (first, second) = offsets(angle, width);
    let at = |offset: i32| blurred[(centre + offset as isize) as usize];
    // Gathered first, then compared and packed in loops that vectorise.
    let (a, b) = (first.map(at), second.map(at));
    let mut darker = [0u8; 256];
    for ((d, &a), &b) in darker.iter_mut().zip(&a).zip(&b) {
        *d = u8::from(a < b);
    }
    let mut descriptor = [0u8; 32];
    for (byte, bits) in descriptor.iter_mut().zip(darker.chunks_exact(8)) {
        *byte = pack_bits(bits);
    }
    descriptor
}

/// Eight 0/1 bytes as the bits of one byte, the first the lowest: each byte's bit moves
/// to bit 56 + i of the product, no two of them overlapping or carrying into another.
#[inline(always)]
fn pack_bits(bits: &[u8]) -> u8 {
    let mut word = [0u8; 8];
    word.copy_from_slice(bits);
    (u64::from_le_bytes(word).wrapping_mul(0x0102_0408_1020_4080) >> 56) as u8
}
