//! Evaluation of any scorer on any pair set: ROC, AUC (exact with ties), FPR95, accuracy
//! per pair kind and a bootstrap interval ([`metrics`]), the same by object class and
//! ordered pairing of classes ([`by_class`]), ROC figures ([`plot`]), and the
//! paper's tables with its figures beside ours ([`paper`], [`report`]).
//!
//! ```no_run
//! # fn demo(scorer: &dyn sonarmatch_core::Scorer) -> sonarmatch_core::Result<()> {
//! use sonarmatch_core::{eval, pairs::format};
//! let pairs = format::read("d/test.pairs".as_ref())?;
//! let e = eval::evaluate(scorer, &pairs, &eval::EvalOptions::default(), &sonarmatch_core::progress::Silent)?;
//! println!("AUC {:.3} [{:.3}, {:.3}]", e.auc, e.auc_ci[0], e.auc_ci[1]);
//! eval::plot::roc_figure(&[(e.scorer.as_str(), &e.roc)], "Test D", "roc.png".as_ref())?;
//! # Ok(()) }
//! ```

pub mod bootstrap;
pub mod by_class;
pub mod metrics;
pub mod paper;
#[cfg(feature = "plot")]
pub mod plot;
#[cfg(feature = "plot")]
pub mod report;
pub mod roc;
pub mod scores_csv;

#[cfg(test)]
#[rustfmt::skip]
mod sklearn_reference;

pub use metrics::{evaluate_scores, Evaluation};
pub use roc::{auc, fpr95, roc_curve, RocCurve};

use crate::pairs::{PairKind, PairSet};
use crate::progress::Reporter;
use crate::{Error, Result, Scorer};

/// Pairs handed to [`Scorer::score_batch`] at a time when no other size is asked for:
/// big enough for a network to batch well, small enough to show progress.
pub const DEFAULT_BATCH_SIZE: usize = 256;

/// How an evaluation is run.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOptions {
    /// Bootstrap replicates for the AUC interval (at least 1).
    pub bootstrap_resamples: usize,
    /// Seed of the bootstrap.
    pub seed: u64,
    /// Pairs scored per call of [`Scorer::score_batch`] (at least 1).
    pub batch_size: usize,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            bootstrap_resamples: bootstrap::DEFAULT_RESAMPLES,
            seed: bootstrap::DEFAULT_SEED,
            batch_size: DEFAULT_BATCH_SIZE,
        }
    }
}

/// Scores every pair of `pairs` with `scorer` (in batches, with a progress bar) and
/// returns the scores in pair order. Fails on the first scorer error, naming the batch.
pub fn score_pairs(
    scorer: &dyn Scorer,
    pairs: &PairSet,
    opts: &EvalOptions,
    reporter: &dyn Reporter,
) -> Result<Vec<f32>> {
    if opts.batch_size == 0 {
        return Err(Error::Config(
            "evaluation batch size must be at least 1, got 0".into(),
        ));
    }
    pairs.validate()?;
    let name = scorer.name();
    let bar = reporter.progress(&name, pairs.len() as u64);
    let mut scores = Vec::with_capacity(pairs.len());
    for start in (0..pairs.len()).step_by(opts.batch_size) {
        let end = (start + opts.batch_size).min(pairs.len());
        let batch: Vec<_> = (start..end).map(|i| pairs.patches_of(i)).collect();
        let got = scorer.score_batch(&batch)?;
        if got.len() != batch.len() {
            return Err(Error::Scorer {
                scorer: name,
                message: format!(
                    "returned {} scores for the {} pairs {start}..{end}",
                    got.len(),
                    batch.len()
                ),
            });
        }
        scores.extend(got);
        bar.inc(batch.len() as u64);
    }
    drop(bar);
    Ok(scores)
}

/// Evaluates `scorer` on every pair of `pairs` at the scorer's own threshold.
pub fn evaluate(
    scorer: &dyn Scorer,
    pairs: &PairSet,
    opts: &EvalOptions,
    reporter: &dyn Reporter,
) -> Result<Evaluation> {
    let scores = score_pairs(scorer, pairs, opts, reporter)?;
    evaluate_scored(&scorer.name(), &scores, pairs, scorer.threshold(), opts)
}

/// [`evaluate`], and the same scores' figures by class ([`by_class::by_class`]).
///
/// # Errors
/// As [`evaluate`].
pub fn evaluate_by_class(
    scorer: &dyn Scorer,
    pairs: &PairSet,
    opts: &EvalOptions,
    reporter: &dyn Reporter,
) -> Result<(Evaluation, by_class::ByClass)> {
    let scores = score_pairs(scorer, pairs, opts, reporter)?;
    evaluate_scored_by_class(&scorer.name(), &scores, pairs, scorer.threshold(), opts)
}

/// [`evaluate_by_class`] of scores made already ([`score_pairs`] of the scorer named
/// `name`, whose threshold is `threshold`): the same figures, without scoring again.
///
/// # Errors
/// `scores` not one score a pair of `pairs`, and as [`evaluate_scores`].
pub fn evaluate_scored_by_class(
    name: &str,
    scores: &[f32],
    pairs: &PairSet,
    threshold: f32,
    opts: &EvalOptions,
) -> Result<(Evaluation, by_class::ByClass)> {
    let e = evaluate_scored(name, scores, pairs, threshold, opts)?;
    let classes = by_class::by_class(pairs, scores, threshold)?;
    Ok((e, classes))
}

/// The evaluation of `scores`, made by the scorer named `name` (threshold `threshold`) of
/// `pairs` in pair order: [`evaluate_scores`] with the pairs' labels and kinds.
fn evaluate_scored(
    name: &str,
    scores: &[f32],
    pairs: &PairSet,
    threshold: f32,
    opts: &EvalOptions,
) -> Result<Evaluation> {
    if scores.len() != pairs.len() {
        return Err(Error::Scorer {
            scorer: name.to_string(),
            message: format!("{} scores for {} pairs", scores.len(), pairs.len()),
        });
    }
    let labels: Vec<bool> = pairs.pairs.iter().map(|p| p.label).collect();
    let kinds: Vec<PairKind> = pairs.pairs.iter().map(|p| p.kind).collect();
    evaluate_scores(name, scores, &labels, &kinds, threshold, opts)
}

#[cfg(test)]
pub(crate) mod test_support {
    //! A tiny scorer and pair set for the evaluation tests.

    use crate::pairs::{Pair, PairKind, PairSet, PatchInfo};
    use crate::{Patch, Result, Scorer, PATCH_PIXELS};

    /// Scores a pair by how alike the two patches' mean brightness is: 1 - |mean a - mean b|.
    pub struct BrightnessScorer;

    fn mean(p: &Patch) -> f32 {
        p.pixels().iter().map(|&v| v as f32).sum::<f32>() / (PATCH_PIXELS as f32 * 255.0)
    }

    impl Scorer for BrightnessScorer {
        fn name(&self) -> String {
            "brightness".into()
        }
        fn score(&self, a: &Patch, b: &Patch) -> Result<f32> {
            Ok(1.0 - (mean(a) - mean(b)).abs())
        }
    }

    /// Patches of constant grey `levels`, and pairs `(a, b, label, kind)` between them.
    pub fn pair_set(levels: &[u8], pairs: &[(u32, u32, bool, PairKind)]) -> PairSet {
        let patches: Vec<Patch> = levels
            .iter()
            .map(|&v| Patch::from_pixels(vec![v; PATCH_PIXELS]).unwrap())
            .collect();
        let patch_info = levels
            .iter()
            .map(|_| PatchInfo {
                source: "test".into(),
                class: None,
                bbox: None,
                box_index: None,
            })
            .collect();
        PairSet {
            patches,
            patch_info,
            pairs: pairs
                .iter()
                .map(|&(a, b, label, kind)| Pair { a, b, label, kind })
                .collect(),
            meta: serde_json::Value::Null,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;
    use crate::progress::Silent;
    use PairKind::*;

    #[test]
    fn evaluates_a_scorer_through_batches() {
        // Grey levels 0, 51, 255 (means 0, 0.2, 1).
        // pair      means     score = 1 - |diff|  label  decided (> 0.5)
        // (0, 1)    0, 0.2    0.8                 +      match     right
        // (1, 1)    0.2, 0.2  1.0                 +      match     right
        // (0, 2)    0, 1      0.0                 -      non-match right
        // (1, 2)    0.2, 1    0.2                 -      non-match right
        // (0, 0)    0, 0      1.0                 -      match     wrong (obj-obj-)
        // Positives 0.8 and 1.0 against negatives 0.0, 0.2, 1.0:
        // 0.8 beats 2 of 3; 1.0 beats 2 and ties 1 (2.5): AUC = 4.5 / 6 = 0.75.
        let set = pair_set(
            &[0, 51, 255],
            &[
                (0, 1, true, ObjObjPos),
                (1, 1, true, ObjObjPos),
                (0, 2, false, ObjBgNeg),
                (1, 2, false, ObjBgNeg),
                (0, 0, false, ObjObjNeg),
            ],
        );
        // A batch of 2 makes the last batch short, which must not lose a pair.
        let opts = EvalOptions {
            batch_size: 2,
            ..EvalOptions::default()
        };
        let e = evaluate(&BrightnessScorer, &set, &opts, &Silent).unwrap();
        assert_eq!(e.scorer, "brightness");
        assert_eq!(e.pairs, 5);
        assert!((e.auc - 0.75).abs() < 1e-6, "{}", e.auc);
        assert!((e.accuracy - 0.8).abs() < 1e-12);
        assert_eq!(e.kind_accuracy(ObjObjNeg), Some(0.0));
        assert_eq!(e.kind_accuracy(ObjObjPos), Some(1.0));
        let whole = evaluate(&BrightnessScorer, &set, &EvalOptions::default(), &Silent).unwrap();
        assert_eq!(whole, e);

        // The same scores given rather than scored: the same figures, by class too.
        let scores = score_pairs(&BrightnessScorer, &set, &opts, &Silent).unwrap();
        assert_eq!(scores.len(), 5);
        assert!((scores[3] - 0.2).abs() < 1e-6);
        let (given, classes) =
            evaluate_scored_by_class("brightness", &scores, &set, 0.5, &opts).unwrap();
        assert_eq!(given, e);
        let (_, scored) = evaluate_by_class(&BrightnessScorer, &set, &opts, &Silent).unwrap();
        assert_eq!(classes, scored);
        // One score short: refused, naming the scorer and both counts.
        let err = evaluate_scored_by_class("brightness", &scores[..4], &set, 0.5, &opts)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("brightness") && err.contains("4 scores for 5 pairs"),
            "{err}"
        );
    }

    #[test]
    fn zero_batch_size_and_bad_indices_are_errors() {
        let set = pair_set(&[0], &[(0, 1, true, ObjObjPos)]);
        let err = evaluate(&BrightnessScorer, &set, &EvalOptions::default(), &Silent).unwrap_err();
        assert!(err.to_string().contains("refers to patch 1"), "{err}");
        let opts = EvalOptions {
            batch_size: 0,
            ..EvalOptions::default()
        };
        assert!(evaluate(&BrightnessScorer, &set, &opts, &Silent).is_err());
    }
}
