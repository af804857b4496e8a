//! OpenCV's own SIFT, ORB and AKAZE (cargo feature `opencv`), for cross-checking the
//! pure-Rust matchers and as the reference users would otherwise pick.
//!
//! Only detection and description come from OpenCV; matching is this crate's ratio test
//! ([`super::count_good_matches`]), which does what OpenCV's brute-force `knnMatch(k = 2)`
//! does, so a difference in scores is a difference in keypoints or descriptors.
//! Thresholds mean the same as for the native matchers (OpenCV's own parameters:
//! `contrastThreshold`, `fastThreshold`, AKAZE's `threshold`). SURF lives in OpenCV's
//! non-free xfeatures2d, which Debian's OpenCV lacks, so it has no counterpart here.

use opencv::core::{Mat, Vector, CV_32F, CV_8U};
use opencv::features2d::{Feature2DTrait, AKAZE, ORB, SIFT};
use opencv::prelude::*;

use super::matching::Descriptors;
use super::KeypointMethod;
use crate::{Error, Patch, Result, PATCH_SIZE};

/// OpenCV's SIFT defaults besides the contrast threshold: all features, 3 layers an
/// octave, edge threshold 10, initial blur 1.6.
const SIFT_MAX_FEATURES: i32 = 0;
const SIFT_OCTAVE_LAYERS: i32 = 3;
const SIFT_EDGE_THRESHOLD: f64 = 10.0;
const SIFT_SIGMA: f64 = 1.6;

/// Bytes of an AKAZE M-LDB descriptor at OpenCV's defaults (486 bits; the `akaze` crate's
/// native descriptor is wider, [`super::akaze::AKAZE_DESCRIPTOR_BYTES`]).
const OPENCV_AKAZE_DESCRIPTOR_BYTES: usize = 61;

fn fail(method: KeypointMethod, e: opencv::Error) -> Error {
    Error::Scorer {
        scorer: format!("opencv-{method}"),
        message: format!("OpenCV failed: {e}"),
    }
}

/// Sets the number of threads OpenCV's own parallel loops use (0 = its default).
/// The benchmark sets 1, as the native side runs one rayon thread there.
///
/// # Errors
/// [`Error::Scorer`] when OpenCV refuses.
pub fn set_threads(threads: usize) -> Result<()> {
    let n = i32::try_from(threads).unwrap_or(i32::MAX);
    opencv::core::set_num_threads(n).map_err(|e| fail(KeypointMethod::Sift, e))
}

/// The OpenCV version linked in, e.g. `4.6.0`.
pub fn version() -> String {
    format!(
        "{}.{}.{}",
        opencv::core::CV_VERSION_MAJOR,
        opencv::core::CV_VERSION_MINOR,
        opencv::core::CV_VERSION_REVISION
    )
}

/// Keypoints and descriptors of one patch by OpenCV's `method`.
pub(crate) fn describe(
    method: KeypointMethod,
    patch: &Patch,
    threshold: f64,
) -> Result<Descriptors> {
    let e = |err| fail(method, err);
    let side = PATCH_SIZE as i32;
    let image = Mat::new_rows_cols_with_data(side, side, patch.pixels()).map_err(e)?;
    let mut keypoints = Vector::new();
    let mut descriptors = Mat::default();
    let mask = Mat::default();
    match method {
        KeypointMethod::Sift => SIFT::create(
            SIFT_MAX_FEATURES,
            SIFT_OCTAVE_LAYERS,
            threshold,
            SIFT_EDGE_THRESHOLD,
            SIFT_SIGMA,
        )
        .map_err(e)?
        .detect_and_compute(&image, &mask, &mut keypoints, &mut descriptors, false),
        KeypointMethod::Orb => {
            let mut orb = ORB::create_def().map_err(e)?;
            // OpenCV's FAST threshold is a whole number of grey levels.
            orb.set_fast_threshold(threshold.round() as i32)
                .map_err(e)?;
            orb.detect_and_compute(&image, &mask, &mut keypoints, &mut descriptors, false)
        }
        KeypointMethod::Akaze => {
            let mut akaze = AKAZE::create_def().map_err(e)?;
            akaze.set_threshold(threshold).map_err(e)?;
            akaze.detect_and_compute(&image, &mask, &mut keypoints, &mut descriptors, false)
        }
        KeypointMethod::Surf => return Err(super::params::no_opencv_surf()),
    }
    .map_err(e)?;
    to_descriptors(method, &descriptors)
}

/// OpenCV's descriptor matrix (one row a keypoint) as [`Descriptors`].
fn to_descriptors(method: KeypointMethod, m: &Mat) -> Result<Descriptors> {
    let binary = method != KeypointMethod::Sift;
    let (width, depth) = match method {
        // SIFT and ORB descriptors are the same size in OpenCV as here.
        KeypointMethod::Sift => (super::sift::DESCRIPTOR_LEN, CV_32F),
        KeypointMethod::Orb => (super::orb::ORB_DESCRIPTOR_BYTES, CV_8U),
        _ => (OPENCV_AKAZE_DESCRIPTOR_BYTES, CV_8U),
    };
    if m.rows() == 0 {
        return Ok(if binary {
            Descriptors::empty_binary(width)
        } else {
            Descriptors::empty_float(width)
        });
    }
    if m.cols() as usize != width || m.depth() != depth || !m.is_continuous() {
        return Err(Error::Scorer {
            scorer: format!("opencv-{method}"),
            message: format!(
                "unexpected descriptor matrix: {} x {} of depth {} (expected {width} columns \
                 of depth {depth}, continuous)",
                m.rows(),
                m.cols(),
                m.depth()
            ),
        });
    }
    let e = |err| fail(method, err);
    Ok(if binary {
        Descriptors::Binary {
            bytes: width,
            data: m.data_typed::<u8>().map_err(e)?.to_vec(),
        }
    } else {
        Descriptors::Float {
            dim: width,
            data: m.data_typed::<f32>().map_err(e)?.to_vec(),
        }
    })
}
