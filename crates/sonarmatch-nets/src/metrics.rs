//! The few numbers training needs each epoch: AUC, accuracy, loss from probabilities.
//!
//! [`auc`] is `sonarmatch_core::eval::auc`, with a missing class as `None`.

use sonarmatch_core::pairs::PairKind;

/// Probabilities are clamped this far from 0 and 1 before the logarithm of the loss.
const PROB_EPS: f64 = 1e-7;

/// Area under the ROC curve of `scores` against `labels` (true = match): the probability
/// that a random match scores above a random non-match, ties counting one half
/// (Mann-Whitney U with mid-ranks). `None` when one class is missing.
pub fn auc(scores: &[f32], labels: &[bool]) -> Option<f64> {
    sonarmatch_core::eval::auc(scores, labels).ok()
}

/// Fraction of pairs whose decision `p > 0.5` equals the label
/// (`sonarmatch_core::eval::metrics::accuracy` at 0.5).
pub fn accuracy(probabilities: &[f32], labels: &[bool]) -> f64 {
    sonarmatch_core::eval::metrics::accuracy(probabilities, labels, 0.5)
}

/// Pairs decided right (`p > 0.5` equals the label) and pairs, for each of the paper's
/// three kinds that `kinds` holds, in [`PairKind::ALL`]'s order
/// (`sonarmatch_core::eval::metrics::kind_counts` at 0.5). Shown after every epoch: a kind
/// decided wrong almost every time (a classifier that calls every pair of objects a match)
/// shows there first.
pub fn kind_accuracies(
    probabilities: &[f32],
    labels: &[bool],
    kinds: &[PairKind],
) -> Vec<(PairKind, usize, usize)> {
    sonarmatch_core::eval::metrics::kind_counts(probabilities, labels, kinds, 0.5)
        .into_iter()
        .filter(|&(kind, _)| kind != PairKind::Unknown)
        .map(|(kind, (right, n))| (kind, right, n))
        .collect()
}

/// Two standard errors of the AUC of a ranking that knows nothing, on `labels`: an AUC
/// below 0.5 plus this is within chance. Under that null the Mann-Whitney U gives a standard
/// error of sqrt((n+ + n- + 1) / (12 n+ n-)) (Hanley and McNeil 1982). `None` when one
/// class is missing.
pub fn chance_auc_margin(labels: &[bool]) -> Option<f64> {
    let positives = labels.iter().filter(|&&l| l).count() as f64;
    let negatives = labels.len() as f64 - positives;
    if positives == 0.0 || negatives == 0.0 {
        return None;
    }
    Some(2.0 * ((positives + negatives + 1.0) / (12.0 * positives * negatives)).sqrt())
}

/// Mean binary cross-entropy of match probabilities. For the class networks this equals
/// their two-way softmax cross-entropy, since p(no match) = 1 - p(match).
pub fn log_loss(probabilities: &[f32], labels: &[bool]) -> f64 {
    if labels.is_empty() {
        return 0.0;
    }
    let total: f64 = probabilities
        .iter()
        .zip(labels)
        .map(|(&p, &l)| {
            let p = f64::from(p).clamp(PROB_EPS, 1.0 - PROB_EPS);
            if l {
                -p.ln()
            } else {
                -(1.0 - p).ln()
            }
        })
        .sum();
    total / labels.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accuracy_by_kind_counts_each_kinds_decisions_at_one_half() {
        // 4 matches (scores 0.9, 0.9, 0.4, 0.5: two above 0.5, and 0.5 itself is no
        // match), 3 object pairs of other classes (0.8 wrong, 0.2 and 0.1 right), 2
        // object-background pairs (both right), 1 pair of unknown kind (left out).
        let scores = [0.9f32, 0.9, 0.4, 0.5, 0.8, 0.2, 0.1, 0.3, 0.0, 0.7];
        let labels = [
            true, true, true, true, false, false, false, false, false, true,
        ];
        use PairKind::*;
        let kinds = [
            ObjObjPos, ObjObjPos, ObjObjPos, ObjObjPos, ObjObjNeg, ObjObjNeg, ObjObjNeg, ObjBgNeg,
            ObjBgNeg, Unknown,
        ];
        assert_eq!(
            kind_accuracies(&scores, &labels, &kinds),
            vec![(ObjObjPos, 2, 4), (ObjObjNeg, 2, 3), (ObjBgNeg, 2, 2)]
        );
        // A kind the set lacks is left out, not reported as 0 of 0.
        assert_eq!(
            kind_accuracies(&scores[..4], &labels[..4], &kinds[..4]),
            vec![(ObjObjPos, 2, 4)]
        );
    }

    #[test]
    fn auc_by_hand() {
        // Positives 0.9, 0.4; negatives 0.5, 0.1. Pairs (pos > neg): 0.9>0.5, 0.9>0.1,
        // 0.4>0.1 win, 0.4<0.5 loses: 3 of 4 = 0.75.
        let auc = auc(&[0.9, 0.4, 0.5, 0.1], &[true, true, false, false]).unwrap();
        assert!((auc - 0.75).abs() < 1e-12);
        // A tie between a positive and a negative counts a half: (1 + 0.5) / 2 = 0.75.
        let tied = super::auc(&[0.7, 0.3, 0.3], &[true, true, false]).unwrap();
        assert!((tied - 0.75).abs() < 1e-12);
        assert!(super::auc(&[0.1, 0.2], &[true, true]).is_none());
    }

    #[test]
    fn the_chance_margin_by_hand() {
        // 200 and 200: 2 sqrt(401 / (12 * 200 * 200)) = 2 sqrt(0.000835417) = 0.057807.
        let labels: Vec<bool> = (0..400).map(|i| i % 2 == 0).collect();
        let margin = chance_auc_margin(&labels).unwrap();
        assert!((margin - 0.057807).abs() < 1e-6, "{margin}");
        // 1 and 3: 2 sqrt(5 / 36) = 0.745356.
        let margin = chance_auc_margin(&[true, false, false, false]).unwrap();
        assert!((margin - 0.745356).abs() < 1e-6, "{margin}");
        assert!(chance_auc_margin(&[true, true]).is_none());
        assert!(chance_auc_margin(&[]).is_none());
    }

    #[test]
    fn accuracy_and_loss_by_hand() {
        // 0.8 (match) right, 0.6 (no match) wrong, 0.5 (no match) right since 0.5 is not > 0.5.
        let acc = accuracy(&[0.8, 0.6, 0.5], &[true, false, false]);
        assert!((acc - 2.0 / 3.0).abs() < 1e-12);
        // -(ln 0.8 + ln 0.4) / 2 = (0.22314 + 0.91629) / 2 = 0.56972
        let loss = log_loss(&[0.8, 0.6], &[true, false]);
        assert!((loss - 0.569717).abs() < 1e-5);
    }
}
