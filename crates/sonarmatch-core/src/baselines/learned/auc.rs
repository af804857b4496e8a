//! Area under the ROC curve, for the validation figure saved with a trained baseline.
//! (A small local helper, used by `sonarmatch baseline train --test`; the evaluation module
//! has the full ROC machinery.)

/// AUC of `scores` against 0/1 `labels`: the probability that a random match scores above a
/// random non-match, ties counting one half (Mann-Whitney U with mid-ranks).
/// `None` when either class is missing.
pub fn auc(scores: &[f32], labels: &[u32]) -> Option<f64> {
    if scores.len() != labels.len() {
        return None;
    }
    let labels: Vec<bool> = labels.iter().map(|&l| l == 1).collect();
    crate::eval::auc(scores, &labels).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_cases() {
        assert_eq!(auc(&[0.1, 0.9], &[0, 1]), Some(1.0));
        assert_eq!(auc(&[0.9, 0.1], &[0, 1]), Some(0.0));
        // All tied: one half.
        assert_eq!(auc(&[0.5, 0.5, 0.5], &[0, 1, 1]), Some(0.5));
        // Positives 0.8, 0.4; negatives 0.6, 0.2: pairs won (0.8>0.6, 0.8>0.2, 0.4>0.2) 3 of 4.
        assert_eq!(auc(&[0.8, 0.4, 0.6, 0.2], &[1, 1, 0, 0]), Some(0.75));
        assert_eq!(auc(&[0.8, 0.4], &[1, 1]), None);
    }
}
