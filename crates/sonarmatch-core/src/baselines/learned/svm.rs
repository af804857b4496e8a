//! RBF support vector machines (C-SVC and epsilon-SVR), trained by our SMO solver
//! ([`super::smo`]) and kept as their kernel expansion
//! `f(x) = b + sum_i w_i exp(-gamma |x - s_i|^2)`: the support vectors `s_i`, weights `w_i`
//! and bias `b`, saved and evaluated here.

use super::features::Table;
use super::smo::{self, Problem};
use crate::distance::squared_l2;
use crate::{Error, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Default number of training rows for the kernel machines: 10,000 (5,000 pairs and their
/// swaps), a seeded subset of D's 86,720. The solver's time grows about quadratically with
/// the rows and the kernel matrix of 10,000 rows (400 MB of `f32`) is still held whole;
/// BENCHMARKS.md has the time against scikit-learn's on the same rows.
pub const DEFAULT_SUBSET: usize = 10_000;

/// scikit-learn's defaults for C, epsilon and the stopping tolerance.
const DEFAULT_C: f64 = 1.0;
const DEFAULT_EPSILON: f64 = 0.1;
const DEFAULT_TOL: f64 = 1e-3;

/// Hyper-parameters of both kernel machines (scikit-learn's names in brackets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SvmParams {
    /// Training rows, a seeded random subset of the training table (all when it is smaller).
    pub subset: usize,
    /// Soft-margin penalty (`C`).
    pub c: f64,
    /// RBF width; `None` is scikit-learn's `gamma="scale"`: 1 / (features x variance of
    /// all training values), computed on the training subset.
    pub gamma: Option<f64>,
    /// Width of the SVR's insensitive tube (`epsilon`).
    pub epsilon: f64,
    /// Stopping tolerance (`tol`).
    pub tol: f64,
}

impl Default for SvmParams {
    fn default() -> Self {
        SvmParams {
            subset: DEFAULT_SUBSET,
            c: DEFAULT_C,
            gamma: None,
            epsilon: DEFAULT_EPSILON,
            tol: DEFAULT_TOL,
        }
    }
}

impl SvmParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::Config(format!(
                    "SVM {name} must be positive, got {v}"
                )))
            }
        };
        // Two rows are the fewest with which both classes can appear.
        if self.subset < 2 {
            return Err(Error::Config(format!(
                "SVM training subset {} must be at least 2 rows",
                self.subset
            )));
        }
        positive("C", self.c)?;
        positive("tolerance", self.tol)?;
        if let Some(g) = self.gamma {
            positive("gamma", g)?;
        }
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return Err(Error::Config(format!(
                "SVR epsilon must be zero or positive, got {}",
                self.epsilon
            )));
        }
        Ok(())
    }
}

/// scikit-learn's `gamma="scale"`: 1 / (features x variance of all values of `table`).
/// A constant table (variance 0) gets gamma 1, as scikit-learn does.
pub fn scale_gamma(table: &Table) -> f64 {
    let n = table.x.len() as f64;
    if n == 0.0 {
        return 1.0;
    }
    let mean = table.x.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = table
        .x
        .iter()
        .map(|&v| (v as f64 - mean).powi(2))
        .sum::<f64>()
        / n;
    if var > 0.0 {
        1.0 / (table.dim as f64 * var)
    } else {
        1.0
    }
}

/// An RBF machine as its kernel expansion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KernelExpansion {
    /// Support vectors, row-major, `dim` wide. `f32` is exact: they are training features.
    support: Vec<f32>,
    dim: usize,
    weights: Vec<f64>,
    bias: f64,
    gamma: f64,
}

impl KernelExpansion {
    /// Number of support vectors.
    pub fn support_vectors(&self) -> usize {
        self.weights.len()
    }

    /// Features a row must have.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The RBF width used.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// Checks a deserialised expansion: one weight a support vector, finite values.
    pub fn check(&self) -> std::result::Result<(), String> {
        let whole = self
            .weights
            .len()
            .checked_mul(self.dim)
            .is_some_and(|n| n == self.support.len());
        if self.dim == 0 || !whole {
            return Err(format!(
                "{} support-vector values are not {} vectors of {} features",
                self.support.len(),
                self.weights.len(),
                self.dim
            ));
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0 && self.bias.is_finite()) {
            return Err(format!(
                "gamma {} or bias {} is not a usable number",
                self.gamma, self.bias
            ));
        }
        if let Some(i) = self.weights.iter().position(|w| !w.is_finite()) {
            return Err(format!("weight {i} is {}", self.weights[i]));
        }
        if let Some(i) = self.support.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "support vector {} holds {}",
                i / self.dim,
                self.support[i]
            ));
        }
        Ok(())
    }

    /// The decision value of one row.
    pub fn decision(&self, row: &[f32]) -> f64 {
        let mut f = [self.bias];
        self.add_block(row, &mut f);
        f[0]
    }

    /// Adds the kernel terms to `f`, one value a row of `block` (row-major): support vector
    /// by support vector, so that each is read once for the whole block.
    fn add_block(&self, block: &[f32], f: &mut [f64]) {
        for (sv, &w) in self.support.chunks_exact(self.dim).zip(&self.weights) {
            for (row, out) in block.chunks_exact(self.dim).zip(f.iter_mut()) {
                let d2 = f64::from(squared_l2(sv, row));
                *out += w * (-self.gamma * d2).exp();
            }
        }
    }

    /// Decision values of the rows of `x` (row-major), in blocks of 32 rows. Rows are
    /// independent, so the parallel result equals the serial one.
    pub fn decisions(&self, x: &[f32]) -> Result<Vec<f64>> {
        if self.dim == 0 || !x.len().is_multiple_of(self.dim) {
            return Err(Error::Config(format!(
                "{} feature values are not whole rows of {}",
                x.len(),
                self.dim
            )));
        }
        let blocks: Vec<Vec<f64>> = x
            .par_chunks(32 * self.dim)
            .map(|block| {
                let mut f = vec![self.bias; block.len() / self.dim];
                self.add_block(block, &mut f);
                f
            })
            .collect();
        Ok(blocks.concat())
    }
}

fn gamma_for(table: &Table, params: &SvmParams) -> f64 {
    params.gamma.unwrap_or_else(|| scale_gamma(table))
}

/// The solver's error, named after the method.
fn named(method: crate::method::Method, e: Error) -> Error {
    match e {
        Error::Scorer { message, .. } => Error::Scorer {
            scorer: method.name().into(),
            message,
        },
        e => e,
    }
}

/// The expansion of the rows whose coefficient is not 0.
fn expansion(table: &Table, coef: &[f64], rho: f64, gamma: f64) -> KernelExpansion {
    let mut support = Vec::new();
    let mut weights = Vec::new();
    for (t, &w) in coef.iter().enumerate() {
        if w != 0.0 {
            support.extend_from_slice(table.row(t));
            weights.push(w);
        }
    }
    KernelExpansion {
        support,
        dim: table.dim,
        weights,
        bias: -rho,
        gamma,
    }
}

/// Trains an RBF C-SVC on `table` (labels 0/1; both must occur). Positive decision = match.
pub fn fit_svc(table: &Table, params: &SvmParams) -> Result<KernelExpansion> {
    params.validate()?;
    let method = crate::method::Method::SvmClass;
    table.check_labels(method.name())?;
    let classes = table.y.iter().filter(|&&v| v == 1).count();
    if classes == 0 || classes == table.rows() {
        return Err(Error::Dataset(format!(
            "svm-class needs matches and non-matches in its {} training rows, got {classes} matches",
            table.rows()
        )));
    }
    let gamma = gamma_for(table, params);
    let y: Vec<i8> = table
        .y
        .iter()
        .map(|&v| if v == 1 { 1 } else { -1 })
        .collect();
    let solution = smo::solve(&Problem {
        x: &table.x,
        dim: table.dim,
        p: vec![-1.0; y.len()],
        y: y.clone(),
        c: params.c,
        gamma,
        tol: params.tol,
    })
    .map_err(|e| named(method, e))?;
    let coef: Vec<f64> = solution
        .alpha
        .iter()
        .zip(&y)
        .map(|(&a, &s)| a * f64::from(s))
        .collect();
    Ok(expansion(table, &coef, solution.rho, gamma))
}

/// Trains an RBF epsilon-SVR of the 0/1 label on `table`.
pub fn fit_svr(table: &Table, params: &SvmParams) -> Result<KernelExpansion> {
    params.validate()?;
    let method = crate::method::Method::SvrScore;
    if table.rows() == 0 {
        return Err(Error::Dataset(format!(
            "{}: no training rows",
            method.name()
        )));
    }
    let gamma = gamma_for(table, params);
    let n = table.rows();
    // Variables a_t (sign +1, p = epsilon - z_t) then a*_t (sign -1, p = epsilon + z_t).
    let mut y = vec![1i8; n];
    y.extend(std::iter::repeat_n(-1i8, n));
    let z = table.y.iter().map(|&v| f64::from(v));
    let p: Vec<f64> = z
        .clone()
        .map(|z| params.epsilon - z)
        .chain(z.map(|z| params.epsilon + z))
        .collect();
    let solution = smo::solve(&Problem {
        x: &table.x,
        dim: table.dim,
        y,
        p,
        c: params.c,
        gamma,
        tol: params.tol,
    })
    .map_err(|e| named(method, e))?;
    let coef: Vec<f64> = (0..n)
        .map(|t| solution.alpha[t] - solution.alpha[t + n])
        .collect();
    Ok(expansion(table, &coef, solution.rho, gamma))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two features on a grid; the label is 1 inside the disc of radius 0.3 about (0.5, 0.5).
    fn disc_table() -> Table {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..15 {
            for j in 0..15 {
                let (a, b) = (i as f32 / 14.0, j as f32 / 14.0);
                x.extend([a, b]);
                let r2 = (a - 0.5).powi(2) + (b - 0.5).powi(2);
                y.push(u32::from(r2 < 0.09));
            }
        }
        Table { x, y, dim: 2 }
    }

    fn params() -> SvmParams {
        SvmParams {
            c: 10.0,
            gamma: Some(10.0),
            ..SvmParams::default()
        }
    }

    #[test]
    fn svc_learns_a_disc() {
        let table = disc_table();
        let model = fit_svc(&table, &params()).unwrap();
        assert!(model.support_vectors() > 0 && model.support_vectors() < table.rows());
        let centre = model.decision(&[0.5, 0.5]);
        let corner = model.decision(&[0.0, 0.0]);
        assert!(centre > 0.0 && corner < 0.0, "{centre} {corner}");
        // Every training row on its side of the boundary (C 10, gamma 10 fit the disc).
        let d = model.decisions(&table.x).unwrap();
        let wrong = d
            .iter()
            .zip(&table.y)
            .filter(|(&f, &y)| (f > 0.0) != (y == 1))
            .count();
        assert!(wrong <= 2, "{wrong} of {} wrong", table.rows());
        // Blocked and one-row decisions agree.
        for (i, &f) in d.iter().enumerate() {
            assert!((f - model.decision(table.row(i))).abs() < 1e-9);
        }
    }

    #[test]
    fn two_point_svr_shrinks_into_the_tube() {
        // z = 0 at x = 0, z = 1 at x = 1, epsilon 0.1, gamma 1, C large: the flattest
        // function within the tube has f(0) = 0.1, f(1) = 0.9, by symmetry bias 0.5 and
        // weights -+0.4 / (1 - e^-1) = -+0.6328.
        let t = Table {
            x: vec![0.0, 1.0],
            y: vec![0, 1],
            dim: 1,
        };
        let p = SvmParams {
            c: 100.0,
            gamma: Some(1.0),
            epsilon: 0.1,
            tol: 1e-9,
            ..SvmParams::default()
        };
        let m = fit_svr(&t, &p).unwrap();
        assert!(
            (m.decision(&[0.0]) - 0.1).abs() < 1e-6,
            "{}",
            m.decision(&[0.0])
        );
        assert!((m.decision(&[1.0]) - 0.9).abs() < 1e-6);
        assert!((m.bias - 0.5).abs() < 1e-6);
        let w = 0.4 / (1.0 - (-1.0f64).exp());
        assert!(
            (m.weights[0] + w).abs() < 1e-5 && (m.weights[1] - w).abs() < 1e-5,
            "{:?}",
            m.weights
        );
    }

    #[test]
    fn svr_regresses_the_label() {
        let table = disc_table();
        let model = fit_svr(&table, &params()).unwrap();
        assert!(model.decision(&[0.5, 0.5]) > 0.5);
        assert!(model.decision(&[0.0, 0.0]) < 0.5);
    }

    #[test]
    fn scale_gamma_is_one_over_dim_times_variance() {
        // Values 0, 1, 0, 1: variance 0.25, dim 2: gamma 1 / (2 * 0.25) = 2.
        let t = Table {
            x: vec![0.0, 1.0, 0.0, 1.0],
            y: vec![0, 1],
            dim: 2,
        };
        assert!((scale_gamma(&t) - 2.0).abs() < 1e-12);
        let flat = Table {
            x: vec![0.3; 4],
            y: vec![0, 1],
            dim: 2,
        };
        assert_eq!(scale_gamma(&flat), 1.0);
    }

    #[test]
    fn fewer_rows_than_features_train() {
        // 2 rows of 3 features (smartcore's solver silently used the first 2 features
        // only): the third alone separates them here.
        let t = Table {
            x: vec![0.5, 0.5, 0.0, 0.5, 0.5, 1.0],
            y: vec![0, 1],
            dim: 3,
        };
        let m = fit_svc(&t, &params()).unwrap();
        assert!(m.decision(&[0.5, 0.5, 0.0]) < 0.0 && m.decision(&[0.5, 0.5, 1.0]) > 0.0);
    }

    #[test]
    fn a_corrupt_expansion_is_refused_by_check() {
        let good = KernelExpansion {
            support: vec![0.0, 1.0, 2.0, 3.0],
            dim: 2,
            weights: vec![0.5, -0.5],
            bias: 0.1,
            gamma: 1.0,
        };
        assert!(good.check().is_ok());
        let nan_weight = KernelExpansion {
            weights: vec![0.5, f64::NAN],
            ..good.clone()
        };
        assert!(nan_weight.check().unwrap_err().contains("weight 1"));
        let torn = KernelExpansion {
            support: vec![0.0, 1.0, 2.0],
            ..good.clone()
        };
        assert!(torn.check().unwrap_err().contains("not 2 vectors of 2"));
        let inf_value = KernelExpansion {
            support: vec![0.0, 1.0, f32::INFINITY, 3.0],
            ..good
        };
        assert!(inf_value.check().unwrap_err().contains("support vector 1"));
    }

    #[test]
    fn one_class_is_refused() {
        let t = Table {
            x: vec![0.0, 1.0, 0.5, 0.5],
            y: vec![1, 1],
            dim: 2,
        };
        assert!(fit_svc(&t, &params()).is_err());
    }
}
