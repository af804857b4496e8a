//! The result of evaluating one scorer on one pair set, and how it is computed from scores.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::bootstrap::interval_of_groups;
use super::roc::{auc_of_counts, curve_of_groups, RocCurve, TieGroups};
use super::EvalOptions;
use crate::pairs::PairKind;
use crate::{Error, Result};

/// Everything the paper's tables report about one scorer on one pair set, plus FPR95, the
/// AUC's bootstrap interval and the curve itself. Accuracies are fractions in [0, 1].
///
/// Serialised (the `evaluate --json` object) with the keys `scorer`, `pairs`,
/// `positives`, `threshold`, `auc`, `auc_ci`, `bootstrap_resamples`, `bootstrap_seed`,
/// `fpr95`, `accuracy`, `mean_accuracy`, `per_kind`, `per_kind_pairs` and `roc` (left
/// out when empty, see [`Self::without_roc`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The scorer's name, e.g. `two-chan-class` or `sift`.
    pub scorer: String,
    /// Pairs evaluated.
    pub pairs: usize,
    /// Of which matches.
    pub positives: usize,
    /// A pair is called a match when its score is strictly above this.
    pub threshold: f32,
    /// Area under the ROC curve, exact with ties.
    pub auc: f64,
    /// Stratified percentile bootstrap 95% interval of the AUC, `[low, high]`.
    pub auc_ci: [f64; 2],
    /// Bootstrap replicates behind `auc_ci`.
    pub bootstrap_resamples: usize,
    /// Seed of those replicates: the same seed and pairs give the same interval.
    pub bootstrap_seed: u64,
    /// False positive rate at 95% true positive rate.
    pub fpr95: f64,
    /// Fraction of all pairs decided right at the threshold.
    pub accuracy: f64,
    /// The paper's "mean accuracy": the unweighted mean of the per-kind accuracies of the
    /// paper's three kinds (13 of the paper's 16 rows are exactly that mean; with the
    /// protocol's 2:1:1 pairs it weighs the match kind half as much as `accuracy` does).
    /// `None` when the set has none of those kinds (imported pairs of unknown kind).
    pub mean_accuracy: Option<f64>,
    /// Accuracy on the pairs of each kind present.
    pub per_kind: BTreeMap<PairKind, f64>,
    /// How many pairs of each kind there are.
    pub per_kind_pairs: BTreeMap<PairKind, usize>,
    /// The ROC curve, one point a distinct score.
    #[serde(default, skip_serializing_if = "RocCurve::is_empty")]
    pub roc: RocCurve,
}

impl Evaluation {
    /// The same evaluation without its curve: what summaries like `results.json` keep,
    /// since a curve has as many points as the set has distinct scores.
    pub fn without_roc(&self) -> Evaluation {
        Evaluation {
            roc: RocCurve::default(),
            ..self.clone()
        }
    }

    /// Accuracy on pairs of `kind`, if the set has any.
    pub fn kind_accuracy(&self, kind: PairKind) -> Option<f64> {
        self.per_kind.get(&kind).copied()
    }
}

/// Evaluates saved scores: `scores[i]`, `labels[i]` (true = match) and `kinds[i]` describe
/// pair `i`; a pair is decided a match when its score is above `threshold`.
/// Share of pairs whose decision `score > threshold` equals the label: the one
/// accuracy-at-threshold of the workspace (0 for no pairs).
pub fn accuracy(scores: &[f32], labels: &[bool], threshold: f32) -> f64 {
    if labels.is_empty() {
        return 0.0;
    }
    let right = scores
        .iter()
        .zip(labels)
        .filter(|(&s, &l)| (s > threshold) == l)
        .count();
    right as f64 / labels.len() as f64
}

/// For each kind of pair present, (pairs decided right, pairs): a pair is decided a match
/// when its score is above `threshold`, as in [`accuracy`]. `scores[i]`, `labels[i]` and
/// `kinds[i]` describe pair `i`; in the kinds' order.
pub fn kind_counts(
    scores: &[f32],
    labels: &[bool],
    kinds: &[PairKind],
    threshold: f32,
) -> BTreeMap<PairKind, (usize, usize)> {
    let mut counts = BTreeMap::<PairKind, (usize, usize)>::new();
    for ((&score, &label), &kind) in scores.iter().zip(labels).zip(kinds) {
        let (right, n) = counts.entry(kind).or_default();
        *right += usize::from((score > threshold) == label);
        *n += 1;
    }
    counts
}

pub fn evaluate_scores(
    name: &str,
    scores: &[f32],
    labels: &[bool],
    kinds: &[PairKind],
    threshold: f32,
    opts: &EvalOptions,
) -> Result<Evaluation> {
    if kinds.len() != labels.len() {
        return Err(Error::Config(format!(
            "scorer {name}: {} pair kinds but {} labels",
            kinds.len(),
            labels.len()
        )));
    }
    if threshold.is_nan() {
        return Err(Error::Config(format!("scorer {name}: threshold is NaN")));
    }
    // Per-kind accuracies of mislabelled pairs would be figures of other pairs.
    if let Some(why) = PairKind::contradiction(labels.iter().copied().zip(kinds.iter().copied())) {
        return Err(Error::Dataset(format!("scorer {name}: {why}")));
    }
    let groups = TieGroups::new(scores, labels).map_err(|e| Error::Scorer {
        scorer: name.to_string(),
        message: e.to_string(),
    })?;
    let roc = curve_of_groups(&groups);

    let counts = kind_counts(scores, labels, kinds, threshold);
    let per_kind: BTreeMap<PairKind, f64> = counts
        .iter()
        .map(|(&k, &(right, n))| (k, right as f64 / n as f64))
        .collect();
    let count: BTreeMap<PairKind, usize> = counts.iter().map(|(&k, &(_, n))| (k, n)).collect();
    let paper_kinds: Vec<f64> = per_kind
        .iter()
        .filter(|&(&k, _)| k != PairKind::Unknown)
        .map(|(_, &a)| a)
        .collect();
    let mean_accuracy = (!paper_kinds.is_empty())
        .then(|| paper_kinds.iter().sum::<f64>() / paper_kinds.len() as f64);

    Ok(Evaluation {
        scorer: name.to_string(),
        pairs: scores.len(),
        positives: labels.iter().filter(|&&l| l).count(),
        threshold,
        auc: auc_of_counts(&groups.positives, &groups.negatives),
        auc_ci: interval_of_groups(&groups, labels, opts.bootstrap_resamples, opts.seed)?,
        bootstrap_resamples: opts.bootstrap_resamples,
        bootstrap_seed: opts.seed,
        fpr95: roc.fpr95(),
        accuracy: accuracy(scores, labels, threshold),
        mean_accuracy,
        per_kind,
        per_kind_pairs: count,
        roc,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use PairKind::*;

    #[test]
    fn accuracies_worked_by_hand() {
        // pair  score label kind       decided (> 0.5)  right?
        // 0     0.9   +     obj-obj+   match            yes
        // 1     0.4   +     obj-obj+   non-match        no
        // 2     0.6   -     obj-obj-   match            no
        // 3     0.2   -     obj-obj-   non-match        yes
        // 4     0.5   -     obj-bg-    non-match (0.5 is not above 0.5)  yes
        // 5     0.1   -     obj-bg-    non-match        yes
        // overall 4/6; per kind 1/2, 1/2, 2/2; mean of kinds (0.5 + 0.5 + 1) / 3 = 2/3.
        let scores = [0.9, 0.4, 0.6, 0.2, 0.5, 0.1];
        let labels = [true, true, false, false, false, false];
        let kinds = [
            ObjObjPos, ObjObjPos, ObjObjNeg, ObjObjNeg, ObjBgNeg, ObjBgNeg,
        ];
        let opts = EvalOptions::default();
        let e = evaluate_scores("toy", &scores, &labels, &kinds, 0.5, &opts).unwrap();
        assert_eq!(e.pairs, 6);
        assert_eq!(e.positives, 2);
        assert!((e.accuracy - 4.0 / 6.0).abs() < 1e-12);
        assert_eq!(e.kind_accuracy(ObjObjPos), Some(0.5));
        assert_eq!(e.kind_accuracy(ObjObjNeg), Some(0.5));
        assert_eq!(e.kind_accuracy(ObjBgNeg), Some(1.0));
        assert_eq!(e.kind_accuracy(Unknown), None);
        assert!((e.mean_accuracy.unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(e.per_kind_pairs[&ObjBgNeg], 2);
        // AUC: positive 0.9 beats all 4 negatives (4); positive 0.4 beats 0.2 and 0.1 (2).
        // (4 + 2) / 8 = 0.75.
        assert!((e.auc - 0.75).abs() < 1e-12);
        assert!(e.auc_ci[0] <= e.auc && e.auc <= e.auc_ci[1]);
    }

    #[test]
    fn json_has_the_documented_keys_and_kind_names() {
        let kinds = [ObjObjPos, ObjBgNeg];
        let e = evaluate_scores(
            "toy",
            &[0.7, 0.3],
            &[true, false],
            &kinds,
            0.5,
            &EvalOptions::default(),
        )
        .unwrap();
        let json = serde_json::to_value(&e).unwrap();
        for key in [
            "scorer", "pairs", "auc", "auc_ci", "fpr95", "accuracy", "per_kind", "roc",
        ] {
            assert!(json.get(key).is_some(), "missing {key} in {json}");
        }
        assert_eq!(json["per_kind"]["obj-obj+"], 1.0);
        assert_eq!(json["auc_ci"].as_array().unwrap().len(), 2);
        assert_eq!(
            json["bootstrap_seed"],
            super::super::bootstrap::DEFAULT_SEED
        );
        let summary = serde_json::to_value(e.without_roc()).unwrap();
        assert!(summary.get("roc").is_none());
        let back: Evaluation = serde_json::from_value(json).unwrap();
        assert_eq!(back, e);
    }

    #[test]
    fn unknown_kinds_only_give_no_mean_accuracy() {
        let e = evaluate_scores(
            "toy",
            &[0.7, 0.3],
            &[true, false],
            &[Unknown, Unknown],
            0.5,
            &EvalOptions::default(),
        )
        .unwrap();
        assert_eq!(e.mean_accuracy, None);
        assert_eq!(e.accuracy, 1.0);
    }

    #[test]
    fn mismatched_or_degenerate_input_names_the_scorer() {
        let opts = EvalOptions::default();
        let err = evaluate_scores("toy", &[0.7], &[true], &[], 0.5, &opts).unwrap_err();
        assert!(
            err.to_string().contains("0 pair kinds but 1 labels"),
            "{err}"
        );
        let err = evaluate_scores("toy", &[0.7], &[true], &[ObjObjPos], 0.5, &opts).unwrap_err();
        assert!(err.to_string().starts_with("scorer toy:"), "{err}");
        let err = evaluate_scores(
            "toy",
            &[0.7, 0.3, 0.2],
            &[true, false, true],
            &[ObjObjPos, ObjObjNeg, ObjBgNeg],
            0.5,
            &opts,
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "scorer toy: pair 2 is of kind obj-bg- but labelled a match"
        );
    }
}
