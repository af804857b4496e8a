//! SIFT (Lowe 2004) through kornia-imgproc, whose pipeline follows OpenCV's `cv::SIFT`
//! step by step (same defaults, same 2x upsampled first octave).

use kornia_imgproc::features::{
    sift_detect_and_compute, FirstOctave, SiftConfig, SiftWorkspace, DESCR_LEN,
};

use super::matching::Descriptors;
use crate::{Error, Patch, Result, PATCH_SIZE};

/// OpenCV's default contrast threshold (`contrastThreshold = 0.04`).
pub const DEFAULT_CONTRAST_THRESHOLD: f64 = 0.04;

/// Keypoints and 128-d descriptors of one patch, with the given contrast threshold.
pub(crate) fn describe(patch: &Patch, contrast_threshold: f64) -> Result<Descriptors> {
    let config = SiftConfig {
        contrast_threshold,
        ..SiftConfig::default()
    };
    // kornia, like OpenCV, works on grey values in 0..255, not 0..1.
    let pixels: Vec<f32> = patch.pixels().iter().map(|&p| f32::from(p)).collect();
    let mut workspace = SiftWorkspace::new();
    let features = sift_detect_and_compute(
        &mut workspace,
        &pixels,
        PATCH_SIZE,
        PATCH_SIZE,
        &config,
        FirstOctave::Double,
        usize::MAX,
        false,
    )
    .map_err(|e| Error::Scorer {
        scorer: crate::method::Method::Sift.name().into(),
        message: format!("kornia SIFT failed (contrast threshold {contrast_threshold}): {e}"),
    })?;
    Ok(Descriptors::Float {
        dim: DESCR_LEN,
        data: features.descriptors,
    })
}
