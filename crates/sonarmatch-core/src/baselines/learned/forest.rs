//! Random forests (smartcore trees) that give a match probability or a regressed score.
//!
//! smartcore's `RandomForestClassifier` only votes (no `predict_proba`), and its trees are
//! private. So a forest here is a list of one-tree smartcore forests, each with its own seed
//! (its own bootstrap sample and feature draws): exactly a random forest, whose class
//! probability is the fraction of trees that vote "match" (what scikit-learn's
//! `predict_proba` gives too when trees are grown until their leaves are pure). Training the
//! trees one by one also lets them train in parallel; the result does not depend on the
//! number of threads, because every tree's seed is fixed before any is trained.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use smartcore::ensemble::random_forest_classifier::{
    RandomForestClassifier, RandomForestClassifierParameters,
};
use smartcore::ensemble::random_forest_regressor::{
    RandomForestRegressor, RandomForestRegressorParameters,
};
use smartcore::linalg::basic::matrix::DenseMatrix;

use super::features::Table;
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

/// Default number of trees. scikit-learn's default is 100, but a smartcore tree grown on D's
/// 86,720 training rows (with swaps) of 1,152 features costs over 20 s of CPU (measured:
/// 10 trees had taken 3.5 CPU minutes and were not done), so 100 trees would take over half
/// an hour a forest on 2 cores; 10 keep a forest to minutes. `--trees` raises it.
pub const DEFAULT_TREES: usize = 10;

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

/// A smartcore matrix over row-major `f32` features.
pub(crate) type Matrix = DenseMatrix<f32>;

type ClassTree = RandomForestClassifier<f32, u32, Matrix, Vec<u32>>;
type ScoreTree = RandomForestRegressor<f32, f32, Matrix, Vec<f32>>;

/// The rows of `x` (row-major, `dim` wide) as a smartcore matrix.
pub(crate) fn matrix(x: Vec<f32>, dim: usize) -> Result<Matrix> {
    let rows = x.len().checked_div(dim).unwrap_or(0);
    DenseMatrix::new(rows, dim, x, false)
        .map_err(|e| Error::Config(format!("feature matrix {rows}x{dim}: {e}")))
}

fn smartcore_error(what: &str, e: smartcore::error::Failed) -> Error {
    Error::Scorer {
        scorer: what.to_string(),
        message: e.to_string(),
    }
}

/// The feature count smartcore recorded when it fitted `tree` (its `num_features` field,
/// present in both the classifier's trees and the regressor's forest), found through the
/// tree's serde form because smartcore keeps it private. `None` when it is not recorded.
fn recorded_features<T: Serialize>(tree: &T) -> Option<usize> {
    fn find(value: &serde_json::Value) -> Option<u64> {
        match value {
            serde_json::Value::Object(map) => map
                .get("num_features")
                .and_then(serde_json::Value::as_u64)
                .filter(|&n| n > 0)
                .or_else(|| map.values().find_map(find)),
            serde_json::Value::Array(items) => items.iter().find_map(find),
            _ => None,
        }
    }
    let value = serde_json::to_value(tree).ok()?;
    find(&value).and_then(|n| usize::try_from(n).ok())
}

/// One seed a tree, all drawn from `seed` before training starts.
fn tree_seeds(seed: u64, n: usize) -> Vec<u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.next_u64()).collect()
}

/// A forest classifier; its score is the fraction of trees voting "match".
#[derive(Debug, Serialize, Deserialize)]
pub struct ClassForest {
    trees: Vec<ClassTree>,
}

/// A forest regressor of the 0/1 label; its score is the mean of the trees' outputs.
#[derive(Debug, Serialize, Deserialize)]
pub struct ScoreForest {
    trees: Vec<ScoreTree>,
}

impl ClassForest {
    /// Trains on `table` (labels 0/1).
    pub fn fit(table: &Table, params: &ForestParams, seed: u64) -> Result<ClassForest> {
        params.validate(table.dim)?;
        let x = matrix(table.x.clone(), table.dim)?;
        let mtry = params.mtry(table.dim);
        let trees = tree_seeds(seed, params.n_trees)
            .into_par_iter()
            .map(|tree_seed| {
                let p = RandomForestClassifierParameters::default()
                    .with_n_trees(1)
                    .with_min_samples_leaf(params.min_samples_leaf)
                    .with_m(mtry)
                    .with_seed(tree_seed);
                let p = match params.max_depth {
                    Some(d) => p.with_max_depth(d),
                    None => p,
                };
                ClassTree::fit(&x, &table.y, p)
                    .map_err(|e| smartcore_error(crate::method::Method::RfClass.name(), e))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(ClassForest { trees })
    }

    /// Match probability of each row of `x`.
    pub fn predict(&self, x: &Matrix) -> Result<Vec<f32>> {
        let votes = self
            .trees
            .par_iter()
            .map(|t| {
                t.predict(x)
                    .map_err(|e| smartcore_error(crate::method::Method::RfClass.name(), e))
            })
            .collect::<Result<Vec<_>>>()?;
        let rows = smartcore::linalg::basic::arrays::Array::shape(x).0;
        let mut count = vec![0u32; rows];
        for tree_votes in &votes {
            for (c, &v) in count.iter_mut().zip(tree_votes) {
                *c += u32::from(v == 1);
            }
        }
        let n = self.trees.len().max(1) as f32;
        Ok(count.into_iter().map(|c| c as f32 / n).collect())
    }

    /// Number of trees.
    pub fn len(&self) -> usize {
        self.trees.len()
    }

    /// Features a row the forest was fitted on (read from its first tree; all are fitted on
    /// the same table), `None` when the model does not record it.
    pub fn features(&self) -> Option<usize> {
        self.trees.first().and_then(recorded_features)
    }

    /// True for a forest without trees (never made by [`ClassForest::fit`]).
    pub fn is_empty(&self) -> bool {
        self.trees.is_empty()
    }
}

impl ScoreForest {
    /// Trains on `table`, regressing the 0/1 label.
    pub fn fit(table: &Table, params: &ForestParams, seed: u64) -> Result<ScoreForest> {
        params.validate(table.dim)?;
        let x = matrix(table.x.clone(), table.dim)?;
        let y: Vec<f32> = table.y.iter().map(|&v| v as f32).collect();
        let mtry = params.mtry(table.dim);
        let trees = tree_seeds(seed, params.n_trees)
            .into_par_iter()
            .map(|tree_seed| {
                let p = RandomForestRegressorParameters::default()
                    .with_n_trees(1)
                    .with_min_samples_leaf(params.min_samples_leaf)
                    .with_m(mtry)
                    .with_seed(tree_seed);
                let p = match params.max_depth {
                    Some(d) => p.with_max_depth(d),
                    None => p,
                };
                ScoreTree::fit(&x, &y, p)
                    .map_err(|e| smartcore_error(crate::method::Method::RfScore.name(), e))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(ScoreForest { trees })
    }

    /// Regressed score of each row of `x`: the mean over trees, summed in tree order.
    pub fn predict(&self, x: &Matrix) -> Result<Vec<f32>> {
        let outputs = self
            .trees
            .par_iter()
            .map(|t| {
                t.predict(x)
                    .map_err(|e| smartcore_error(crate::method::Method::RfScore.name(), e))
            })
            .collect::<Result<Vec<_>>>()?;
        let rows = smartcore::linalg::basic::arrays::Array::shape(x).0;
        let mut sum = vec![0f64; rows];
        for tree_out in &outputs {
            for (s, &v) in sum.iter_mut().zip(tree_out) {
                *s += v as f64;
            }
        }
        let n = self.trees.len().max(1) as f64;
        Ok(sum.into_iter().map(|s| (s / n) as f32).collect())
    }

    /// Number of trees.
    pub fn len(&self) -> usize {
        self.trees.len()
    }

    /// Features a row the forest was fitted on (read from its first tree; all are fitted on
    /// the same table), `None` when the model does not record it.
    pub fn features(&self) -> Option<usize> {
        self.trees.first().and_then(recorded_features)
    }

    /// True for a forest without trees (never made by [`ScoreForest::fit`]).
    pub fn is_empty(&self) -> bool {
        self.trees.is_empty()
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
        let x = matrix(vec![0.9, 0.3, 0.1, 0.3], 2).unwrap();
        let p = forest.predict(&x).unwrap();
        assert_eq!(p, vec![1.0, 0.0]);
    }

    #[test]
    fn regressor_learns_a_threshold_and_is_seeded() {
        let table = threshold_table(200);
        let forest = ScoreForest::fit(&table, &small(), 7).unwrap();
        let x = matrix(vec![0.9, 0.3, 0.1, 0.3], 2).unwrap();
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
