//! The ROC curve of a scorer, its area (AUC) with ties handled exactly, and FPR95.
//!
//! Every measure here is threshold-free: a pair counts as predicted positive at threshold
//! `t` when its score is `>= t`, and `t` runs over the distinct scores, highest first.
//! Tied scores therefore move the curve diagonally in one step, which is what makes the
//! trapezoid area equal to the Mann-Whitney statistic with ties counted one half
//! (scikit-learn's `roc_curve` and `roc_auc_score` do the same).

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// The true positive rate at which FPR95 is read (the optical patch-matching convention).
pub const FPR95_TPR: f64 = 0.95;

/// Points of a ROC curve, from (0, 0) to (1, 1), one a distinct score.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RocCurve {
    /// False positive rate of each point.
    pub fpr: Vec<f64>,
    /// True positive rate of each point.
    pub tpr: Vec<f64>,
    /// The score at or above which a pair is predicted positive for each point. The first
    /// point (nothing predicted positive) has `+inf`, written as `null` in JSON.
    #[serde(with = "infinite_as_null")]
    pub thresholds: Vec<f64>,
}

impl RocCurve {
    /// True for the curve of no data (used to leave curves out of summaries).
    pub fn is_empty(&self) -> bool {
        self.fpr.is_empty()
    }

    /// Area under the curve by the trapezoid rule.
    pub fn auc(&self) -> f64 {
        self.fpr
            .windows(2)
            .zip(self.tpr.windows(2))
            .map(|(f, t)| (f[1] - f[0]) * (t[1] + t[0]) / 2.0)
            .sum()
    }

    /// The lowest false positive rate among the points whose true positive rate is at
    /// least `tpr`: the curve is not interpolated, so the figure is one a real threshold
    /// gives. 1 when no point reaches `tpr` (only possible for `tpr > 1`).
    pub fn fpr_at_tpr(&self, tpr: f64) -> f64 {
        self.fpr
            .iter()
            .zip(&self.tpr)
            .filter(|&(_, &t)| t >= tpr)
            .map(|(&f, _)| f)
            .fold(1.0, f64::min)
    }

    /// FPR95: the false positive rate at 95% true positive rate.
    pub fn fpr95(&self) -> f64 {
        self.fpr_at_tpr(FPR95_TPR)
    }
}

/// Scores grouped by distinct value, highest first, with how many positives and negatives
/// share each value. The common ground of the curve, the AUC and the bootstrap.
#[derive(Debug, Clone)]
pub(crate) struct TieGroups {
    /// The distinct scores, descending.
    pub scores: Vec<f32>,
    /// For each input pair, the index of its group in `scores`.
    pub group_of: Vec<usize>,
    /// Positives in each group.
    pub positives: Vec<u64>,
    /// Negatives in each group.
    pub negatives: Vec<u64>,
}

impl TieGroups {
    /// Groups `scores` by value. Fails on mismatched lengths, no pairs, a NaN score, or
    /// labels of only one class (the ROC is undefined then).
    pub fn new(scores: &[f32], labels: &[bool]) -> Result<TieGroups> {
        check_inputs(scores, labels)?;
        let mut order: Vec<usize> = (0..scores.len()).collect();
        order.sort_by(|&i, &j| scores[j].total_cmp(&scores[i]));
        let mut groups = TieGroups {
            scores: Vec::new(),
            group_of: vec![0; scores.len()],
            positives: Vec::new(),
            negatives: Vec::new(),
        };
        for i in order {
            // `==` rather than bit equality, so that -0.0 and 0.0 are one threshold.
            if groups.scores.last() != Some(&scores[i]) {
                groups.scores.push(scores[i]);
                groups.positives.push(0);
                groups.negatives.push(0);
            }
            let g = groups.scores.len() - 1;
            groups.group_of[i] = g;
            if labels[i] {
                groups.positives[g] += 1;
            } else {
                groups.negatives[g] += 1;
            }
        }
        Ok(groups)
    }
}

/// The exact AUC from per-group positive and negative counts (or bootstrap weights), in
/// descending score order. Twice the area is summed in integers, so the result is exact
/// up to the final division.
pub(crate) fn auc_of_counts(positives: &[u64], negatives: &[u64]) -> f64 {
    let (mut tp, mut fp, mut twice_area) = (0u64, 0u64, 0u64);
    for (&p, &n) in positives.iter().zip(negatives) {
        // Trapezoid of width n (new false positives) between heights tp and tp + p.
        twice_area += n * (2 * tp + p);
        tp += p;
        fp += n;
    }
    if tp == 0 || fp == 0 {
        return f64::NAN;
    }
    twice_area as f64 / (2.0 * tp as f64 * fp as f64)
}

fn check_inputs(scores: &[f32], labels: &[bool]) -> Result<()> {
    if scores.len() != labels.len() {
        return Err(Error::Config(format!(
            "{} scores but {} labels",
            scores.len(),
            labels.len()
        )));
    }
    if scores.is_empty() {
        return Err(Error::Config("no pairs to evaluate".into()));
    }
    if let Some(i) = scores.iter().position(|s| s.is_nan()) {
        return Err(Error::Config(format!("score of pair {i} is NaN")));
    }
    let positives = labels.iter().filter(|&&l| l).count();
    if positives == 0 || positives == labels.len() {
        return Err(Error::Config(format!(
            "the ROC needs both matches and non-matches, but all {} pairs are {}",
            labels.len(),
            if positives == 0 {
                "non-matches"
            } else {
                "matches"
            }
        )));
    }
    Ok(())
}

/// The ROC curve of `scores` against `labels` (true = match), one point per distinct score.
pub fn roc_curve(scores: &[f32], labels: &[bool]) -> Result<RocCurve> {
    let groups = TieGroups::new(scores, labels)?;
    Ok(curve_of_groups(&groups))
}

pub(crate) fn curve_of_groups(groups: &TieGroups) -> RocCurve {
    let total_pos: u64 = groups.positives.iter().sum();
    let total_neg: u64 = groups.negatives.iter().sum();
    let points = groups.scores.len() + 1;
    let mut curve = RocCurve {
        fpr: Vec::with_capacity(points),
        tpr: Vec::with_capacity(points),
        thresholds: Vec::with_capacity(points),
    };
    curve.fpr.push(0.0);
    curve.tpr.push(0.0);
    curve.thresholds.push(f64::INFINITY);
    let (mut tp, mut fp) = (0u64, 0u64);
    for ((&s, &p), &n) in groups
        .scores
        .iter()
        .zip(&groups.positives)
        .zip(&groups.negatives)
    {
        tp += p;
        fp += n;
        curve.fpr.push(fp as f64 / total_neg as f64);
        curve.tpr.push(tp as f64 / total_pos as f64);
        curve.thresholds.push(s as f64);
    }
    curve
}

/// Area under the ROC curve of `scores` against `labels`, exact with ties (a tied
/// positive-negative pair counts one half).
pub fn auc(scores: &[f32], labels: &[bool]) -> Result<f64> {
    let groups = TieGroups::new(scores, labels)?;
    Ok(auc_of_counts(&groups.positives, &groups.negatives))
}

/// FPR95 of `scores` against `labels`: see [`RocCurve::fpr95`].
pub fn fpr95(scores: &[f32], labels: &[bool]) -> Result<f64> {
    Ok(roc_curve(scores, labels)?.fpr95())
}

/// JSON has no infinity: the first threshold (`+inf`) is written as `null` and read back.
mod infinite_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(values: &[f64], s: S) -> Result<S::Ok, S::Error> {
        values
            .iter()
            .map(|v| v.is_finite().then_some(*v))
            .collect::<Vec<_>>()
            .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let values = Vec::<Option<f64>>::deserialize(d)?;
        Ok(values
            .into_iter()
            .map(|v| v.unwrap_or(f64::INFINITY))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: bool = true;
    const F: bool = false;

    #[test]
    fn perfect_and_inverted_and_constant_scores() {
        let labels = [T, T, F, F];
        assert_eq!(auc(&[0.9, 0.8, 0.2, 0.1], &labels).unwrap(), 1.0);
        assert_eq!(auc(&[0.1, 0.2, 0.8, 0.9], &labels).unwrap(), 0.0);
        // Every pair tied: each of the 4 positive-negative pairs counts 1/2.
        assert_eq!(auc(&[0.5; 4], &labels).unwrap(), 0.5);
    }

    #[test]
    fn auc_with_ties_worked_by_hand() {
        // scores 0.9+ 0.7+ 0.7- 0.5- 0.5+ 0.1-  (3 positives, 3 negatives, 9 pairs)
        // positive 0.9 beats all 3 negatives: 3
        // positive 0.7 ties one 0.7, beats 0.5 and 0.1: 0.5 + 2 = 2.5
        // positive 0.5 ties 0.5, beats 0.1, loses to 0.7: 0.5 + 1 = 1.5
        // AUC = (3 + 2.5 + 1.5) / 9 = 7/9
        let scores = [0.9, 0.7, 0.7, 0.5, 0.5, 0.1];
        let labels = [T, T, F, F, T, F];
        let a = auc(&scores, &labels).unwrap();
        assert!((a - 7.0 / 9.0).abs() < 1e-12, "{a}");
        let curve = roc_curve(&scores, &labels).unwrap();
        // Thresholds inf, 0.9, 0.7, 0.5, 0.1 give (fp, tp) = (0,0) (0,1) (1,2) (2,3) (3,3).
        let third = 1.0 / 3.0;
        let expect_fpr = [0.0, 0.0, third, 2.0 * third, 1.0];
        let expect_tpr = [0.0, third, 2.0 * third, 1.0, 1.0];
        for (got, want) in curve.fpr.iter().zip(expect_fpr) {
            assert!((got - want).abs() < 1e-12);
        }
        for (got, want) in curve.tpr.iter().zip(expect_tpr) {
            assert!((got - want).abs() < 1e-12);
        }
        assert_eq!(curve.thresholds[0], f64::INFINITY);
        assert!((curve.thresholds[2] - 0.7).abs() < 1e-6);
        // The trapezoid over the curve agrees with the integer count.
        assert!((curve.auc() - a).abs() < 1e-12);
        // TPR reaches 0.95 first at the point (2/3, 1).
        assert!((curve.fpr95() - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn fpr95_reads_the_first_point_at_95_percent() {
        // 20 positives scored 1..=20, 20 negatives scored 0.5..=19.5 (shifted down by 0.5).
        // TPR >= 0.95 needs 19 positives, i.e. threshold 2: negatives at or above 2 are
        // 2.5..19.5, that is 18 of 20, so FPR95 = 0.9.
        let mut scores: Vec<f32> = (1..=20).map(|i| i as f32).collect();
        scores.extend((1..=20).map(|i| i as f32 - 0.5));
        let labels: Vec<bool> = (0..40).map(|i| i < 20).collect();
        assert!((fpr95(&scores, &labels).unwrap() - 0.9).abs() < 1e-12);
    }

    #[test]
    fn negative_zero_and_zero_are_one_threshold() {
        let groups = TieGroups::new(&[0.0, -0.0], &[T, F]).unwrap();
        assert_eq!(groups.scores.len(), 1);
        assert_eq!(auc(&[0.0, -0.0], &[T, F]).unwrap(), 0.5);
    }

    #[test]
    fn bad_input_is_an_error_naming_the_problem() {
        let err = auc(&[0.1, f32::NAN], &[T, F]).unwrap_err().to_string();
        assert!(err.contains("pair 1 is NaN"), "{err}");
        let err = auc(&[0.1, 0.2], &[T, T]).unwrap_err().to_string();
        assert!(err.contains("all 2 pairs are matches"), "{err}");
        let err = auc(&[0.1], &[T, F]).unwrap_err().to_string();
        assert!(err.contains("1 scores but 2 labels"), "{err}");
        assert!(auc(&[], &[]).is_err());
    }

    #[test]
    fn infinite_threshold_round_trips_through_json() {
        let curve = roc_curve(&[0.3, 0.2], &[T, F]).unwrap();
        let json = serde_json::to_string(&curve).unwrap();
        assert!(json.contains("\"thresholds\":[null,"), "{json}");
        let back: RocCurve = serde_json::from_str(&json).unwrap();
        assert_eq!(back, curve);
    }

    /// Scores, AUCs and FPR95s made by `bench/auc-reference.py` with scikit-learn's
    /// `roc_auc_score`. The scores are integers 0..=9 divided by 10 on purpose: many ties.
    #[test]
    fn agrees_with_scikit_learn() {
        for case in crate::eval::sklearn_reference::CASES {
            let got = auc(case.scores, case.labels).unwrap();
            assert!(
                (got - case.sklearn_auc).abs() < 1e-12,
                "case {}: ours {got}, scikit-learn {}",
                case.name,
                case.sklearn_auc
            );
            let got = fpr95(case.scores, case.labels).unwrap();
            assert!(
                (got - case.sklearn_fpr95).abs() < 1e-12,
                "case {}: ours FPR95 {got}, scikit-learn {}",
                case.name,
                case.sklearn_fpr95
            );
        }
    }
}
