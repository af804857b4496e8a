//! Area under the ROC curve, for the validation figure saved with a trained baseline.
//! (A small local helper, used by `sonarmatch baseline train --test`; the evaluation module
//! has the full ROC machinery.)

/// AUC of `scores` against 0/1 `labels`: the probability that a random match scores above a
/// random non-match, ties counting one half (Mann-Whitney U with mid-ranks).
/// `None` when either class is missing.
pub fn auc(scores: &[f32], labels: &[u32]) -> Option<f64> {
    let mut order: Vec<usize> = (0..scores.len().min(labels.len())).collect();
    order.sort_by(|&i, &j| scores[i].total_cmp(&scores[j]));
    let positives = order.iter().filter(|&&i| labels[i] == 1).count() as f64;
    let negatives = order.len() as f64 - positives;
    if positives == 0.0 || negatives == 0.0 {
        return None;
    }
    // Sum of the (1-based, tie-averaged) ranks of the positives.
    let mut rank_sum = 0.0;
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && scores[order[end]] == scores[order[start]] {
            end += 1;
        }
        let mid_rank = (start + 1 + end) as f64 / 2.0;
        let tied_positives = order[start..end]
            .iter()
            .filter(|&&i| labels[i] == 1)
            .count();
        rank_sum += mid_rank * tied_positives as f64;
        start = end;
    }
    Some((rank_sum - positives * (positives + 1.0) / 2.0) / (positives * negatives))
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
