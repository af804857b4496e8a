//! CART trees of 0/1 labels on binned features: the trees of both random forests.
//!
//! Why our own trees: smartcore's tree argsorts every feature column of every training row
//! before it grows each tree, which made a forest cost 13.6 times scikit-learn's CPU time
//! (BENCHMARKS.md), so the report could only afford 10 trees. Here every feature is binned
//! once for the whole forest ([`Binned`], at most 256 bins a feature, the thresholds
//! between neighbouring training values); a node's split search is then a histogram over
//! its rows for each feature it tries, or, for a node of few rows, a sort of their bins.
//! A feature with at most 256 distinct training values keeps every threshold scikit-learn
//! could pick; with more (a side-24 feature, a mean of 16 pixels, can take 4,081 values)
//! the thresholds sit at the 256-quantiles of the whole training set, as in LightGBM and
//! scikit-learn's histogram boosting, so a deep node chooses among fewer cuts than
//! scikit-learn's exact search offers it.
//!
//! Two departures from scikit-learn's trees, both kept because the figures in BENCHMARKS.md
//! and the reports were measured with them: a split tries `mtry` features that *vary* in
//! the node (scikit-learn counts constant ones towards `max_features` too, and draws beyond
//! only while every feature seen was constant), so our trees are a little less random; and
//! "constant" means one bin, not one value.
//!
//! One criterion serves both forests: for labels 0/1 the Gini impurity of a node of `n`
//! rows with `p` matches, `n * 2 p/n (1 - p/n)`, and its squared error about the mean,
//! `p (n - p) / n`, differ by the factor 2, so they order every split alike. A tree's leaf
//! holds the share of matches among its (bootstrap-weighted) rows.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::features::Table;
use crate::{Error, Result};

/// Most bins a feature gets: one byte a value.
pub const MAX_BINS: usize = 256;

/// Nodes with fewer rows than this sort their rows' bins instead of filling a histogram of
/// [`MAX_BINS`] bins (a sort of 64 values costs about as much as sweeping 256 bins).
const SORT_BELOW: usize = 64;

/// The training table with every feature cut into bins, column by column.
#[derive(Debug)]
pub struct Binned {
    /// `dim` columns of `rows` bin numbers: feature `f` of row `r` is `codes[f * rows + r]`.
    codes: Vec<u8>,
    /// Per feature, the ascending thresholds: bin `k` holds the values in
    /// `(thresholds[k - 1], thresholds[k]]`, so a value `v` is in bin
    /// `#{t in thresholds : t < v}`, and "bin <= k" is exactly "v <= thresholds[k]".
    thresholds: Vec<Vec<f32>>,
    labels: Vec<u8>,
    rows: usize,
    dim: usize,
}

/// Midway between two neighbouring values `lo < hi`, never rounded up onto `hi` (then `lo`),
/// so that `lo <= t < hi`.
fn midpoint(lo: f32, hi: f32) -> f32 {
    let t = (f64::from(lo) + (f64::from(hi) - f64::from(lo)) / 2.0) as f32;
    if t < hi {
        t
    } else {
        lo
    }
}

/// The thresholds of one feature whose training values are `values`: between every two
/// neighbouring distinct values when there are at most `max_bins` of them, else after the
/// distinct value at which each `1/max_bins` share of the rows is passed.
fn feature_thresholds(mut values: Vec<f32>, max_bins: usize) -> Vec<f32> {
    values.sort_unstable_by(f32::total_cmp);
    let mut distinct: Vec<(f32, usize)> = Vec::new();
    for v in values.iter().copied() {
        match distinct.last_mut() {
            Some((last, count)) if *last == v => *count += 1,
            _ => distinct.push((v, 1)),
        }
    }
    if distinct.len() <= max_bins {
        return distinct
            .windows(2)
            .map(|w| midpoint(w[0].0, w[1].0))
            .collect();
    }
    let n = values.len();
    let mut out = Vec::with_capacity(max_bins - 1);
    let mut seen = 0usize;
    let mut next_cut = 1usize;
    for w in distinct.windows(2) {
        seen += w[0].1;
        // The k-th cut falls after the distinct value where the running count first reaches
        // k n / max_bins; several cuts passed at once give one threshold.
        if seen * max_bins >= next_cut * n {
            out.push(midpoint(w[0].0, w[1].0));
            while seen * max_bins >= next_cut * n {
                next_cut += 1;
            }
            if out.len() == max_bins - 1 {
                break;
            }
        }
    }
    out
}

impl Binned {
    /// Bins every feature of `table` into at most `max_bins` (2 to [`MAX_BINS`]) bins.
    /// Labels must be 0 or 1 and features finite.
    pub fn new(table: &Table, max_bins: usize) -> Result<Binned> {
        if !(2..=MAX_BINS).contains(&max_bins) {
            return Err(Error::Config(format!(
                "a forest's bins a feature {max_bins} must be between 2 and {MAX_BINS}"
            )));
        }
        let (rows, dim) = (table.rows(), table.dim);
        if dim == 0 || table.x.len() != rows * dim {
            return Err(Error::Config(format!(
                "{} feature values are not {rows} rows of {dim}",
                table.x.len()
            )));
        }
        table.check_labels("forest")?;
        if let Some(i) = table.x.iter().position(|v| !v.is_finite()) {
            return Err(Error::Dataset(format!(
                "training row {} feature {} is {}, not a finite number",
                i / dim,
                i % dim,
                table.x[i]
            )));
        }
        let columns: Vec<(Vec<f32>, Vec<u8>)> = (0..dim)
            .into_par_iter()
            .map(|f| {
                let column: Vec<f32> = (0..rows).map(|r| table.x[r * dim + f]).collect();
                let thresholds = feature_thresholds(column.clone(), max_bins);
                let codes = column
                    .iter()
                    .map(|&v| thresholds.partition_point(|&t| t < v) as u8)
                    .collect();
                (thresholds, codes)
            })
            .collect();
        let mut codes = Vec::with_capacity(rows * dim);
        let mut thresholds = Vec::with_capacity(dim);
        for (t, c) in columns {
            thresholds.push(t);
            codes.extend_from_slice(&c);
        }
        Ok(Binned {
            codes,
            thresholds,
            labels: table.y.iter().map(|&y| y as u8).collect(),
            rows,
            dim,
        })
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Features a row.
    pub fn dim(&self) -> usize {
        self.dim
    }

    fn column(&self, f: usize) -> &[u8] {
        &self.codes[f * self.rows..(f + 1) * self.rows]
    }
}

/// How a tree grows (checked by `ForestParams::validate`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Growth {
    /// Deepest a leaf may sit (the root is depth 0); `None` grows until leaves are pure.
    pub max_depth: Option<u16>,
    /// Fewest distinct training rows in a leaf.
    pub min_samples_leaf: usize,
    /// Features tried at each split, among those not constant in the node.
    pub mtry: usize,
    /// Draw a bootstrap sample (rows with replacement, as many as there are) for the tree.
    pub bootstrap: bool,
}

/// `feature` is [`LEAF`] for a leaf.
const LEAF: u32 = u32::MAX;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Node {
    feature: u32,
    /// Rows with `x[feature] <= threshold` go to `left`, the others to `right`.
    threshold: f32,
    left: u32,
    right: u32,
    /// Share of matches among the node's training rows (weighted by bootstrap counts).
    value: f32,
}

/// A fitted tree: its nodes, the root first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tree {
    nodes: Vec<Node>,
}

/// Weighted counts of one candidate side of a split.
#[derive(Debug, Clone, Copy, Default)]
struct Side {
    /// Sum of bootstrap weights.
    weight: u64,
    /// Sum of bootstrap weights of matches.
    matches: u64,
    /// Distinct rows (for `min_samples_leaf`).
    rows: usize,
}

impl Side {
    /// `matches (weight - matches) / weight`: half the side's weighted Gini impurity, or its
    /// squared error about its mean.
    fn impurity(&self) -> f64 {
        if self.weight == 0 {
            return 0.0;
        }
        let (w, m) = (self.weight as f64, self.matches as f64);
        m * (w - m) / w
    }
}

/// The best split found so far in a node.
#[derive(Debug, Clone, Copy)]
struct Split {
    feature: usize,
    bin: u8,
    impurity: f64,
}

/// Scratch space of one tree's growth, reused by every node.
struct Scratch {
    hist_weight: [u64; MAX_BINS],
    hist_matches: [u64; MAX_BINS],
    hist_rows: [u32; MAX_BINS],
    /// (bin, row) of a small node's rows, sorted by bin.
    small: Vec<(u8, u32)>,
    features: Vec<usize>,
    right: Vec<u32>,
}

impl Tree {
    /// Grows one tree on `data`, every random choice from `seed`.
    pub fn fit(data: &Binned, growth: &Growth, seed: u64) -> Tree {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = data.rows;
        let mut weight = vec![0u32; n];
        if growth.bootstrap {
            for _ in 0..n {
                weight[rng.random_range(0..n)] += 1;
            }
        } else {
            weight.fill(1);
        }
        // The rows in the tree, ascending; every node owns a contiguous range of them, kept
        // ascending by stable partitions, so that reading a feature column walks forwards.
        let mut rows: Vec<u32> = (0..n as u32).filter(|&r| weight[r as usize] > 0).collect();
        let mut scratch = Scratch {
            hist_weight: [0; MAX_BINS],
            hist_matches: [0; MAX_BINS],
            hist_rows: [0; MAX_BINS],
            small: Vec::new(),
            features: (0..data.dim).collect(),
            right: Vec::new(),
        };
        let mut nodes = vec![Node {
            feature: LEAF,
            threshold: 0.0,
            left: 0,
            right: 0,
            value: 0.0,
        }];
        // (node, start, end, depth) still to decide.
        let mut todo = vec![(0usize, 0usize, rows.len(), 0u32)];
        while let Some((id, start, end, depth)) = todo.pop() {
            let part = &mut rows[start..end];
            let mut total = Side::default();
            for &r in part.iter() {
                let w = u64::from(weight[r as usize]);
                total.weight += w;
                total.matches += w * u64::from(data.labels[r as usize]);
            }
            total.rows = part.len();
            nodes[id].value = if total.weight == 0 {
                0.0
            } else {
                (total.matches as f64 / total.weight as f64) as f32
            };
            let pure = total.matches == 0 || total.matches == total.weight;
            let deep = growth.max_depth.is_some_and(|d| depth >= u32::from(d));
            if pure || deep || part.len() < 2 * growth.min_samples_leaf {
                continue;
            }
            let Some(split) =
                best_split(data, growth, part, &weight, total, &mut scratch, &mut rng)
            else {
                continue;
            };
            // Stable partition: left rows stay at the front in order, right rows follow.
            let column = data.column(split.feature);
            scratch.right.clear();
            let mut kept = 0;
            for i in 0..part.len() {
                let r = part[i];
                if column[r as usize] <= split.bin {
                    part[kept] = r;
                    kept += 1;
                } else {
                    scratch.right.push(r);
                }
            }
            part[kept..].copy_from_slice(&scratch.right);
            let left = nodes.len();
            for _ in 0..2 {
                nodes.push(Node {
                    feature: LEAF,
                    threshold: 0.0,
                    left: 0,
                    right: 0,
                    value: 0.0,
                });
            }
            nodes[id].feature = split.feature as u32;
            nodes[id].threshold = data.thresholds[split.feature][split.bin as usize];
            nodes[id].left = left as u32;
            nodes[id].right = left as u32 + 1;
            todo.push((left + 1, start + kept, end, depth + 1));
            todo.push((left, start, start + kept, depth + 1));
        }
        Tree { nodes }
    }

    /// The leaf value (share of matches) that `row` falls into.
    pub fn predict(&self, row: &[f32]) -> f32 {
        let mut i = 0usize;
        loop {
            let node = &self.nodes[i];
            if node.feature == LEAF {
                return node.value;
            }
            let v = row.get(node.feature as usize).copied().unwrap_or(f32::NAN);
            // NaN (never in training data) goes right, as every comparison with it is false.
            i = if v <= node.threshold {
                node.left
            } else {
                node.right
            } as usize;
        }
    }

    /// Points the root's left branch back at the root (a loop), for tests of the checks.
    #[cfg(test)]
    pub(crate) fn corrupt_first_branch_for_tests(&mut self) {
        if let Some(root) = self.nodes.first_mut() {
            root.left = 0;
        }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True for a tree without nodes (never made by [`Tree::fit`]).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Checks that every branch points forwards to a node that exists, so that
    /// [`Tree::predict`] ends, that no split names a feature at or past `dim`, and that
    /// thresholds are finite and leaf values shares in [0, 1].
    pub fn check(&self, dim: usize) -> std::result::Result<(), String> {
        if self.nodes.is_empty() {
            return Err("a tree has no nodes".into());
        }
        for (i, node) in self.nodes.iter().enumerate() {
            if node.feature == LEAF {
                if !(0.0..=1.0).contains(&node.value) {
                    return Err(format!(
                        "leaf {i} holds {}, not a share in [0, 1]",
                        node.value
                    ));
                }
                continue;
            }
            if !node.threshold.is_finite() {
                return Err(format!("node {i} splits at {}", node.threshold));
            }
            if node.feature as usize >= dim {
                return Err(format!(
                    "node {i} splits on feature {} of {dim}",
                    node.feature
                ));
            }
            for child in [node.left, node.right] {
                if child as usize <= i || child as usize >= self.nodes.len() {
                    return Err(format!(
                        "node {i} points to node {child} of {}",
                        self.nodes.len()
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The split of the node holding `part` that lowers the impurity most, over `mtry` features
/// drawn at random among those not constant in the node (constant ones are skipped and do
/// not count; see the module's note on scikit-learn); `None` when every feature is constant
/// in the node or no
/// split leaves `min_samples_leaf` rows on both sides.
fn best_split(
    data: &Binned,
    growth: &Growth,
    part: &[u32],
    weight: &[u32],
    total: Side,
    scratch: &mut Scratch,
    rng: &mut ChaCha8Rng,
) -> Option<Split> {
    let mut best: Option<Split> = None;
    let mut tried = 0;
    let dim = scratch.features.len();
    for i in 0..dim {
        if tried >= growth.mtry {
            break;
        }
        // A Fisher-Yates step: the features drawn so far sit at the front.
        let j = rng.random_range(i..dim);
        scratch.features.swap(i, j);
        let f = scratch.features[i];
        let column = data.column(f);
        let mut left = Side::default();
        let mut found_constant = true;
        let consider = |left: &Side, bin: u8, best: &mut Option<Split>| {
            let right = Side {
                weight: total.weight - left.weight,
                matches: total.matches - left.matches,
                rows: total.rows - left.rows,
            };
            if left.rows < growth.min_samples_leaf || right.rows < growth.min_samples_leaf {
                return;
            }
            let impurity = left.impurity() + right.impurity();
            if best.is_none_or(|b| impurity < b.impurity) {
                *best = Some(Split {
                    feature: f,
                    bin,
                    impurity,
                });
            }
        };
        if part.len() < SORT_BELOW {
            scratch.small.clear();
            scratch
                .small
                .extend(part.iter().map(|&r| (column[r as usize], r)));
            scratch.small.sort_unstable();
            let first = scratch.small[0].0;
            let last = scratch.small[scratch.small.len() - 1].0;
            if first != last {
                found_constant = false;
                for k in 0..scratch.small.len() - 1 {
                    let (bin, r) = scratch.small[k];
                    let w = u64::from(weight[r as usize]);
                    left.weight += w;
                    left.matches += w * u64::from(data.labels[r as usize]);
                    left.rows += 1;
                    if scratch.small[k + 1].0 != bin {
                        consider(&left, bin, &mut best);
                    }
                }
            }
        } else {
            scratch.hist_weight.fill(0);
            scratch.hist_matches.fill(0);
            scratch.hist_rows.fill(0);
            for &r in part {
                let b = column[r as usize] as usize;
                let w = u64::from(weight[r as usize]);
                scratch.hist_weight[b] += w;
                scratch.hist_matches[b] += w * u64::from(data.labels[r as usize]);
                scratch.hist_rows[b] += 1;
            }
            // Candidate cuts: after every occupied bin but the last occupied one.
            for b in 0..MAX_BINS {
                if scratch.hist_rows[b] == 0 {
                    continue;
                }
                left.weight += scratch.hist_weight[b];
                left.matches += scratch.hist_matches[b];
                left.rows += scratch.hist_rows[b] as usize;
                if left.rows == total.rows {
                    break;
                }
                found_constant = false;
                consider(&left, b as u8, &mut best);
            }
        }
        if !found_constant {
            tried += 1;
        }
    }
    best
}

/// Grows `n` trees in parallel, tree `i` from `seeds[i]`; the result does not depend on
/// the number of threads.
pub fn grow(data: &Binned, growth: &Growth, seeds: &[u64]) -> Vec<Tree> {
    seeds
        .par_iter()
        .map(|&s| Tree::fit(data, growth, s))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(x: Vec<f32>, y: Vec<u32>, dim: usize) -> Table {
        Table { x, y, dim }
    }

    fn all_rows(mtry: usize) -> Growth {
        Growth {
            max_depth: None,
            min_samples_leaf: 1,
            mtry,
            bootstrap: false,
        }
    }

    #[test]
    fn few_distinct_values_keep_every_midpoint() {
        // Values 0, 1, 1, 3: thresholds between distinct neighbours, 0.5 and 2.
        assert_eq!(
            feature_thresholds(vec![1.0, 3.0, 0.0, 1.0], 256),
            vec![0.5, 2.0]
        );
        // A constant feature has no threshold.
        assert!(feature_thresholds(vec![2.0; 5], 256).is_empty());
    }

    #[test]
    fn many_distinct_values_are_cut_at_quantiles() {
        // 0..8 into 4 bins: a cut after each quarter of the rows, after 1, 3 and 5.
        let v: Vec<f32> = (0..8).map(|i| i as f32).collect();
        assert_eq!(feature_thresholds(v, 4), vec![1.5, 3.5, 5.5]);
    }

    #[test]
    fn midpoint_never_rounds_onto_the_upper_value() {
        let lo = 1.0f32;
        let hi = f32::from_bits(lo.to_bits() + 1);
        let t = midpoint(lo, hi);
        assert!(lo <= t && t < hi);
    }

    #[test]
    fn codes_follow_the_thresholds() {
        let t = table(vec![0.0, 1.0, 1.0, 3.0], vec![0, 1, 1, 0], 1);
        let b = Binned::new(&t, 256).unwrap();
        assert_eq!(b.column(0), &[0, 1, 1, 2]);
    }

    #[test]
    fn a_pure_split_is_found_and_read_back() {
        // Feature 0 is noise, feature 1 decides: label 1 exactly when x1 > 0.5.
        let x = vec![0.3, 0.1, 0.9, 0.2, 0.1, 0.8, 0.7, 0.9, 0.5, 0.4, 0.2, 0.6];
        let y = vec![0, 0, 1, 1, 0, 1];
        let t = table(x, y, 2);
        let b = Binned::new(&t, 256).unwrap();
        let tree = Tree::fit(&b, &all_rows(2), 1);
        // Root splits on feature 1 between 0.4 and 0.6 (both children pure): 3 nodes.
        assert_eq!(tree.len(), 3);
        assert_eq!(tree.nodes[0].feature, 1);
        assert!((tree.nodes[0].threshold - 0.5).abs() < 1e-6);
        assert_eq!(tree.predict(&[0.0, 0.45]), 0.0);
        assert_eq!(tree.predict(&[0.0, 0.55]), 1.0);
        assert!(tree.check(2).is_ok());
        assert!(tree.check(1).is_err());
    }

    #[test]
    fn the_gini_best_cut_wins() {
        // One feature, values 1..6, labels 0 0 1 0 1 1. Cuts (left | right), half Gini
        // p(n-p)/n summed: after 2: 0 + 3*1/4 = 0.75; after 3: 1*2/3 + 1*2/3 = 1.33;
        // after 4: 1*3/4 + 0 = 0.75; after 1: 0 + 3*2/5 = 1.2; after 5: 2*3/5 = 1.2.
        // Ties keep the first found (after 2), as the scan runs left to right.
        let t = table(
            vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            vec![0, 0, 1, 0, 1, 1],
            1,
        );
        let b = Binned::new(&t, 256).unwrap();
        let tree = Tree::fit(&b, &all_rows(1), 1);
        assert!((tree.nodes[0].threshold - 2.5).abs() < 1e-6);
        // Grown until pure: every training row lands on its own label.
        for (v, want) in [(1.0, 0.0), (2.0, 0.0), (3.0, 1.0), (4.0, 0.0), (5.0, 1.0)] {
            assert_eq!(tree.predict(&[v]), want);
        }
    }

    #[test]
    fn histogram_and_sort_paths_agree() {
        // 200 rows (the histogram path at the root) of noisy thresholds on 3 features; the
        // same table scaled down to 40 rows takes the sort path. Both fit the training
        // rows exactly when grown until pure, without bootstrap.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in [200usize, 40] {
            let mut x = Vec::new();
            let mut y = Vec::new();
            for _ in 0..n {
                let r: [f32; 3] = [rng.random(), rng.random(), rng.random()];
                y.push(u32::from(r[0] + 0.3 * r[1] > 0.6));
                x.extend(r);
            }
            let t = table(x, y.clone(), 3);
            let b = Binned::new(&t, 256).unwrap();
            let tree = Tree::fit(&b, &all_rows(3), 9);
            for (i, &label) in y.iter().enumerate() {
                assert_eq!(tree.predict(t.row(i)), label as f32, "n {n} row {i}");
            }
        }
    }

    #[test]
    fn min_samples_leaf_and_depth_stop_growth() {
        let t = table(
            vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            vec![0, 1, 0, 1, 0, 1],
            1,
        );
        let b = Binned::new(&t, 256).unwrap();
        let stump = Tree::fit(
            &b,
            &Growth {
                max_depth: Some(1),
                ..all_rows(1)
            },
            1,
        );
        assert_eq!(stump.len(), 3);
        let wide = Tree::fit(
            &b,
            &Growth {
                min_samples_leaf: 3,
                ..all_rows(1)
            },
            1,
        );
        // Only the cut after 3 leaves 3 rows a side: leaves of shares 1/3 and 2/3.
        assert_eq!(wide.len(), 3);
        assert!((wide.predict(&[1.0]) - 1.0 / 3.0).abs() < 1e-6);
        assert!((wide.predict(&[6.0]) - 2.0 / 3.0).abs() < 1e-6);
    }

    #[test]
    fn bad_tables_are_refused() {
        assert!(Binned::new(&table(vec![1.0, 2.0], vec![0, 2], 1), 256).is_err());
        assert!(Binned::new(&table(vec![1.0, f32::NAN], vec![0, 1], 1), 256).is_err());
        assert!(Binned::new(&table(vec![1.0, 2.0], vec![0, 1], 1), 1).is_err());
    }
}
