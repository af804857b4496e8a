//! RBF support vector machines (smartcore's SVC and SVR), kept as their kernel expansion.
//!
//! A fitted smartcore SVC/SVR holds a borrowed reference to its parameters (the kernel) that
//! serde skips, so a deserialised smartcore model cannot predict. What an RBF machine is,
//! though, is its kernel expansion `f(x) = b + sum_i w_i exp(-gamma |x - s_i|^2)`: we train
//! with smartcore, read the support vectors `s_i`, weights `w_i` and bias `b` out through
//! serde's own view of the fitted model, and save and evaluate that expansion ourselves
//! (checked against smartcore's `decision_function` in the tests).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::svm::svc::{SVCParameters, SVC};
use smartcore::svm::svr::{SVRParameters, SVR};
use smartcore::svm::Kernels;

use super::features::Table;
use crate::{Error, Result};

/// Default number of training rows for the kernel machines. smartcore's solver is far from
/// libsvm's speed (it copies every row into a fresh `Vec<f64>` for each kernel value and keeps
/// its cache in a hash map), and its time grows about quadratically with the rows: 1,200
/// rows of 1,152 features took 59 s of CPU to fit (892 support vectors) on this project's
/// shared 2-core machine, so D's 86,720 rows with swaps would take days. 1,200 rows (600
/// pairs and their swaps) keep each kernel machine near a minute, and are just above the
/// 1,152 features of the default 24x24 side, which smartcore's SVC needs (see [`fit_svc`]).
pub const DEFAULT_SUBSET: usize = 1200;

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

/// The parts of a fitted smartcore SVC/SVR that define its decision function.
#[derive(Deserialize)]
struct FittedParts {
    instances: Option<Vec<Vec<f64>>>,
    w: Option<Vec<f64>>,
    b: Option<f64>,
}

impl KernelExpansion {
    fn from_fitted(what: &str, fitted: serde_json::Value, dim: usize, gamma: f64) -> Result<Self> {
        let fail = |message: String| Error::Scorer {
            scorer: what.to_string(),
            message,
        };
        let parts: FittedParts = serde_json::from_value(fitted).map_err(|e| {
            fail(format!(
                "cannot read the fitted model's support vectors: {e}"
            ))
        })?;
        let (Some(instances), Some(weights)) = (parts.instances, parts.w) else {
            return Err(fail("the fitted model has no support vectors".into()));
        };
        if let Some(bad) = instances.iter().position(|s| s.len() != dim) {
            return Err(fail(format!(
                "support vector {bad} of {} has {} features, expected {dim}",
                instances.len(),
                instances[bad].len()
            )));
        }
        if instances.len() != weights.len() {
            return Err(fail(format!(
                "{} support vectors but {} weights",
                instances.len(),
                weights.len()
            )));
        }
        Ok(KernelExpansion {
            support: instances.iter().flatten().map(|&v| v as f32).collect(),
            dim,
            weights,
            bias: parts.b.unwrap_or(0.0),
            gamma,
        })
    }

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
        if self.dim == 0 || self.support.len() != self.weights.len() * self.dim {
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
        Ok(())
    }

    /// The decision value of one row.
    pub fn decision(&self, row: &[f32]) -> f64 {
        let mut f = self.bias;
        for (sv, w) in self.support.chunks_exact(self.dim).zip(&self.weights) {
            let d2: f64 = sv
                .iter()
                .zip(row)
                .map(|(&s, &x)| {
                    let d = s as f64 - x as f64;
                    d * d
                })
                .sum();
            f += w * (-self.gamma * d2).exp();
        }
        f
    }

    /// Decision values of the rows of `x` (row-major). Rows are independent, so the
    /// parallel result equals the serial one.
    pub fn decisions(&self, x: &[f32]) -> Result<Vec<f64>> {
        if self.dim == 0 || !x.len().is_multiple_of(self.dim) {
            return Err(Error::Config(format!(
                "{} feature values are not whole rows of {}",
                x.len(),
                self.dim
            )));
        }
        Ok(x.par_chunks_exact(self.dim)
            .map(|row| self.decision(row))
            .collect())
    }
}

fn as_f64_matrix(table: &Table) -> Result<DenseMatrix<f64>> {
    let x: Vec<f64> = table.x.iter().map(|&v| v as f64).collect();
    DenseMatrix::new(table.rows(), table.dim, x, false)
        .map_err(|e| Error::Config(format!("SVM feature matrix: {e}")))
}

fn gamma_for(table: &Table, params: &SvmParams) -> f64 {
    params.gamma.unwrap_or_else(|| scale_gamma(table))
}

/// Trains an RBF SVC on `table` (labels 0/1; both must occur). Positive decision = match.
pub fn fit_svc(table: &Table, params: &SvmParams) -> Result<KernelExpansion> {
    params.validate()?;
    let classes = table.y.iter().filter(|&&v| v == 1).count();
    if classes == 0 || classes == table.rows() {
        return Err(Error::Dataset(format!(
            "svm-class needs matches and non-matches in its {} training rows, got {classes} matches",
            table.rows()
        )));
    }
    // smartcore 0.7.0's SVC solver cuts every training row to its first `rows` values
    // (`take(n)` with n the number of samples, svc.rs lines 759 and 800), so with fewer rows
    // than features it would silently train on part of each pair.
    if table.rows() < table.dim {
        return Err(Error::Config(format!(
            "svm-class needs at least as many training rows as features ({} rows, {} features): \
             raise the SVM subset or lower the feature side",
            table.rows(),
            table.dim
        )));
    }
    let gamma = gamma_for(table, params);
    let x = as_f64_matrix(table)?;
    let p = SVCParameters::default()
        .with_c(params.c)
        .with_tol(params.tol)
        .with_kernel(Kernels::rbf().with_gamma(gamma));
    let fitted = SVC::fit(&x, &table.y, &p).map_err(|e| Error::Scorer {
        scorer: crate::method::Method::SvmClass.name().into(),
        message: e.to_string(),
    })?;
    let value = serde_json::to_value(&fitted).map_err(|e| Error::Scorer {
        scorer: crate::method::Method::SvmClass.name().into(),
        message: format!("cannot serialise the fitted model: {e}"),
    })?;
    KernelExpansion::from_fitted(
        crate::method::Method::SvmClass.name(),
        value,
        table.dim,
        gamma,
    )
}

/// Trains an RBF epsilon-SVR of the 0/1 label on `table`.
pub fn fit_svr(table: &Table, params: &SvmParams) -> Result<KernelExpansion> {
    params.validate()?;
    // smartcore 0.7.0's SVR keeps its support vectors cut to the number of training rows,
    // like its SVC (see `fit_svc`): refuse the case rather than fail after fitting.
    if table.rows() < table.dim {
        return Err(Error::Config(format!(
            "svr-score needs at least as many training rows as features ({} rows, {} features): \
             raise the SVM subset or lower the feature side",
            table.rows(),
            table.dim
        )));
    }
    let gamma = gamma_for(table, params);
    let x = as_f64_matrix(table)?;
    let y: Vec<f64> = table.y.iter().map(|&v| v as f64).collect();
    let p = SVRParameters::default()
        .with_c(params.c)
        .with_eps(params.epsilon)
        .with_tol(params.tol)
        .with_kernel(Kernels::rbf().with_gamma(gamma));
    let fitted = SVR::fit(&x, &y, &p).map_err(|e| Error::Scorer {
        scorer: crate::method::Method::SvrScore.name().into(),
        message: e.to_string(),
    })?;
    let value = serde_json::to_value(&fitted).map_err(|e| Error::Scorer {
        scorer: crate::method::Method::SvrScore.name().into(),
        message: format!("cannot serialise the fitted model: {e}"),
    })?;
    KernelExpansion::from_fitted(
        crate::method::Method::SvrScore.name(),
        value,
        table.dim,
        gamma,
    )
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
    fn svc_learns_a_disc_and_matches_smartcore() {
        let table = disc_table();
        let model = fit_svc(&table, &params()).unwrap();
        assert!(model.support_vectors() > 0);
        let centre = model.decision(&[0.5, 0.5]);
        let corner = model.decision(&[0.0, 0.0]);
        assert!(centre > 0.0 && corner < 0.0, "{centre} {corner}");
        // Our expansion gives smartcore's own decision values.
        let p = SVCParameters::default()
            .with_c(10.0)
            .with_tol(DEFAULT_TOL)
            .with_kernel(Kernels::rbf().with_gamma(10.0));
        let x = as_f64_matrix(&table).unwrap();
        let fitted = SVC::fit(&x, &table.y, &p).unwrap();
        let theirs = fitted.decision_function(&x).unwrap();
        let ours = model.decisions(&table.x).unwrap();
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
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
    fn fewer_rows_than_features_is_refused() {
        // 2 rows of 3 features: smartcore would train on the first 2 features only.
        let t = Table {
            x: vec![0.0, 1.0, 0.5, 0.5, 0.2, 0.1],
            y: vec![0, 1],
            dim: 3,
        };
        let e = fit_svc(&t, &params()).unwrap_err().to_string();
        assert!(e.contains("2 rows, 3 features"), "{e}");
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
