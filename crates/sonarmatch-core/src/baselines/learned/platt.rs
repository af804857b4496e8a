//! Platt scaling: a sigmoid that turns SVM decision values into match probabilities.
//!
//! Our SVC gives decision values only. `P(match | f) = 1 / (1 + exp(A f + B))` is
//! fitted on decision values of rows the SVM did not train on (the validation pairs, or a
//! held-out part of the training pairs), by the Newton method with backtracking of Lin, Lin
//! and Weng, "A note on Platt's probabilistic outputs for support vector machines" (2007),
//! the one libsvm and so scikit-learn use, with Platt's smoothed targets.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

const MAX_ITERATIONS: usize = 100;
/// Smallest step of the line search before giving up.
const MIN_STEP: f64 = 1e-10;
/// Keeps the Hessian positive definite.
const SIGMA: f64 = 1e-12;
/// Convergence: gradient below this.
const EPS: f64 = 1e-5;

/// The fitted sigmoid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Platt {
    pub a: f64,
    pub b: f64,
}

impl Platt {
    /// Probability for decision value `f`, computed without overflow for large |f|.
    pub fn probability(&self, f: f64) -> f64 {
        let z = self.a * f + self.b;
        if z >= 0.0 {
            (-z).exp() / (1.0 + (-z).exp())
        } else {
            1.0 / (1.0 + z.exp())
        }
    }

    /// Fits the sigmoid to decision values and 0/1 labels (both must occur).
    pub fn fit(decisions: &[f64], labels: &[u32]) -> Result<Platt> {
        if decisions.len() != labels.len() {
            return Err(Error::Config(format!(
                "Platt scaling: {} decision values for {} labels",
                decisions.len(),
                labels.len()
            )));
        }
        let prior1 = labels.iter().filter(|&&l| l == 1).count() as f64;
        let prior0 = labels.len() as f64 - prior1;
        if prior1 == 0.0 || prior0 == 0.0 {
            return Err(Error::Dataset(format!(
                "Platt scaling needs matches and non-matches; its {} calibration pairs have {prior1} matches",
                labels.len()
            )));
        }
        // Platt's smoothed targets keep the fit finite on separable data.
        let hi = (prior1 + 1.0) / (prior1 + 2.0);
        let lo = 1.0 / (prior0 + 2.0);
        let t: Vec<f64> = labels
            .iter()
            .map(|&l| if l == 1 { hi } else { lo })
            .collect();
        let mut a = 0.0;
        let mut b = ((prior0 + 1.0) / (prior1 + 1.0)).ln();
        let objective = |a: f64, b: f64| -> f64 {
            decisions
                .iter()
                .zip(&t)
                .map(|(&f, &ti)| {
                    let z = f * a + b;
                    if z >= 0.0 {
                        ti * z + (-z).exp().ln_1p()
                    } else {
                        (ti - 1.0) * z + z.exp().ln_1p()
                    }
                })
                .sum()
        };
        let mut fval = objective(a, b);
        for _ in 0..MAX_ITERATIONS {
            let (mut h11, mut h22, mut h21, mut g1, mut g2) = (SIGMA, SIGMA, 0.0, 0.0, 0.0);
            for (&f, &ti) in decisions.iter().zip(&t) {
                let z = f * a + b;
                let (p, q) = if z >= 0.0 {
                    let e = (-z).exp();
                    (e / (1.0 + e), 1.0 / (1.0 + e))
                } else {
                    let e = z.exp();
                    (1.0 / (1.0 + e), e / (1.0 + e))
                };
                let d2 = p * q;
                h11 += f * f * d2;
                h22 += d2;
                h21 += f * d2;
                let d1 = ti - p;
                g1 += f * d1;
                g2 += d1;
            }
            if g1.abs() < EPS && g2.abs() < EPS {
                break;
            }
            let det = h11 * h22 - h21 * h21;
            let da = -(h22 * g1 - h21 * g2) / det;
            let db = -(-h21 * g1 + h11 * g2) / det;
            let gd = g1 * da + g2 * db;
            let mut step = 1.0;
            while step >= MIN_STEP {
                let (na, nb) = (a + step * da, b + step * db);
                let nf = objective(na, nb);
                if nf < fval + 1e-4 * step * gd {
                    a = na;
                    b = nb;
                    fval = nf;
                    break;
                }
                step /= 2.0;
            }
            if step < MIN_STEP {
                break;
            }
        }
        Ok(Platt { a, b })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probability_is_the_sigmoid() {
        // A = -2, B = 0: P(f = 0) = 1/2; P(f = 1) = 1 / (1 + e^-2) = 0.880797.
        let p = Platt { a: -2.0, b: 0.0 };
        assert!((p.probability(0.0) - 0.5).abs() < 1e-12);
        assert!((p.probability(1.0) - 0.880_797).abs() < 1e-6);
        assert!(p.probability(1e6) <= 1.0 && p.probability(-1e6) >= 0.0);
    }

    #[test]
    fn fit_increases_with_the_decision_value() {
        // Overlapping classes: positives mostly above 0, negatives mostly below.
        let f = [-2.0, -1.5, -1.0, -0.5, 0.3, -0.2, 0.5, 1.0, 1.5, 2.0];
        let y = [0, 0, 0, 0, 0, 1, 1, 1, 1, 1];
        let p = Platt::fit(&f, &y).unwrap();
        assert!(p.a < 0.0, "{p:?}");
        assert!(p.probability(2.0) > 0.8 && p.probability(-2.0) < 0.2);
        // Symmetric data: the midpoint 0 maps close to one half.
        assert!((p.probability(0.0) - 0.5).abs() < 0.1);
    }

    #[test]
    fn one_class_is_refused() {
        assert!(Platt::fit(&[0.0, 1.0], &[1, 1]).is_err());
        assert!(Platt::fit(&[0.0], &[1, 0]).is_err());
    }
}
