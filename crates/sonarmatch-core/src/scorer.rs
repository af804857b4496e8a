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

/// [`Scorer::score`] of a scorer whose work is in its [`Scorer::score_batch`]: the batch of
/// one pair.
pub fn score_one_by_batch<S: Scorer + ?Sized>(scorer: &S, a: &Patch, b: &Patch) -> Result<f32> {
    let scores = scorer.score_batch(&[(a, b)])?;
    scores.first().copied().ok_or_else(|| crate::Error::Scorer {
        scorer: scorer.name(),
        message: "no score for a single pair".into(),
    })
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

    /// The members, in order.
    pub fn members(&self) -> &[Box<dyn Scorer>] {
        &self.members
    }

    /// The ensemble's scores from its members' own, one list a member in member order:
    /// each pair's scores summed in member order (in `f64`), then divided by their number,
    /// which is how the ensemble's own `score_batch` scores. So the members' scores of a
    /// pair set, kept from scoring it with each of them, give the ensemble's without
    /// scoring again.
    ///
    /// # Errors
    /// No lists, or lists of different lengths (naming both).
    pub fn mean_of(member_scores: &[Vec<f32>]) -> Result<Vec<f32>> {
        let Some(first) = member_scores.first() else {
            return Err(crate::Error::Config(
                "an ensemble's mean of no members' scores".into(),
            ));
        };
        let len = first.len();
        if let Some((i, other)) = member_scores
            .iter()
            .enumerate()
            .find(|(_, s)| s.len() != len)
        {
            return Err(crate::Error::Config(format!(
                "member 0 gave {len} scores and member {i} {}: an ensemble averages scores \
                 of the same pairs",
                other.len()
            )));
        }
        let n = member_scores.len() as f64;
        Ok((0..len)
            .map(|i| {
                let sum = member_scores
                    .iter()
                    .fold(0f64, |sum, s| sum + f64::from(s[i]));
                (sum / n) as f32
            })
            .collect())
    }
}

impl Scorer for Ensemble {
    /// `ensemble(a+b+c)` of the members' names.
    fn name(&self) -> String {
        let names: Vec<String> = self.members.iter().map(|m| m.name()).collect();
        format!("ensemble({})", names.join("+"))
    }

    fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
        score_one_by_batch(self, a, b)
    }

    /// The members' scores summed in member order, then divided by their number
    /// ([`Ensemble::mean_of`]).
    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        let mut all = Vec::with_capacity(self.members.len());
        for m in &self.members {
            let scores = m.score_batch(pairs)?;
            if scores.len() != pairs.len() {
                return Err(crate::Error::Scorer {
                    scorer: m.name(),
                    message: format!("{} scores for {} pairs", scores.len(), pairs.len()),
                });
            }
            all.push(scores);
        }
        Ensemble::mean_of(&all)
    }

    fn unit_scale(&self) -> bool {
        true
    }
}

/// What starts an ensemble's scorer spec: `ensemble:RUN,RUN[,RUN...]`.
pub const ENSEMBLE_PREFIX: &str = "ensemble:";
/// What starts a mirrored scorer's spec: `mirrored:SPEC`, any other spec.
pub const MIRRORED_PREFIX: &str = "mirrored:";
/// What starts a Monte Carlo dropout scorer's spec: `mc-dropout:RUN`, a network's run
/// directory scored with its dropout on, several passes averaged.
pub const MC_DROPOUT_PREFIX: &str = "mc-dropout:";

/// The run directories and matcher names a scorer spec is made of: `mirrored:`,
/// `both-orders:` and `mc-dropout:` taken off, an ensemble's list split at its commas.
/// For the checks that an output never replaces an input
/// ([`crate::io::inputs_with_scorers`]); the parsing itself is the `sonarmatch` crate's.
pub fn spec_parts(spec: &str) -> Vec<&str> {
    let mut rest = spec;
    while let Some(inner) = rest
        .strip_prefix(MIRRORED_PREFIX)
        .or_else(|| rest.strip_prefix(BOTH_ORDERS_PREFIX))
    {
        rest = inner;
    }
    if let Some(run) = rest.strip_prefix(MC_DROPOUT_PREFIX) {
        return vec![run];
    }
    match rest.strip_prefix(ENSEMBLE_PREFIX) {
        Some(list) => list.split(',').collect(),
        None => vec![rest],
    }
}

/// Which views of each pair a trained network scores, recorded in its run directory
/// (`config.json`'s `"test_views"`), so that a recipe that scores mirrored (the `best`
/// preset) does so wherever the run is loaded, without `mirrored:` in every spec.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TestViews {
    /// Each pair as it is (the paper's; runs saved before the setting existed).
    #[default]
    Plain,
    /// Each pair as it is and mirrored left to right, the scores averaged ([`Mirrored`]);
    /// for descriptors, each patch's and its mirror image's summed to unit length.
    Mirrored,
    /// Four views: each pair and its mirror, each in both orders ([`Mirrored`] of
    /// [`BothOrders`]), for the order-sensitive networks (two-chan-class gained on 5 of 6
    /// seeds over mirrored alone, docs/results/ablations.md). The descriptor network is
    /// symmetric, so training refuses it there; a patch's descriptor has no order, so a
    /// siamese classifier's describes as [`TestViews::Mirrored`].
    MirroredBothOrders,
}

impl TestViews {
    /// Every choice, in `--help` order.
    pub const ALL: [TestViews; 3] = [
        TestViews::Plain,
        TestViews::Mirrored,
        TestViews::MirroredBothOrders,
    ];

    /// The command-line and config.json name.
    pub fn name(self) -> &'static str {
        match self {
            TestViews::Plain => "plain",
            TestViews::Mirrored => "mirrored",
            TestViews::MirroredBothOrders => "mirrored-both-orders",
        }
    }

    /// Whether each pair is scored mirrored as well.
    pub fn mirrors(self) -> bool {
        self != TestViews::Plain
    }

    /// Whether each pair is scored in both orders as well.
    pub fn both_orders(self) -> bool {
        self == TestViews::MirroredBothOrders
    }
}

/// A scorer averaged over each pair as it is and mirrored left to right (both patches):
/// test-time augmentation. On the real data's unseen classes it raised the one-epoch
/// descriptor network's AUC on every seed and lowered it a little on the training
/// classes (docs/results/ablations.md), so it is a choice, not a default. A keypoint
/// matcher's score becomes the mean of two match counts, so that a pair is called a match
/// when its two views have at least two good matches together (AUC is unaffected).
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
        score_one_by_batch(self, a, b)
    }

    /// The mean of the scores of the pairs and of their mirrored copies.
    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        let mirrored: Vec<(Patch, Patch)> = pairs
            .iter()
            .map(|(a, b)| (a.mirrored(), b.mirrored()))
            .collect();
        let refs: Vec<(&Patch, &Patch)> = mirrored.iter().map(|(a, b)| (a, b)).collect();
        mean_of_two_views(&self.inner, pairs, &refs)
    }

    fn threshold(&self) -> f32 {
        self.inner.threshold()
    }

    fn unit_scale(&self) -> bool {
        self.inner.unit_scale()
    }
}

/// The mean of `inner`'s scores of `pairs` and of `other`, the same pairs seen another
/// way (mirrored, swapped), pair by pair.
fn mean_of_two_views<S: Scorer>(
    inner: &S,
    pairs: &[(&Patch, &Patch)],
    other: &[(&Patch, &Patch)],
) -> Result<Vec<f32>> {
    let first = inner.score_batch(pairs)?;
    let second = inner.score_batch(other)?;
    if first.len() != pairs.len() || second.len() != pairs.len() {
        return Err(crate::Error::Scorer {
            scorer: inner.name(),
            message: format!(
                "{} and {} scores for {} pairs",
                first.len(),
                second.len(),
                pairs.len()
            ),
        });
    }
    Ok(first
        .iter()
        .zip(&second)
        .map(|(&p, &f)| ((f64::from(p) + f64::from(f)) / 2.0) as f32)
        .collect())
}

/// What starts a both-orders scorer's spec: `both-orders:SPEC`.
pub const BOTH_ORDERS_PREFIX: &str = "both-orders:";

/// A scorer averaged over each pair in both orders, `(a, b)` and `(b, a)`: for the
/// order-sensitive scorers, whose score of a pair depends on which patch comes first
/// although a match does not: the two-channel networks, the siamese classifiers, and the
/// keypoint matchers (Lowe's ratio test matches a's keypoints in b, so the count differs
/// with the order; their mean of two counts calls a pair a match from one good match in
/// each order, or two in one). For the descriptor network, whose distance is symmetric, it
/// changes nothing but the work.
pub struct BothOrders<S> {
    inner: S,
}

impl<S: Scorer> BothOrders<S> {
    pub fn new(inner: S) -> BothOrders<S> {
        BothOrders { inner }
    }
}

impl<S: Scorer> Scorer for BothOrders<S> {
    /// `both-orders(NAME)` of the scorer averaged.
    fn name(&self) -> String {
        format!("both-orders({})", self.inner.name())
    }

    fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
        score_one_by_batch(self, a, b)
    }

    /// The mean of the scores of the pairs and of the pairs swapped.
    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        let swapped: Vec<(&Patch, &Patch)> = pairs.iter().map(|&(a, b)| (b, a)).collect();
        mean_of_two_views(&self.inner, pairs, &swapped)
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

    #[test]
    fn test_views_are_named_as_config_json_records_them() {
        for v in TestViews::ALL {
            assert_eq!(serde_json::to_value(v).unwrap(), v.name());
        }
        assert_eq!(TestViews::default(), TestViews::Plain);
        let read: TestViews = serde_json::from_str("\"mirrored\"").unwrap();
        assert_eq!(read, TestViews::Mirrored);
    }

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
    fn kept_member_scores_give_the_ensembles_own() {
        // Pair by pair: (0.2 + 0.4) / 2 = 0.3 and (0.9 + 0.1) / 2 = 0.5.
        let mean = Ensemble::mean_of(&[vec![0.2, 0.9], vec![0.4, 0.1]]).unwrap();
        assert_eq!(mean.len(), 2);
        assert!((mean[0] - 0.3).abs() < 1e-7 && (mean[1] - 0.5).abs() < 1e-7);
        // Summed in f64, in member order, divided once: (1e8 + 4 + 4) / 3 = 33333336,
        // which a sum in f32 misses (there 1e8 + 4 rounds back to 1e8, whose neighbours
        // are 8 apart, and the mean comes to 33333334).
        let kept = [vec![1e8f32], vec![4.0], vec![4.0]];
        let by_hand = 33_333_336f32;
        let in_f32 = (1e8f32 + 4.0 + 4.0) / 3.0;
        assert_eq!(in_f32, 33_333_334f32);
        assert_eq!(Ensemble::mean_of(&kept).unwrap(), vec![by_hand]);
        // And what the ensemble scores itself, from its members' scores.
        let e = Ensemble::new(
            vec![member(1e8, true), member(4.0, true), member(4.0, true)],
            &[],
        )
        .unwrap();
        let p = Patch::from_pixels(vec![0; crate::PATCH_PIXELS]).unwrap();
        assert_eq!(e.score_batch(&[(&p, &p)]).unwrap(), vec![by_hand]);
        // Lists of other lengths, or none, are refused rather than cut short.
        let err = Ensemble::mean_of(&[vec![0.2, 0.9], vec![0.4]])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("member 0 gave 2 scores and member 1 1"),
            "{err}"
        );
        assert!(Ensemble::mean_of(&[]).is_err());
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

    /// Scores a pair by the first pixel of row 0 of `a` and the last of `b`, in 1/1000s:
    /// mirroring swaps each patch's two ends.
    struct Ends;

    impl Scorer for Ends {
        fn name(&self) -> String {
            "ends".into()
        }
        fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
            Ok((f32::from(a.get(0, 0)) + 10.0 * f32::from(b.get(95, 0))) / 1000.0)
        }
        fn unit_scale(&self) -> bool {
            true
        }
    }

    /// A patch whose row 0 starts with `first` and ends with `last`.
    fn ends(first: u8, last: u8) -> Patch {
        let mut pixels = vec![0u8; crate::PATCH_PIXELS];
        pixels[0] = first;
        pixels[95] = last;
        Patch::from_pixels(pixels).unwrap()
    }

    #[test]
    fn mirrored_averages_each_pair_with_both_its_patches_mirrored() {
        let m = Mirrored::new(Ends);
        let (a, b) = (ends(10, 20), ends(3, 7));
        // Plain: 10 + 10 * 7 = 80; mirrored: a(0,0) = 20, b(95,0) = 3, 20 + 30 = 50;
        // the mean 65, over 1000.
        let score = m.score(&a, &b).unwrap();
        assert!((score - 0.065).abs() < 1e-6, "{score}");
        // In a batch, each pair with its own mirror, in order: (b, a) is 3 + 200 = 203
        // plain, 7 + 100 = 107 mirrored, the mean 155.
        let batch = m.score_batch(&[(&a, &b), (&b, &a)]).unwrap();
        assert_eq!(batch.len(), 2);
        assert!((batch[0] - 0.065).abs() < 1e-6, "{batch:?}");
        assert!((batch[1] - 0.155).abs() < 1e-6, "{batch:?}");
        assert_eq!(m.name(), "mirrored(ends)");
        assert!(m.unit_scale());
    }

    #[test]
    fn both_orders_averages_each_pair_with_its_swapped_pair() {
        let s = BothOrders::new(Ends);
        let (a, b) = (ends(10, 20), ends(3, 7));
        // (a, b): 10 + 10 * 7 = 80; (b, a): 3 + 10 * 20 = 203; the mean 141.5, over 1000.
        let score = s.score(&a, &b).unwrap();
        assert!((score - 0.1415).abs() < 1e-6, "{score}");
        // Either order of a pair gets the same score.
        let batch = s.score_batch(&[(&a, &b), (&b, &a)]).unwrap();
        assert_eq!(batch.len(), 2);
        assert!((batch[0] - batch[1]).abs() < 1e-7, "{batch:?}");
        assert_eq!(s.name(), "both-orders(ends)");
        assert!(s.unit_scale());
    }

    #[test]
    fn a_specs_parts_are_its_runs_and_names() {
        assert_eq!(spec_parts("runs/a"), ["runs/a"]);
        assert_eq!(spec_parts("mirrored:runs/a"), ["runs/a"]);
        assert_eq!(spec_parts("mirrored:ensemble:r1,r2"), ["r1", "r2"]);
        assert_eq!(spec_parts("both-orders:mirrored:runs/a"), ["runs/a"]);
        assert_eq!(
            spec_parts("mirrored:both-orders:ensemble:r1,r2"),
            ["r1", "r2"]
        );
        assert_eq!(spec_parts("ensemble:r1,r2,r3"), ["r1", "r2", "r3"]);
        assert_eq!(spec_parts("mc-dropout:runs/a"), ["runs/a"]);
        assert_eq!(spec_parts("mirrored:mc-dropout:runs/a"), ["runs/a"]);
        assert_eq!(spec_parts("sift:0.01"), ["sift:0.01"]);
    }
}
