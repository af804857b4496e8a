//! ORB (Rublee et al. 2011) through kornia-imgproc: multi-scale FAST with Harris
//! ranking, intensity-centroid orientation and rotated BRIEF (256 bits).

use kornia_image::{Image, ImageSize};
use kornia_imgproc::features::OrbDetector;

use super::matching::Descriptors;
use crate::{Error, Patch, Result, PATCH_SIZE};

/// OpenCV's default FAST threshold (`fastThreshold = 20` grey levels).
pub const DEFAULT_FAST_THRESHOLD: f64 = 20.0;
/// Bytes in one rotated-BRIEF descriptor.
pub const ORB_DESCRIPTOR_BYTES: usize = 32;
/// kornia rounds FAST thresholds to whole grey levels and clamps them at 1.
pub const MIN_FAST_THRESHOLD: f64 = 1.0;
/// Largest grey value; kornia takes FAST thresholds as fractions of it.
const GREY_MAX: f64 = 255.0;

/// Keypoints and 256-bit descriptors of one patch, with the FAST threshold in grey levels.
pub(crate) fn describe(patch: &Patch, fast_threshold: f64) -> Result<Descriptors> {
    let fraction = (fast_threshold / GREY_MAX) as f32;
    // One threshold for both of kornia's tiers (ORB-SLAM's retry with a lower
    // threshold in empty cells): a single FAST threshold is what OpenCV's ORB has,
    // and it keeps the tuned parameter one number.
    let detector = OrbDetector {
        ini_fast_threshold: fraction,
        min_fast_threshold: fraction,
        ..OrbDetector::default()
    };
    let fail = |e: kornia_image::ImageError| Error::Scorer {
        scorer: crate::method::Method::Orb.name().into(),
        message: format!("kornia ORB failed (FAST threshold {fast_threshold}): {e}"),
    };
    let size = ImageSize {
        width: PATCH_SIZE,
        height: PATCH_SIZE,
    };
    let image = Image::<u8, 1>::new(size, patch.pixels().to_vec()).map_err(fail)?;
    let features = detector.detect_and_extract_u8(&image).map_err(fail)?;
    Ok(Descriptors::Binary {
        bytes: ORB_DESCRIPTOR_BYTES,
        data: features.descriptors.into_iter().flatten().collect(),
    })
}
