//! AKAZE (Alcantarilla et al. 2013) through the `akaze` crate (rust-cv): nonlinear
//! scale space by fast explicit diffusion, Hessian detector, 486-bit M-LDB descriptor.

use image023::{DynamicImage, GrayImage};

use super::matching::Descriptors;
use crate::{Error, Patch, Result, PATCH_SIZE};

/// The `akaze` crate's and OpenCV's default detector threshold.
pub const DEFAULT_DETECTOR_THRESHOLD: f64 = 0.001;
/// Bytes in one M-LDB descriptor as the crate stores it (486 bits padded to 64 bytes).
pub const AKAZE_DESCRIPTOR_BYTES: usize = 64;

/// Keypoints and descriptors of one patch, with the given detector threshold.
pub(crate) fn describe(patch: &Patch, detector_threshold: f64) -> Result<Descriptors> {
    // A constant patch has zero derivatives everywhere, so no detector response can pass
    // any positive threshold; the crate's contrast factor (a percentile of gradient
    // magnitudes) is 0 there and would divide by it.
    if is_constant(patch) {
        return Ok(Descriptors::empty_binary(AKAZE_DESCRIPTOR_BYTES));
    }
    let grey = GrayImage::from_raw(
        PATCH_SIZE as u32,
        PATCH_SIZE as u32,
        patch.pixels().to_vec(),
    )
    .ok_or_else(|| Error::Scorer {
        scorer: crate::method::Method::Akaze.name().into(),
        message: format!("cannot view a patch as a {PATCH_SIZE}x{PATCH_SIZE} image"),
    })?;
    let extractor = akaze::Akaze::new(detector_threshold);
    let (_keypoints, descriptors) = extractor.extract(&DynamicImage::ImageLuma8(grey));
    let mut data = Vec::with_capacity(descriptors.len() * AKAZE_DESCRIPTOR_BYTES);
    for d in &descriptors {
        data.extend_from_slice(d.bytes());
    }
    Ok(Descriptors::Binary {
        bytes: AKAZE_DESCRIPTOR_BYTES,
        data,
    })
}

fn is_constant(patch: &Patch) -> bool {
    let first = patch.pixels()[0];
    patch.pixels().iter().all(|&p| p == first)
}
