//! The learned baselines' input: both patches shrunk by box averaging and concatenated.
//!
//! A pair (A, B) becomes `[down(A), down(B)]`, each `down` a `side x side` grid of the mean
//! grey value of a `(96/side) x (96/side)` block, scaled to [0, 1] like the networks' input.
//! Box averaging (not sampling every k-th pixel) keeps the speckle from aliasing, and it is
//! exactly `patches.reshape(P, s, k, s, k).mean((2, 4)) / 255` in NumPy, so the
//! scikit-learn comparison (`bench/learned_vs_sklearn.py`) sees the same numbers.

use serde::{Deserialize, Serialize};

use crate::pairs::PairSet;
use crate::{Error, Patch, Result, PATCH_SIZE};

/// The default side of a downsampled patch: 24x24, so a pair has 2 x 576 = 1152 features.
pub const DEFAULT_SIDE: usize = 24;

/// Largest value of a `u8` pixel, the divisor that maps grey values to [0, 1].
const MAX_GREY: f32 = 255.0;

/// How pairs become feature vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeatureParams {
    /// Side of each downsampled patch; must divide 96 (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 96).
    pub side: usize,
}

impl Default for FeatureParams {
    fn default() -> Self {
        FeatureParams { side: DEFAULT_SIDE }
    }
}

impl FeatureParams {
    /// Checks that `side` divides the patch size, so every block has the same pixels.
    pub fn validate(&self) -> Result<()> {
        if self.side == 0 || !PATCH_SIZE.is_multiple_of(self.side) {
            return Err(Error::Config(format!(
                "feature side {} must be a positive divisor of {PATCH_SIZE} (e.g. 12, 24, 32, 48)",
                self.side
            )));
        }
        Ok(())
    }

    /// Features per pair: two downsampled patches.
    pub fn dim(&self) -> usize {
        2 * self.side * self.side
    }

    /// Appends the features of the pair (a, b) to `out`.
    pub fn push_pair(&self, a: &Patch, b: &Patch, out: &mut Vec<f32>) {
        self.push_patch(a, out);
        self.push_patch(b, out);
    }

    fn push_patch(&self, patch: &Patch, out: &mut Vec<f32>) {
        let block = PATCH_SIZE / self.side;
        let scale = 1.0 / ((block * block) as f32 * MAX_GREY);
        let pixels = patch.pixels();
        for by in 0..self.side {
            for bx in 0..self.side {
                // Integer sum first: exact, so the mean does not depend on summation order.
                let mut sum = 0u32;
                for y in by * block..(by + 1) * block {
                    let row =
                        &pixels[y * PATCH_SIZE + bx * block..y * PATCH_SIZE + (bx + 1) * block];
                    sum += row.iter().map(|&p| p as u32).sum::<u32>();
                }
                out.push(sum as f32 * scale);
            }
        }
    }

    /// Row-major features of many pairs, one row a pair.
    pub fn batch(&self, pairs: &[(&Patch, &Patch)]) -> Vec<f32> {
        let mut out = Vec::with_capacity(pairs.len() * self.dim());
        for (a, b) in pairs {
            self.push_pair(a, b, &mut out);
        }
        out
    }
}

/// A training matrix: row-major features and 0/1 labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// `rows * dim` values, row-major.
    pub x: Vec<f32>,
    /// 1 for a match, 0 for a non-match.
    pub y: Vec<u32>,
    /// Features per row.
    pub dim: usize,
}

impl Table {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.y.len()
    }

    /// Refuses a label other than 0 or 1, naming `what` (the model) and the row.
    pub fn check_labels(&self, what: &str) -> Result<()> {
        match self.y.iter().position(|&v| v > 1) {
            Some(i) => Err(Error::Dataset(format!(
                "{what}: training row {i} has label {}, not 0 or 1",
                self.y[i]
            ))),
            None => Ok(()),
        }
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.x[i * self.dim..(i + 1) * self.dim]
    }

    /// The rows at `indices`, in that order.
    pub fn select(&self, indices: &[usize]) -> Table {
        let mut x = Vec::with_capacity(indices.len() * self.dim);
        let mut y = Vec::with_capacity(indices.len());
        for &i in indices {
            x.extend_from_slice(self.row(i));
            y.push(self.y[i]);
        }
        Table {
            x,
            y,
            dim: self.dim,
        }
    }

    /// The pairs of `set` as rows; with `swap`, each pair (A, B) also as (B, A) right after
    /// it, the protocol's swap augmentation (the features are not symmetric in A and B).
    pub fn from_pairs(set: &PairSet, features: &FeatureParams, swap: bool) -> Result<Table> {
        let all: Vec<usize> = (0..set.len()).collect();
        Table::from_indices(set, &all, features, swap)
    }

    /// Like [`Table::from_pairs`], for the pairs at `indices` only, in that order.
    pub fn from_indices(
        set: &PairSet,
        indices: &[usize],
        features: &FeatureParams,
        swap: bool,
    ) -> Result<Table> {
        set.validate()?;
        if let Some(&bad) = indices.iter().find(|&&i| i >= set.len()) {
            return Err(Error::Dataset(format!(
                "pair {bad} asked for, but the set has {} pairs",
                set.len()
            )));
        }
        let copies = if swap { 2 } else { 1 };
        let mut x = Vec::with_capacity(indices.len() * copies * features.dim());
        let mut y = Vec::with_capacity(indices.len() * copies);
        for &i in indices {
            let (a, b) = set.patches_of(i);
            let label = u32::from(set.pairs[i].label);
            features.push_pair(a, b, &mut x);
            y.push(label);
            if swap {
                features.push_pair(b, a, &mut x);
                y.push(label);
            }
        }
        Ok(Table {
            x,
            y,
            dim: features.dim(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patch_with(f: impl Fn(usize, usize) -> u8) -> Patch {
        let mut px = Vec::with_capacity(PATCH_SIZE * PATCH_SIZE);
        for y in 0..PATCH_SIZE {
            for x in 0..PATCH_SIZE {
                px.push(f(x, y));
            }
        }
        Patch::from_pixels(px).unwrap()
    }

    #[test]
    fn side_must_divide_96() {
        assert!(FeatureParams { side: 24 }.validate().is_ok());
        assert!(FeatureParams { side: 0 }.validate().is_err());
        assert!(FeatureParams { side: 25 }.validate().is_err());
    }

    #[test]
    fn block_means_are_scaled_to_unit_range() {
        // Side 2: four 48x48 blocks. Left half 255, right half 0: block means 1, 0, 1, 0.
        let a = patch_with(|x, _| if x < 48 { 255 } else { 0 });
        // Top half 102, bottom 0: 102 / 255 = 0.4 for both top blocks.
        let b = patch_with(|_, y| if y < 48 { 102 } else { 0 });
        let f = FeatureParams { side: 2 };
        let mut out = Vec::new();
        f.push_pair(&a, &b, &mut out);
        let expected = [1.0, 0.0, 1.0, 0.0, 0.4, 0.4, 0.0, 0.0];
        assert_eq!(out.len(), f.dim());
        for (got, want) in out.iter().zip(expected) {
            assert!((got - want).abs() < 1e-6, "{out:?}");
        }
    }

    #[test]
    fn mixed_block_is_the_mean() {
        // Side 48: 2x2 blocks. Pixel (0,0) 200, the other three of the first block 0:
        // mean 200 / 4 = 50, / 255 = 0.19608.
        let a = patch_with(|x, y| if x == 0 && y == 0 { 200 } else { 0 });
        let f = FeatureParams { side: 48 };
        let rows = f.batch(&[(&a, &a)]);
        assert!((rows[0] - 50.0 / 255.0).abs() < 1e-6);
        assert_eq!(rows[1], 0.0);
        assert_eq!(rows.len(), 2 * 48 * 48);
    }
}
