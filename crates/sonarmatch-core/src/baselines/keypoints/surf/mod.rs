//! SURF (Bay, Tuytelaars and Van Gool 2006), written here: no maintained Rust crate has
//! it, and Debian's OpenCV lacks xfeatures2d where OpenCV keeps it.
//!
//! [`integral`] makes box sums constant-time, [`hessian`] is the Fast-Hessian detector
//! over octaves of box filters, [`descriptor`] the Haar-wavelet orientation and 64-d
//! descriptor. Choices follow OpenCV where the paper leaves them open (4 octaves, 2
//! search layers per octave, lobe-area normalisation, so `hessianThreshold` means the
//! same), except the filter sizes, which are Bay's (9, 15, 21, 27; 15, 27, 39, 51; ...)
//! so that every lobe has an odd side and a centre pixel.

pub mod descriptor;
pub mod hessian;
pub mod integral;

use super::matching::Descriptors;
use crate::{Patch, Result, PATCH_SIZE};

pub use descriptor::SURF_DESCRIPTOR_LEN;

/// OpenCV's default `hessianThreshold` (100, on 0..255 grey values).
pub const DEFAULT_HESSIAN_THRESHOLD: f64 = 100.0;

/// Interest points and 64-d descriptors of one patch.
pub(crate) fn describe(patch: &Patch, hessian_threshold: f64) -> Result<Descriptors> {
    let ii = integral::IntegralImage::new(patch.pixels(), PATCH_SIZE, PATCH_SIZE);
    let points = hessian::detect(&ii, hessian_threshold as f32);
    let mut data = Vec::with_capacity(points.len() * SURF_DESCRIPTOR_LEN);
    for p in &points {
        let angle = descriptor::orientation(&ii, p);
        data.extend_from_slice(&descriptor::descriptor(&ii, p, angle));
    }
    Ok(Descriptors::Float {
        dim: SURF_DESCRIPTOR_LEN,
        data,
    })
}
