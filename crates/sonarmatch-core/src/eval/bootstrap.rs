//! A seeded bootstrap interval for the AUC.
//!
//! The resampling is stratified: each replicate draws, with replacement, as many matches
//! as the set has from its matches and as many non-matches from its non-matches. So every
//! replicate has both classes (its AUC is always defined) and the class balance the pair
//! generator fixed, which is the variation we want to show: that of the pairs drawn, not
//! of the balance.
//!
//! The scores are sorted once; a replicate is only counts per distinct score, so one costs
//! O(pairs) and a thousand of them on 8,000 pairs take milliseconds.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::roc::{auc_of_counts, TieGroups};
use crate::{Error, Result};

/// Replicates drawn by default: enough for the 2.5% and 97.5% percentiles to be stable
/// to about 0.002 AUC on the paper's test-set sizes.
pub const DEFAULT_RESAMPLES: usize = 1000;
/// The default seed of the resampling.
pub const DEFAULT_SEED: u64 = 2017;
/// Coverage of the interval.
pub const CONFIDENCE: f64 = 0.95;

/// The percentile bootstrap [`CONFIDENCE`] interval `[low, high]` of the AUC of `scores`
/// against `labels`, from `resamples` stratified replicates drawn with `seed`.
pub fn auc_interval(
    scores: &[f32],
    labels: &[bool],
    resamples: usize,
    seed: u64,
) -> Result<[f64; 2]> {
    let groups = TieGroups::new(scores, labels)?;
    interval_of_groups(&groups, labels, resamples, seed)
}

pub(crate) fn interval_of_groups(
    groups: &TieGroups,
    labels: &[bool],
    resamples: usize,
    seed: u64,
) -> Result<[f64; 2]> {
    if resamples == 0 {
        return Err(Error::Config(
            "the AUC interval needs at least 1 bootstrap resample, got 0".into(),
        ));
    }
    let (pos, neg): (Vec<usize>, Vec<usize>) = (0..labels.len()).partition(|&i| labels[i]);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pos_counts = vec![0u64; groups.scores.len()];
    let mut neg_counts = vec![0u64; groups.scores.len()];
    let mut aucs = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        pos_counts.fill(0);
        neg_counts.fill(0);
        for _ in 0..pos.len() {
            pos_counts[groups.group_of[pos[rng.random_range(0..pos.len())]]] += 1;
        }
        for _ in 0..neg.len() {
            neg_counts[groups.group_of[neg[rng.random_range(0..neg.len())]]] += 1;
        }
        aucs.push(auc_of_counts(&pos_counts, &neg_counts));
    }
    aucs.sort_by(f64::total_cmp);
    let tail = (1.0 - CONFIDENCE) / 2.0;
    Ok([percentile(&aucs, tail), percentile(&aucs, 1.0 - tail)])
}

/// The `q`-quantile of ascending `sorted` values, interpolated linearly between the two
/// nearest ranks (NumPy's default method), so that it matches `np.percentile`.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    let Some(&last) = sorted.last() else {
        return f64::NAN;
    };
    let rank = q * (sorted.len() - 1) as f64;
    let below = rank.floor() as usize;
    let Some(&above) = sorted.get(below + 1) else {
        return last;
    };
    sorted[below] + (rank - below as f64) * (above - sorted[below])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_interpolates_like_numpy() {
        // np.percentile([1, 2, 3, 4, 5], 2.5): rank 0.025 * 4 = 0.1, so 1 + 0.1 * (2 - 1).
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert!((percentile(&v, 0.025) - 1.1).abs() < 1e-12);
        // 97.5%: rank 3.9, so 4 + 0.9 * 1 = 4.9.
        assert!((percentile(&v, 0.975) - 4.9).abs() < 1e-12);
        assert_eq!(percentile(&v, 0.5), 3.0);
        assert_eq!(percentile(&[7.0], 0.975), 7.0);
    }

    #[test]
    fn perfect_separation_has_a_point_interval() {
        let scores = [0.9, 0.8, 0.7, 0.3, 0.2, 0.1];
        let labels = [true, true, true, false, false, false];
        // Every replicate keeps three matches above three non-matches: AUC 1.
        assert_eq!(auc_interval(&scores, &labels, 200, 1).unwrap(), [1.0, 1.0]);
    }

    /// Scores of `n` matches and `n` non-matches whose AUC is about 0.76.
    fn noisy_scores(n: usize) -> (Vec<f32>, Vec<bool>) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let labels: Vec<bool> = (0..2 * n).map(|i| i < n).collect();
        let scores = labels
            .iter()
            .map(|&l| rng.random::<f32>() + if l { 0.4 } else { 0.0 })
            .collect();
        (scores, labels)
    }

    #[test]
    fn interval_is_seeded_contains_the_auc_and_has_the_textbook_width() {
        let n = 1000;
        let (scores, labels) = noisy_scores(n);
        let auc = crate::eval::roc::auc(&scores, &labels).unwrap();
        let ci = auc_interval(&scores, &labels, DEFAULT_RESAMPLES, 3).unwrap();
        assert_eq!(
            ci,
            auc_interval(&scores, &labels, DEFAULT_RESAMPLES, 3).unwrap()
        );
        assert_ne!(
            ci,
            auc_interval(&scores, &labels, DEFAULT_RESAMPLES, 4).unwrap()
        );
        assert!(ci[0] < auc && auc < ci[1], "{ci:?} around {auc}");
        // Hanley & McNeil (1982): SE^2 = (A(1-A) + (n-1)(Q1-A^2) + (n-1)(Q2-A^2)) / n^2
        // with Q1 = A/(2-A), Q2 = 2A^2/(1+A), for n matches and n non-matches. A 95%
        // interval is about 2 * 1.96 * SE wide; the bootstrap should agree within 20%.
        let a = auc;
        let (q1, q2) = (a / (2.0 - a), 2.0 * a * a / (1.0 + a));
        let m = (n - 1) as f64;
        let se = ((a * (1.0 - a) + m * (q1 - a * a) + m * (q2 - a * a)) / (n * n) as f64).sqrt();
        let width = ci[1] - ci[0];
        let textbook = 2.0 * 1.96 * se;
        assert!(
            (width / textbook - 1.0).abs() < 0.2,
            "bootstrap width {width}, Hanley-McNeil {textbook}"
        );
    }

    #[test]
    fn zero_resamples_is_an_error() {
        let err = auc_interval(&[0.2, 0.1], &[true, false], 0, 1).unwrap_err();
        assert!(err.to_string().contains("got 0"), "{err}");
    }
}
