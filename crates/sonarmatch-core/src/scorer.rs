//! The one trait every matcher implements, so that evaluation never knows which it holds.

use crate::{Patch, Result};

/// Scores how likely two patches show the same kind of object. Higher means more likely.
///
/// Implemented by the CNNs (match probability), keypoint matchers (number of good matches),
/// forests and SVMs (probability or regressed score).
pub trait Scorer: Send + Sync {
    /// Name used in reports and tables, e.g. `two-chan-class` or `sift`.
    fn name(&self) -> String;

    /// The score of one pair.
    fn score(&self, a: &Patch, b: &Patch) -> Result<f32>;

    /// Scores of many pairs. Implementations that batch (networks) override this.
    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        pairs.iter().map(|(a, b)| self.score(a, b)).collect()
    }

    /// A pair is called a match when its score is strictly above this threshold:
    /// 0.5 for probabilities, 0.5 for keypoint counts ("at least one good match").
    fn threshold(&self) -> f32 {
        0.5
    }
}

impl<S: Scorer + ?Sized> Scorer for Box<S> {
    fn name(&self) -> String {
        (**self).name()
    }
    fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
        (**self).score(a, b)
    }
    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        (**self).score_batch(pairs)
    }
    fn threshold(&self) -> f32 {
        (**self).threshold()
    }
}
