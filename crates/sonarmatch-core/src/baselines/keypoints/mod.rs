//! Keypoint matchers with Lowe's ratio test: SIFT, SURF, ORB and AKAZE (PROTOCOL.md,
//! "Keypoint matchers").
//!
//! Each matcher detects and describes keypoints in both patches, matches every
//! descriptor of the first patch to its two nearest neighbours in the second, and keeps
//! those that pass the ratio test. The score of a pair is the number of good matches;
//! the decision is "at least one" (threshold 0.5).
//!
//! - [`sift`] is OpenCV's SIFT, written here for small patches (bit for bit the keypoints
//!   and descriptors of `kornia-imgproc`'s OpenCV-faithful SIFT, in 0.3-0.45 of its time on x86).
//! - [`orb`] is kornia-imgproc's ORB (ORB-SLAM3's flavour: octree spreading, a 19-pixel
//!   border) written here for small patches, bit for bit its keypoints and descriptors;
//!   kornia's FAST detector, ranking and blur are called as they are.
//! - AKAZE comes from the `akaze` crate (rust-cv).
//! - SURF has no maintained crate and no Debian OpenCV build (it lives in
//!   xfeatures2d), so [`surf`] implements Bay et al. 2006 here.
//! - With the cargo feature `opencv`, [`KeypointBackend::OpenCv`] runs OpenCV's own SIFT,
//!   ORB and AKAZE behind the same interface (scorer names `opencv-sift` and so on).
//!
//! Default detector thresholds are made for photographs; on 96x96 speckled sonar patches
//! they find almost nothing, so [`tune`] picks thresholds on validation patches.

pub mod akaze;
pub mod fit;
#[cfg(test)]
mod fixtures;
pub mod matching;
#[cfg(feature = "opencv")]
pub mod opencv;
pub mod orb;
mod params;
pub mod sift;
pub mod surf;
pub mod tune;

use std::collections::HashMap;

use rayon::prelude::*;

pub use matching::{count_good_matches, Descriptors};
pub use params::{KeypointBackend, KeypointMethod, KeypointParams, DEFAULT_RATIO};
pub use tune::{
    roc_auc, tune_threshold, tune_threshold_by_auc, TuningPoint, DEFAULT_TARGET_KEYPOINTS,
};

use crate::pairs::PairSet;
use crate::{Patch, Result, Scorer};

/// A keypoint matcher: one method with validated parameters. Implements [`Scorer`].
#[derive(Debug, Clone, PartialEq)]
pub struct KeypointMatcher {
    method: KeypointMethod,
    params: KeypointParams,
    backend: KeypointBackend,
}

impl KeypointMatcher {
    /// A matcher for `method` with `params`, run by this crate's own implementation.
    ///
    /// # Errors
    /// [`crate::Error::Config`] when a parameter is out of range for the method.
    pub fn new(method: KeypointMethod, params: KeypointParams) -> Result<Self> {
        Self::with_backend(method, params, KeypointBackend::Native)
    }

    /// A matcher for `method` with `params`, detected and described by `backend`.
    ///
    /// # Errors
    /// [`crate::Error::Config`] when a parameter is out of range for the method, when
    /// OpenCV is asked for but this build lacks the `opencv` feature, or for OpenCV's
    /// SURF (non-free xfeatures2d, absent from Debian's OpenCV).
    pub fn with_backend(
        method: KeypointMethod,
        params: KeypointParams,
        backend: KeypointBackend,
    ) -> Result<Self> {
        params.validate(method)?;
        backend.check(method)?;
        Ok(KeypointMatcher {
            method,
            params,
            backend,
        })
    }

    /// Who detects and describes the keypoints.
    pub fn backend(&self) -> KeypointBackend {
        self.backend
    }

    /// The method this matcher runs.
    pub fn method(&self) -> KeypointMethod {
        self.method
    }

    /// Its parameters.
    pub fn params(&self) -> &KeypointParams {
        &self.params
    }

    /// The descriptors of one patch, one per keypoint.
    pub fn describe(&self, patch: &Patch) -> Result<Descriptors> {
        let threshold = self.params.detector_threshold;
        if self.backend == KeypointBackend::OpenCv {
            return self.describe_opencv(patch, threshold);
        }
        match self.method {
            KeypointMethod::Sift => sift::describe(patch, threshold),
            KeypointMethod::Surf => surf::describe(patch, threshold),
            KeypointMethod::Orb => orb::describe(patch, threshold),
            KeypointMethod::Akaze => akaze::describe(patch, threshold),
        }
    }

    #[cfg(feature = "opencv")]
    fn describe_opencv(&self, patch: &Patch, threshold: f64) -> Result<Descriptors> {
        opencv::describe(self.method, patch, threshold)
    }

    #[cfg(not(feature = "opencv"))]
    fn describe_opencv(&self, _patch: &Patch, _threshold: f64) -> Result<Descriptors> {
        // `with_backend` refuses OpenCv in such a build, so no matcher gets here.
        Err(params::opencv_not_built_in(self.method))
    }

    /// Number of keypoints described in one patch.
    pub fn keypoint_count(&self, patch: &Patch) -> Result<usize> {
        Ok(self.describe(patch)?.len())
    }

    fn good_matches(&self, a: &Descriptors, b: &Descriptors) -> Result<f32> {
        Ok(count_good_matches(a, b, self.params.ratio)? as f32)
    }
}

impl Scorer for KeypointMatcher {
    fn name(&self) -> String {
        self.backend.scorer_name(self.method)
    }

    fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
        self.good_matches(&self.describe(a)?, &self.describe(b)?)
    }

    /// Describes every distinct patch once (pair sets reuse patches across many pairs),
    /// then matches the pairs; both steps run in parallel and give the same result as
    /// scoring the pairs one by one.
    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        // Each distinct patch (by address) once, remembered by where it first occurs:
        // (pair index, second member?).
        let mut index: HashMap<*const Patch, usize> = HashMap::new();
        let mut first_seen: Vec<(usize, bool)> = Vec::new();
        let mut slots = Vec::with_capacity(pairs.len());
        for (i, &(a, b)) in pairs.iter().enumerate() {
            let mut slot_of = |p: &Patch, second: bool| -> usize {
                *index.entry(p as *const Patch).or_insert_with(|| {
                    first_seen.push((i, second));
                    first_seen.len() - 1
                })
            };
            let ia = slot_of(a, false);
            let ib = slot_of(b, true);
            slots.push((ia, ib));
        }
        let described: Vec<Descriptors> = first_seen
            .par_iter()
            .map(|&(i, second)| self.describe(if second { pairs[i].1 } else { pairs[i].0 }))
            .collect::<Result<_>>()?;
        slots
            .par_iter()
            .map(|&(ia, ib)| self.good_matches(&described[ia], &described[ib]))
            .collect()
    }
}

/// Mean number of keypoints per patch, for reporting next to a matcher's results.
/// An empty slice gives 0.
///
/// # Errors
/// The first extraction error, if any.
pub fn keypoints_per_patch(matcher: &KeypointMatcher, patches: &[&Patch]) -> Result<f64> {
    if patches.is_empty() {
        return Ok(0.0);
    }
    let counts: Vec<usize> = patches
        .par_iter()
        .map(|p| matcher.keypoint_count(p))
        .collect::<Result<_>>()?;
    Ok(counts.iter().sum::<usize>() as f64 / patches.len() as f64)
}

/// The scores of every pair of a pair set, and the mean keypoints per patch of the set.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSetScores {
    /// One score per pair, in the set's order.
    pub scores: Vec<f32>,
    /// Mean keypoints over all patches of the set.
    pub keypoints_per_patch: f64,
}

/// Scores every pair of `set`, describing each of its patches once (in parallel).
/// Gives the same scores as [`Scorer::score_batch`] on the set's pairs.
///
/// # Errors
/// Extraction errors, and [`crate::Error::Format`] for a pair naming a patch the set
/// lacks.
pub fn score_pair_set(matcher: &KeypointMatcher, set: &PairSet) -> Result<PairSetScores> {
    let described: Vec<Descriptors> = set
        .patches
        .par_iter()
        .map(|p| matcher.describe(p))
        .collect::<Result<_>>()?;
    let scores = set
        .pairs
        .par_iter()
        .enumerate()
        .map(|(i, pair)| {
            let (a, b) = (pair.a as usize, pair.b as usize);
            match (described.get(a), described.get(b)) {
                (Some(da), Some(db)) => matcher.good_matches(da, db),
                _ => Err(crate::Error::format(
                    "pair set",
                    format!(
                        "pair {i} names patches {a} and {b}, but the set has {}",
                        set.patches.len()
                    ),
                )),
            }
        })
        .collect::<Result<_>>()?;
    let total: usize = described.iter().map(Descriptors::len).sum();
    let keypoints_per_patch = if described.is_empty() {
        0.0
    } else {
        total as f64 / described.len() as f64
    };
    Ok(PairSetScores {
        scores,
        keypoints_per_patch,
    })
}

#[cfg(test)]
mod tests;

/// A keypoint method as a patch descriptor (the retrieval baseline): the mean of a patch's
/// keypoint descriptors (binary ones as 0/1 bits), L2-normalised; a patch without
/// keypoints gets the zero vector, equally far from every unit descriptor.
#[derive(Debug, Clone, PartialEq)]
pub struct MeanDescriptor {
    matcher: KeypointMatcher,
    dim: usize,
}

impl MeanDescriptor {
    /// The suffix of its name: `sift-mean`.
    pub const SUFFIX: &'static str = "-mean";

    /// The mean descriptor of `matcher`'s method.
    ///
    /// # Errors
    /// When the matcher cannot describe a blank patch (which gives its width).
    pub fn new(matcher: KeypointMatcher) -> Result<MeanDescriptor> {
        // Width of the mean descriptor: the float width, or eight a byte.
        let dim = match matcher.describe(&Patch::zeros())? {
            Descriptors::Float { dim, .. } => dim,
            Descriptors::Binary { bytes, .. } => bytes * 8,
        };
        Ok(MeanDescriptor { matcher, dim })
    }

    fn mean(&self, patch: &Patch, dim: usize) -> Result<Vec<f32>> {
        let mut sum = vec![0.0f32; dim];
        let d = self.matcher.describe(patch)?;
        let n = d.len();
        match &d {
            Descriptors::Float { data, .. } => {
                for row in data.chunks_exact(dim.max(1)) {
                    sum.iter_mut().zip(row).for_each(|(s, v)| *s += v);
                }
            }
            Descriptors::Binary { bytes, data } => {
                for row in data.chunks_exact((*bytes).max(1)) {
                    for (i, s) in sum.iter_mut().enumerate() {
                        *s += f32::from((row[i / 8] >> (i % 8)) & 1);
                    }
                }
            }
        }
        if n > 0 {
            sum.iter_mut().for_each(|s| *s /= n as f32);
        }
        crate::descriptors::normalise(&mut sum);
        Ok(sum)
    }
}

impl crate::descriptors::Describer for MeanDescriptor {
    fn model(&self) -> crate::descriptors::DescriptorModel {
        let name = format!(
            "{}{}",
            self.matcher.backend().scorer_name(self.matcher.method()),
            Self::SUFFIX
        );
        let p = self.matcher.params();
        // Every parameter, exactly (the floats' bit patterns): another threshold or ratio
        // is another model.
        let key = format!(
            "{name}:{:016x}:{:08x}",
            p.detector_threshold.to_bits(),
            p.ratio.to_bits()
        );
        crate::descriptors::DescriptorModel {
            id: crate::descriptors::DescriptorModel::id_of(key.as_bytes()),
            name,
            dim: self.dim,
        }
    }

    fn describe(&self, patches: &[&Patch]) -> Result<Vec<f32>> {
        let dim = self.dim;
        let rows: Vec<Vec<f32>> = patches
            .par_iter()
            .map(|p| self.mean(p, dim))
            .collect::<Result<_>>()?;
        Ok(rows.concat())
    }
}
