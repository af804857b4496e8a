//! Retrieval quality in the HPatches manner, on a descriptor set whose patches carry their
//! class (a pair file's objects and background patches).
//!
//! Every object patch is a query; the gallery is every other patch of the set, background
//! patches included as distractors; a query's positives are the gallery's other objects of
//! its class. Figures: mean average precision (mAP), recall@k (the share of queries with a
//! positive among their k nearest; recall@1 answers the matching question "is the best
//! match an object of the same class", which HPatches scores by mAP instead) and the same
//! per class. Queries whose class has no other
//! object in the set have no positive and are counted, not scored.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::squared_distances;
use crate::descriptors::DescriptorSet;
use crate::{Error, Result};

/// The k of the recall@k figures.
pub const RECALL_AT: [usize; 3] = [1, 5, 10];

/// Retrieval figures of one class or of all queries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RetrievalFigures {
    /// Queries scored (those with at least one positive).
    pub queries: usize,
    /// Mean average precision.
    pub map: f64,
    /// `(k, recall@k)` for each k of [`RECALL_AT`].
    pub recall_at: Vec<(usize, f64)>,
}

/// What [`evaluate`] measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RetrievalReport {
    /// Descriptors in the set (each query searches all the others).
    pub gallery: usize,
    /// Background patches among them (distractors, never queries).
    pub background: usize,
    /// Object patches whose class has no other object in the set: not scored.
    pub queries_without_positive: usize,
    pub overall: RetrievalFigures,
    pub per_class: BTreeMap<String, RetrievalFigures>,
}

/// Average precision of one ranking: `relevant[r]` says whether rank `r` is a positive.
/// The mean, over the positives, of the precision at each positive's rank.
pub fn average_precision(relevant: &[bool]) -> f64 {
    let (mut hits, mut sum) = (0usize, 0.0f64);
    for (rank, &r) in relevant.iter().enumerate() {
        if r {
            hits += 1;
            sum += hits as f64 / (rank + 1) as f64;
        }
    }
    if hits == 0 {
        0.0
    } else {
        sum / hits as f64
    }
}

struct QueryResult {
    class: String,
    ap: f64,
    hit_at: Vec<bool>,
}

fn figures<'a>(results: impl Iterator<Item = &'a QueryResult>) -> RetrievalFigures {
    let (mut n, mut ap, mut hits) = (0usize, 0.0f64, vec![0usize; RECALL_AT.len()]);
    for r in results {
        n += 1;
        ap += r.ap;
        for (h, &hit) in hits.iter_mut().zip(&r.hit_at) {
            *h += usize::from(hit);
        }
    }
    let per = |x: f64| if n == 0 { 0.0 } else { x / n as f64 };
    RetrievalFigures {
        queries: n,
        map: per(ap),
        recall_at: RECALL_AT
            .iter()
            .zip(hits)
            .map(|(&k, h)| (k, per(h as f64)))
            .collect(),
    }
}

/// Exact all-against-all retrieval on `set` (see the module docs). Ties in distance rank
/// negatives before positives (the pessimistic reading), so the figures are deterministic
/// and independent of the file's order.
///
/// # Errors
/// [`Error::Dataset`] when the set holds no object patch with a positive.
pub fn evaluate(set: &DescriptorSet) -> Result<RetrievalReport> {
    set.validate()?;
    let n = set.len();
    let classes: Vec<Option<&str>> = set.patch_info.iter().map(|p| p.class.as_deref()).collect();
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    for c in classes.iter().flatten() {
        *count.entry(c).or_default() += 1;
    }
    let queries: Vec<usize> = (0..n)
        .filter(|&i| classes[i].is_some_and(|c| count[c] > 1))
        .collect();
    let without = classes.iter().flatten().filter(|c| count[*c] == 1).count();
    if queries.is_empty() {
        return Err(Error::Dataset(format!(
            "no query with a positive among {n} descriptors: retrieval needs at least two \
             objects of one class (descriptors of a pair file's patches carry their classes)"
        )));
    }
    let results: Vec<QueryResult> = queries
        .par_iter()
        .map(|&q| {
            let d = squared_distances(&set.vectors, set.model.dim, set.row(q));
            let positive = |i: usize| classes[i] == classes[q];
            let mut order: Vec<usize> = (0..n).filter(|&i| i != q).collect();
            // Ties in distance rank the negatives first: a descriptor that cannot tell
            // patches apart (the zero vector of a patch without keypoints) earns nothing
            // from the order of the file.
            order.sort_by(|&a, &b| {
                d[a].total_cmp(&d[b])
                    .then(positive(a).cmp(&positive(b)))
                    .then(a.cmp(&b))
            });
            let relevant: Vec<bool> = order.iter().map(|&i| positive(i)).collect();
            QueryResult {
                class: classes[q].unwrap_or_default().to_string(),
                ap: average_precision(&relevant),
                hit_at: RECALL_AT
                    .iter()
                    .map(|&k| relevant.iter().take(k).any(|&r| r))
                    .collect(),
            }
        })
        .collect();
    let per_class = count
        .keys()
        .filter(|c| count[*c] > 1)
        .map(|c| {
            (
                c.to_string(),
                figures(results.iter().filter(|r| r.class == *c)),
            )
        })
        .collect();
    Ok(RetrievalReport {
        gallery: n,
        background: classes.iter().filter(|c| c.is_none()).count(),
        queries_without_positive: without,
        overall: figures(results.iter()),
        per_class,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::descriptors::DescriptorModel;
    use crate::pairs::PatchInfo;

    #[test]
    fn average_precision_by_hand() {
        // Positives at ranks 1 and 3: (1/1 + 2/3) / 2 = 0.8333.
        assert!((average_precision(&[true, false, true]) - 5.0 / 6.0).abs() < 1e-12);
        // One positive at rank 2: 1/2.
        assert_eq!(average_precision(&[false, true, false]), 0.5);
        assert_eq!(average_precision(&[false, false]), 0.0);
    }

    fn info(class: Option<&str>) -> PatchInfo {
        PatchInfo::of_class(class)
    }

    #[test]
    fn figures_of_a_small_line_of_points() {
        // One-dimensional descriptors: A at 0 and 1, B at 10 and 12, background at 0.5.
        // Query A@0: ranking bg(0.5), A(1), B(10), B(12): AP 1/2, hit@1 no, hit@5 yes.
        // Query A@1: bg(0.5), A(0), B(10), B(12): the same.
        // Query B@10: B(12), A(1), bg, A(0): AP 1, hit@1 yes. Query B@12: B(10) first: AP 1.
        // mAP (0.5 + 0.5 + 1 + 1) / 4 = 0.75; recall@1 2/4 = 0.5; recall@5 1.
        let set = DescriptorSet {
            model: DescriptorModel {
                name: "t".into(),
                id: "x".into(),
                dim: 1,
            },
            vectors: vec![0.0, 1.0, 10.0, 12.0, 0.5],
            patch_info: vec![
                info(Some("A")),
                info(Some("A")),
                info(Some("B")),
                info(Some("B")),
                info(None),
            ],
            source: serde_json::Value::Null,
        };
        let r = evaluate(&set).unwrap();
        assert_eq!(r.overall.queries, 4);
        assert_eq!(r.background, 1);
        assert!((r.overall.map - 0.75).abs() < 1e-12);
        assert_eq!(r.overall.recall_at, vec![(1, 0.5), (5, 1.0), (10, 1.0)]);
        assert!((r.per_class["A"].map - 0.5).abs() < 1e-12);
        assert_eq!(r.per_class["B"].recall_at[0], (1, 1.0));
    }

    #[test]
    fn ties_rank_negatives_first() {
        // Every descriptor equal: query A@0's ranking is bg, A (the negative first), so
        // AP 1/2 and no hit at 1, whatever the file order.
        let set = DescriptorSet {
            model: DescriptorModel {
                name: "t".into(),
                id: "x".into(),
                dim: 1,
            },
            vectors: vec![0.0, 0.0, 0.0],
            patch_info: vec![info(Some("A")), info(Some("A")), info(None)],
            source: serde_json::Value::Null,
        };
        let r = evaluate(&set).unwrap();
        assert_eq!(r.overall.map, 0.5);
        assert_eq!(r.overall.recall_at[0], (1, 0.0));
    }

    #[test]
    fn a_set_without_positives_is_an_error() {
        let set = DescriptorSet {
            model: DescriptorModel {
                name: "t".into(),
                id: "x".into(),
                dim: 1,
            },
            vectors: vec![0.0, 1.0],
            patch_info: vec![info(Some("A")), info(None)],
            source: serde_json::Value::Null,
        };
        let e = evaluate(&set).unwrap_err().to_string();
        assert!(e.contains("no query with a positive"), "{e}");
    }
}
