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

    /// True when the score is on the 0-1 scale of a match probability with the decision at
    /// 0.5 (networks, forests, the SVMs' Platt probability and regressed 0/1 label), so that
    /// the scores of several such scorers can be averaged ([`Ensemble`]). Keypoint
    /// matchers count good matches, another scale.
    fn unit_scale(&self) -> bool {
        false
    }
}

/// Several scorers on the 0-1 scale as one: the mean of their scores, a match above 0.5.
pub struct Ensemble {
    members: Vec<Box<dyn Scorer>>,
}

impl Ensemble {
    /// An ensemble of `members` (at least two, each on the 0-1 scale); `labels[i]` names
    /// member `i` in an error (its run directory).
    pub fn new(members: Vec<Box<dyn Scorer>>, labels: &[String]) -> Result<Ensemble> {
        if members.len() < 2 {
            return Err(crate::Error::Config(format!(
                "an ensemble needs at least two members, got {}",
                members.len()
            )));
        }
        for (i, m) in members.iter().enumerate() {
            if !m.unit_scale() || m.threshold() != 0.5 {
                let label = labels
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("member {i}"));
                return Err(crate::Error::Config(format!(
                    "{label} ({}) scores on another scale than a match probability (a keypoint \
                     matcher counts good matches), so its scores cannot be averaged with the \
                     others'; ensembles take networks and learned baselines",
                    m.name()
                )));
            }
        }
        Ok(Ensemble { members })
    }

    /// Number of members.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// Never true: [`Ensemble::new`] refuses fewer than two members.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }
}

impl Scorer for Ensemble {
    /// `ensemble(a+b+c)` of the members' names.
    fn name(&self) -> String {
        let names: Vec<String> = self.members.iter().map(|m| m.name()).collect();
        format!("ensemble({})", names.join("+"))
    }

    fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
        let scores = self.score_batch(&[(a, b)])?;
        scores.first().copied().ok_or_else(|| crate::Error::Scorer {
            scorer: self.name(),
            message: "no score for a single pair".into(),
        })
    }

    /// The members' scores summed in member order, then divided by their number.
    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        let mut sum = vec![0f64; pairs.len()];
        for m in &self.members {
            let scores = m.score_batch(pairs)?;
            if scores.len() != pairs.len() {
                return Err(crate::Error::Scorer {
                    scorer: m.name(),
                    message: format!("{} scores for {} pairs", scores.len(), pairs.len()),
                });
            }
            for (s, v) in sum.iter_mut().zip(scores) {
                *s += f64::from(v);
            }
        }
        let n = self.members.len() as f64;
        Ok(sum.into_iter().map(|s| (s / n) as f32).collect())
    }

    fn unit_scale(&self) -> bool {
        true
    }
}

/// A scorer averaged over each pair as it is and mirrored left to right (both patches):
/// test-time augmentation. On the real data's unseen classes it raised the one-epoch
/// descriptor network's AUC on every seed and lowered it a little on the training
/// classes (docs/results/ablations.md), so it is a choice, not a default.
pub struct Mirrored<S> {
    inner: S,
}

impl<S: Scorer> Mirrored<S> {
    pub fn new(inner: S) -> Mirrored<S> {
        Mirrored { inner }
    }
}

impl<S: Scorer> Scorer for Mirrored<S> {
    /// `mirrored(NAME)` of the scorer averaged.
    fn name(&self) -> String {
        format!("mirrored({})", self.inner.name())
    }

    fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
        let scores = self.score_batch(&[(a, b)])?;
        scores.first().copied().ok_or_else(|| crate::Error::Scorer {
            scorer: self.name(),
            message: "no score for a single pair".into(),
        })
    }

    /// The mean of the scores of the pairs and of their mirrored copies.
    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        let plain = self.inner.score_batch(pairs)?;
        let mirrored: Vec<(Patch, Patch)> = pairs
            .iter()
            .map(|(a, b)| (a.mirrored(), b.mirrored()))
            .collect();
        let refs: Vec<(&Patch, &Patch)> = mirrored.iter().map(|(a, b)| (a, b)).collect();
        let flipped = self.inner.score_batch(&refs)?;
        if plain.len() != pairs.len() || flipped.len() != pairs.len() {
            return Err(crate::Error::Scorer {
                scorer: self.inner.name(),
                message: format!(
                    "{} and {} scores for {} pairs",
                    plain.len(),
                    flipped.len(),
                    pairs.len()
                ),
            });
        }
        Ok(plain
            .iter()
            .zip(&flipped)
            .map(|(&p, &f)| ((f64::from(p) + f64::from(f)) / 2.0) as f32)
            .collect())
    }

    fn threshold(&self) -> f32 {
        self.inner.threshold()
    }

    fn unit_scale(&self) -> bool {
        self.inner.unit_scale()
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
    fn unit_scale(&self) -> bool {
        (**self).unit_scale()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scores every pair `value`; on the 0-1 scale when `unit`.
    struct Constant {
        value: f32,
        unit: bool,
    }

    impl Scorer for Constant {
        fn name(&self) -> String {
            format!("c{}", self.value)
        }
        fn score(&self, _: &Patch, _: &Patch) -> Result<f32> {
            Ok(self.value)
        }
        fn unit_scale(&self) -> bool {
            self.unit
        }
    }

    fn member(value: f32, unit: bool) -> Box<dyn Scorer> {
        Box::new(Constant { value, unit })
    }

    #[test]
    fn an_ensemble_averages_its_members() {
        let e = Ensemble::new(
            vec![member(0.2, true), member(0.9, true), member(0.4, true)],
            &[],
        )
        .unwrap();
        let p = Patch::from_pixels(vec![0; crate::PATCH_PIXELS]).unwrap();
        // (0.2 + 0.9 + 0.4) / 3 = 0.5.
        assert!((e.score(&p, &p).unwrap() - 0.5).abs() < 1e-7);
        assert_eq!(e.name(), "ensemble(c0.2+c0.9+c0.4)");
        assert!(e.unit_scale());
    }

    #[test]
    fn an_ensemble_refuses_counts_and_single_members() {
        let e = Ensemble::new(
            vec![member(0.2, true), member(3.0, false)],
            &["runs/a".into(), "runs/sift".into()],
        )
        .err()
        .unwrap()
        .to_string();
        assert!(
            e.contains("runs/sift") && e.contains("another scale"),
            "{e}"
        );
        assert!(Ensemble::new(vec![member(0.2, true)], &[]).is_err());
    }

    /// Scores a pair by the first pixel of `a`: mirroring moves it to the row's end.
    struct FirstPixel;

    impl Scorer for FirstPixel {
        fn name(&self) -> String {
            "first".into()
        }
        fn score(&self, a: &Patch, _: &Patch) -> Result<f32> {
            Ok(f32::from(a.get(0, 0)) / 255.0)
        }
        fn unit_scale(&self) -> bool {
            true
        }
    }

    #[test]
    fn mirrored_averages_the_pair_and_its_mirror_image() {
        let mut pixels = vec![0u8; crate::PATCH_PIXELS];
        pixels[0] = 255; // column 0 of row 0; the mirror puts column 95's 51 there
        pixels[95] = 51;
        let a = Patch::from_pixels(pixels).unwrap();
        let m = Mirrored::new(FirstPixel);
        // (255 + 51) / 2 / 255 = 0.6.
        let score = m.score(&a, &a).unwrap();
        assert!((score - 0.6).abs() < 1e-6, "{score}");
        assert_eq!(m.name(), "mirrored(first)");
        assert!(m.unit_scale());
        assert_eq!(m.score_batch(&[(&a, &a), (&a, &a)]).unwrap().len(), 2);
    }
}
