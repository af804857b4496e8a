//! Random forests of our own CART trees ([`super::tree`]) that give a match probability or
//! a regressed score.
//!
//! A forest is a list of trees, each grown on its own bootstrap sample with its own feature
//! draws from its own seed; every seed is drawn from the forest's seed before any tree
//! grows, so the result does not depend on the number of threads. The class forest's score
//! is the fraction of trees whose leaf holds more matches than non-matches (their vote);
//! the score forest's is the mean of the trees' leaf values (the regressed 0/1 label).
//! Grown until their leaves are pure (the default), both give the same number; a leaf stays
//! impure only when its rows share every feature's bin but not their label, which leaves
//! the two apart there. (scikit-learn's `predict_proba` averages leaf shares, as our score
//! forest does; the class forest's votes are the paper's classifier output.)

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::features::Table;
use super::tree::{self, Binned, Growth, Tree};
use crate::{Error, Result};
/// The forest hyper-parameters (scikit-learn's names in brackets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForestParams {
    /// Number of trees (`n_estimators`).
    pub n_trees: usize,
    /// Deepest a tree may grow; `None` grows until leaves are pure (`max_depth`).
    pub max_depth: Option<u16>,
    /// Fewest training rows in a leaf (`min_samples_leaf`).
    pub min_samples_leaf: usize,
    /// Features tried at each split; `None` means the square root of the feature count,
    /// for both classifier and regressor (`max_features="sqrt"`).
    pub max_features: Option<usize>,
}

/// Default number of trees: scikit-learn's default.
pub const DEFAULT_TREES: usize = 100;

impl Default for ForestParams {
    fn default() -> Self {
        ForestParams {
            n_trees: DEFAULT_TREES,
            max_depth: None,
            min_samples_leaf: 1,
            max_features: None,
        }
    }
}

impl ForestParams {
    /// Checks the ranges; `dim` is the number of features.
    pub fn validate(&self, dim: usize) -> Result<()> {
        if self.n_trees == 0 || self.n_trees > u16::MAX as usize {
            return Err(Error::Config(format!(
                "number of trees {} must be between 1 and {}",
                self.n_trees,
                u16::MAX
            )));
        }
        if self.max_depth == Some(0) {
            return Err(Error::Config(
                "forest max depth 0 gives no tree; use at least 1".into(),
            ));
        }
        if self.min_samples_leaf == 0 {
            return Err(Error::Config(
                "min samples per leaf must be at least 1".into(),
            ));
        }
        if let Some(m) = self.max_features {
            if m == 0 || m > dim {
                return Err(Error::Config(format!(
                    "max features {m} must be between 1 and the feature count {dim}"
                )));
            }
        }
        Ok(())
    }

    /// Features tried at each split.
    fn mtry(&self, dim: usize) -> usize {
        self.max_features
            .unwrap_or_else(|| ((dim as f64).sqrt().floor() as usize).max(1))
    }
}

/// One seed a tree, all drawn from `seed` before training starts.
fn tree_seeds(seed: u64, n: usize) -> Vec<u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.next_u64()).collect()
}

/// The trees of either forest and the width of the rows they were grown on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Trees {
    trees: Vec<Tree>,
    dim: usize,
}

impl Trees {
    fn fit(table: &Table, params: &ForestParams, seed: u64) -> Result<Trees> {
        params.validate(table.dim)?;
        if table.rows() == 0 {
            return Err(Error::Dataset(
                "a forest needs at least one training row".into(),
            ));
        }
        let data = Binned::new(table, tree::MAX_BINS)?;
        let growth = Growth {
            max_depth: params.max_depth,
            min_samples_leaf: params.min_samples_leaf,
            mtry: params.mtry(table.dim),
            bootstrap: true,
        };
        let trees = tree::grow(&data, &growth, &tree_seeds(seed, params.n_trees));
        Ok(Trees {
            trees,
            dim: table.dim,
        })
    }

    /// `reduce(leaf values of one row, in tree order)` for every row of `x` (row-major).
    fn map_rows(
        &self,
        x: &[f32],
        reduce: impl Fn(&mut dyn Iterator<Item = f32>) -> f32 + Sync,
    ) -> Result<Vec<f32>> {
        if self.dim == 0 || !x.len().is_multiple_of(self.dim) {
            return Err(Error::Config(format!(
                "{} feature values are not whole rows of {}",
                x.len(),
                self.dim
            )));
        }
        Ok(x.par_chunks_exact(self.dim)
            .map(|row| reduce(&mut self.trees.iter().map(|t| t.predict(row))))
            .collect())
    }

    fn check(&self) -> std::result::Result<(), String> {
        if self.trees.is_empty() {
            return Err("the forest has no trees".into());
        }
        for (i, t) in self.trees.iter().enumerate() {
            t.check(self.dim).map_err(|e| format!("tree {i}: {e}"))?;
        }
        Ok(())
    }
}

/// A forest classifier; its score is the fraction of trees voting "match".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassForest(Trees);

/// A forest regressor of the 0/1 label; its score is the mean of the trees' outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreForest(Trees);

impl ClassForest {
    /// Trains on `table` (labels 0/1).
    pub fn fit(table: &Table, params: &ForestParams, seed: u64) -> Result<ClassForest> {
        Trees::fit(table, params, seed).map(ClassForest)
    }

    /// Match probability of each row of `x` (row-major, [`ClassForest::features`] wide).
    pub fn predict(&self, x: &[f32]) -> Result<Vec<f32>> {
        let n = self.0.trees.len().max(1) as f32;
        // A leaf of share exactly 1/2 votes "no match" (scikit-learn's `predict` takes the
        // first class on such a tie).
        self.0
            .map_rows(x, |leaves| leaves.filter(|&v| v > 0.5).count() as f32 / n)
    }

    /// Number of trees.
    pub fn len(&self) -> usize {
        self.0.trees.len()
    }

    /// Features a row the forest was fitted on.
    pub fn features(&self) -> usize {
        self.0.dim
    }

    /// True for a forest without trees (never made by [`ClassForest::fit`]).
    pub fn is_empty(&self) -> bool {
        self.0.trees.is_empty()
    }

    /// Checks a deserialised forest: trees present, every branch in range.
    pub fn check(&self) -> std::result::Result<(), String> {
        self.0.check()
    }
}

impl ScoreForest {
    /// Points the root's left branch back at the root (a corrupt model), for tests of the
    /// loader's checks.
    #[cfg(test)]
    pub(crate) fn corrupt_first_branch_for_tests(&mut self) {
        if let Some(t) = self.0.trees.first_mut() {
            t.corrupt_first_branch_for_tests();
        }
    }

    /// Trains on `table`, regressing the 0/1 label.
    pub fn fit(table: &Table, params: &ForestParams, seed: u64) -> Result<ScoreForest> {
        Trees::fit(table, params, seed).map(ScoreForest)
    }

    /// Regressed score of each row of `x`: the mean over trees, summed in tree order.
    pub fn predict(&self, x: &[f32]) -> Result<Vec<f32>> {
        let n = self.0.trees.len().max(1) as f64;
        self.0
            .map_rows(x, |leaves| (leaves.map(f64::from).sum::<f64>() / n) as f32)
    }

    /// Number of trees.
    pub fn len(&self) -> usize {
        self.0.trees.len()
    }

    /// Features a row the forest was fitted on.
    pub fn features(&self) -> usize {
        self.0.dim
    }

    /// True for a forest without trees (never made by [`ScoreForest::fit`]).
    pub fn is_empty(&self) -> bool {
        self.0.trees.is_empty()
    }

    /// Checks a deserialised forest: trees present, every branch in range.
    pub fn check(&self) -> std::result::Result<(), String> {
        self.0.check()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two features; the label is 1 exactly when the first exceeds 0.5.
    fn threshold_table(n: usize) -> Table {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..n {
            let a = (i as f32 * 0.618_034) % 1.0;
            let b = (i as f32 * 0.414_214) % 1.0;
            x.extend([a, b]);
            y.push(u32::from(a > 0.5));
        }
        Table { x, y, dim: 2 }
    }

    fn small() -> ForestParams {
        ForestParams {
            n_trees: 9,
            ..ForestParams::default()
        }
    }

    #[test]
    fn classifier_learns_a_threshold() {
        let table = threshold_table(200);
        let forest = ClassForest::fit(&table, &small(), 7).unwrap();
        assert_eq!(forest.len(), 9);
        // Far from the boundary every tree agrees: probability 0 or 1 (votes / 9).
        let x = vec![0.9, 0.3, 0.1, 0.3];
        let p = forest.predict(&x).unwrap();
        assert_eq!(p, vec![1.0, 0.0]);
    }

    #[test]
    fn regressor_learns_a_threshold_and_is_seeded() {
        let table = threshold_table(200);
        let forest = ScoreForest::fit(&table, &small(), 7).unwrap();
        let x = vec![0.9, 0.3, 0.1, 0.3];
        let s = forest.predict(&x).unwrap();
        assert!(s[0] > 0.9 && s[1] < 0.1, "{s:?}");
        let again = ScoreForest::fit(&table, &small(), 7).unwrap();
        assert_eq!(again.predict(&x).unwrap(), s);
    }

    #[test]
    fn bad_params_are_refused() {
        let mut p = small();
        p.n_trees = 0;
        assert!(p.validate(2).is_err());
        let mut p = small();
        p.max_features = Some(3);
        assert!(p.validate(2).is_err());
    }
}
