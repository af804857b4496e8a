//! Sequential minimal optimisation for RBF kernel machines, after libsvm (Chang and Lin,
//! 2011): the dual problem
//!
//! ```text
//! min_a  1/2 a^T Q a + p^T a   subject to   y^T a = 0,  0 <= a_t <= C,
//! Q_st = y_s y_t K(x_s, x_t),  K(u, v) = exp(-gamma |u - v|^2),
//! ```
//!
//! solved two variables at a time, the pair chosen by second-order working-set selection
//! (Fan, Chen and Lin, 2005), stopping when the maximal violation `m(a) - M(a)` falls below
//! the tolerance: libsvm's solver (which scikit-learn runs), without its shrinking
//! heuristic (scikit-learn's default shrinks; the optimum is the same). The C-SVC has
//! one variable a row (`y` the class as +1/-1, `p = -1`); the epsilon-SVR has two a row,
//! `a_t` and `a*_t` (`y` +1 and -1, `p = epsilon -+ z_t`), sharing the row's kernel values.
//!
//! Why our own: smartcore's solver copied every row into a fresh vector for each kernel
//! value and cached in a hash map, six times scikit-learn's CPU time on 1,200 rows
//! (BENCHMARKS.md). Here kernel rows are `f32` squared distances computed straight from the
//! features (no `|u|^2 + |v|^2 - 2 u.v` cancellation), kept whole when the whole matrix fits
//! the cache budget (computed once, in parallel tiles) and otherwise cached a row at a time,
//! least recently used first out. `f32` kernel values (libsvm keeps `f64`) lose the
//! curvature `2 - 2 K` of two near-duplicate rows (below about 6e-8 it becomes libsvm's
//! guard [`TAU`]); on the real data both solvers gave the same AUC on the same rows.

use rayon::prelude::*;

use crate::distance::squared_l2;

use crate::{Error, Result};

/// Most bytes of kernel values kept (the whole matrix up to about 16,000 rows).
pub const CACHE_BYTES: usize = 1 << 30;

/// libsvm's guard for a non-positive curvature along the chosen pair.
const TAU: f64 = 1e-12;

/// The RBF kernel value of two rows.
fn rbf(gamma: f32, a: &[f32], b: &[f32]) -> f32 {
    (-gamma * squared_l2(a, b)).exp()
}

/// `K_ss + K_tt - 2 K_st` for the RBF kernel (`K_ss = 1`) given `K_st`, or libsvm's [`TAU`]
/// where that is not positive: the curvature of the objective along a pair of variables.
fn curvature(k_st: f64) -> f64 {
    let quad = 2.0 - 2.0 * k_st;
    if quad <= 0.0 {
        TAU
    } else {
        quad
    }
}

/// The kernel rows of the training rows, whole or cached.
struct Kernel<'a> {
    x: &'a [f32],
    dim: usize,
    n: usize,
    gamma: f32,
    /// `slot_of[i]`: where row `i` sits in `store`, or `u32::MAX`.
    slot_of: Vec<u32>,
    /// `row_in[s]`: the row in slot `s`, and when it was last used.
    row_in: Vec<(u32, u64)>,
    store: Vec<f32>,
    clock: u64,
    /// Rows computed (for the record: a measure of the solver's work).
    computed: usize,
}

impl<'a> Kernel<'a> {
    fn new(x: &'a [f32], dim: usize, gamma: f32, budget: usize) -> Kernel<'a> {
        let n = x.len() / dim;
        let slots = (budget / (n.max(1) * 4)).clamp(2, n.max(2));
        let mut k = Kernel {
            x,
            dim,
            n,
            gamma,
            slot_of: vec![u32::MAX; n],
            row_in: Vec::with_capacity(slots),
            store: Vec::new(),
            clock: 0,
            computed: 0,
        };
        if slots >= n {
            // The whole matrix, computed once in tiles of TILE rows: each training row is
            // read once a tile and used TILE times, where row by row it would be read once
            // a row (n times the whole table through memory).
            const TILE: usize = 64;
            k.store = vec![0f32; n * n];
            k.store
                .par_chunks_mut(n * TILE)
                .enumerate()
                .for_each(|(tile, out)| {
                    let first = tile * TILE;
                    let count = out.len() / n;
                    for t in 0..n {
                        let xt = &x[t * dim..(t + 1) * dim];
                        for r in 0..count {
                            let i = first + r;
                            out[r * n + t] = rbf(gamma, &x[i * dim..(i + 1) * dim], xt);
                        }
                    }
                });
            for i in 0..n {
                k.slot_of[i] = i as u32;
                k.row_in.push((i as u32, 0));
            }
            k.computed = n;
        } else {
            k.store = vec![0f32; slots * n];
        }
        k
    }

    /// Row `i` of the kernel matrix, `n` values, computing it if it is not held.
    fn row(&mut self, i: usize) -> &[f32] {
        self.clock += 1;
        let n = self.n;
        let slot = match self.slot_of[i] {
            u32::MAX => {
                let capacity = self.store.len() / n;
                let slot = if self.row_in.len() < capacity {
                    self.row_in.push((i as u32, 0));
                    self.row_in.len() - 1
                } else {
                    // Least recently used out; a scan of the slots costs far less than the
                    // row that replaces it (n distances of dim features).
                    let mut s = 0;
                    for (k, &(_, used)) in self.row_in.iter().enumerate() {
                        if used < self.row_in[s].1 {
                            s = k;
                        }
                    }
                    let old = self.row_in[s].0 as usize;
                    self.slot_of[old] = u32::MAX;
                    self.row_in[s].0 = i as u32;
                    s
                };
                let (x, dim, gamma) = (self.x, self.dim, self.gamma);
                let out = &mut self.store[slot * n..(slot + 1) * n];
                // Parallel over blocks of the row: one row is n distances of dim features.
                let xi = &x[i * dim..(i + 1) * dim];
                out.par_chunks_mut(512).enumerate().for_each(|(b, part)| {
                    for (k, v) in part.iter_mut().enumerate() {
                        let t = b * 512 + k;
                        *v = rbf(gamma, xi, &x[t * dim..(t + 1) * dim]);
                    }
                });
                self.slot_of[i] = slot as u32;
                self.computed += 1;
                slot
            }
            s => s as usize,
        };
        self.row_in[slot].1 = self.clock;
        &self.store[slot * n..(slot + 1) * n]
    }
}

/// The dual problem over `len` variables; variable `v` uses training row `v % rows`.
pub struct Problem<'a> {
    /// Training rows, row-major.
    pub x: &'a [f32],
    pub dim: usize,
    /// +1 or -1 per variable.
    pub y: Vec<i8>,
    /// The linear term `p` per variable.
    pub p: Vec<f64>,
    /// The upper bound of every variable.
    pub c: f64,
    pub gamma: f64,
    /// Stop when the maximal violation is below this (libsvm's `eps`, scikit-learn's `tol`).
    pub tol: f64,
}

/// What the solver found.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The optimal variables.
    pub alpha: Vec<f64>,
    /// The decision function's offset: `f(x) = sum_v y_v a_v K(x_v, x) - rho`.
    pub rho: f64,
    /// Iterations (pairs updated) and kernel rows computed.
    pub iterations: usize,
    pub kernel_rows: usize,
}

/// Solves `problem` by SMO. Fails when it has not converged after `max(10^7, 100 len)`
/// iterations (libsvm's limit, where it only warns).
pub fn solve(problem: &Problem<'_>) -> Result<Solution> {
    let Problem {
        x,
        dim,
        ref y,
        ref p,
        c,
        gamma,
        tol,
    } = *problem;
    let len = y.len();
    if dim == 0 || x.is_empty() || !x.len().is_multiple_of(dim) || p.len() != len {
        return Err(Error::Config(format!(
            "SMO problem: {} values of {dim} features for {len} variables",
            x.len()
        )));
    }
    let rows = x.len() / dim;
    if len % rows != 0 {
        return Err(Error::Config(format!(
            "SMO problem: {len} variables over {rows} rows"
        )));
    }
    let mut kernel = Kernel::new(x, dim, gamma as f32, CACHE_BYTES);
    let mut alpha = vec![0f64; len];
    // The gradient Q a + p, at a = 0.
    let mut g = p.clone();
    let up = |a: f64, y: i8| if y > 0 { a < c } else { a > 0.0 };
    let low = |a: f64, y: i8| if y > 0 { a > 0.0 } else { a < c };
    let max_iter = (100 * len).max(10_000_000);
    let mut iterations = 0;
    let mut ki: Vec<f32> = vec![0f32; rows];
    loop {
        // i: the most violating variable that can move up (libsvm's select_working_set).
        let mut gmax = f64::NEG_INFINITY;
        let mut i = usize::MAX;
        for t in 0..len {
            if up(alpha[t], y[t]) {
                let v = -f64::from(y[t]) * g[t];
                if v >= gmax {
                    gmax = v;
                    i = t;
                }
            }
        }
        if i == usize::MAX {
            break;
        }
        ki.copy_from_slice(kernel.row(i % rows));
        let yi = f64::from(y[i]);
        // j: the second variable, by the largest decrease of the objective.
        let mut gmax2 = f64::NEG_INFINITY;
        let mut j = usize::MAX;
        let mut best = f64::INFINITY;
        for t in 0..len {
            if !low(alpha[t], y[t]) {
                continue;
            }
            let yt = f64::from(y[t]);
            let v = yt * g[t];
            gmax2 = gmax2.max(v);
            let grad_diff = gmax + v;
            if grad_diff > 0.0 {
                let quad = curvature(f64::from(ki[t % rows]));
                let obj = -(grad_diff * grad_diff) / quad;
                if obj <= best {
                    best = obj;
                    j = t;
                }
            }
        }
        if gmax + gmax2 < tol || j == usize::MAX {
            break;
        }
        iterations += 1;
        if iterations > max_iter {
            return Err(Error::Scorer {
                scorer: "smo".into(),
                message: format!(
                    "no convergence after {max_iter} iterations (violation {:.3e}, tolerance \
                     {tol}); raise the tolerance or lower C",
                    gmax + gmax2
                ),
            });
        }
        let yj = f64::from(y[j]);
        let kij = f64::from(ki[j % rows]);
        let (old_i, old_j) = (alpha[i], alpha[j]);
        let (mut ai, mut aj) = (old_i, old_j);
        // libsvm's K_ii + K_jj + 2 Q_ij (signs differ, Q_ij = -K_ij) and K_ii + K_jj - 2 Q_ij
        // (signs agree, Q_ij = K_ij) are the same curvature.
        let quad = curvature(kij);
        if y[i] != y[j] {
            let delta = (-g[i] - g[j]) / quad;
            let diff = ai - aj;
            ai += delta;
            aj += delta;
            if diff > 0.0 {
                if aj < 0.0 {
                    aj = 0.0;
                    ai = diff;
                }
            } else if ai < 0.0 {
                ai = 0.0;
                aj = -diff;
            }
            // Both bounds are C, so libsvm's `diff > C_i - C_j` is `diff > 0`.
            if diff > 0.0 {
                if ai > c {
                    ai = c;
                    aj = c - diff;
                }
            } else if aj > c {
                aj = c;
                ai = c + diff;
            }
        } else {
            let delta = (g[i] - g[j]) / quad;
            let sum = ai + aj;
            ai -= delta;
            aj += delta;
            if sum > c {
                if ai > c {
                    ai = c;
                    aj = sum - c;
                }
            } else if aj < 0.0 {
                aj = 0.0;
                ai = sum;
            }
            if sum > c {
                if aj > c {
                    aj = c;
                    ai = sum - c;
                }
            } else if ai < 0.0 {
                ai = 0.0;
                aj = sum;
            }
        }
        alpha[i] = ai;
        alpha[j] = aj;
        let (di, dj) = (ai - old_i, aj - old_j);
        let kj = kernel.row(j % rows);
        // G_t += Q_ti da_i + Q_tj da_j, with Q_ts = y_t y_s K_ts.
        for t in 0..len {
            let r = t % rows;
            let yt = f64::from(y[t]);
            g[t] += yt * (yi * f64::from(ki[r]) * di + yj * f64::from(kj[r]) * dj);
        }
    }
    // rho: the mean of y_t G_t over free variables, else the middle of the feasible range.
    let (mut ub, mut lb) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut free, mut free_sum) = (0usize, 0f64);
    for t in 0..len {
        let yg = f64::from(y[t]) * g[t];
        if alpha[t] >= c {
            if y[t] < 0 {
                ub = ub.min(yg);
            } else {
                lb = lb.max(yg);
            }
        } else if alpha[t] <= 0.0 {
            if y[t] > 0 {
                ub = ub.min(yg);
            } else {
                lb = lb.max(yg);
            }
        } else {
            free += 1;
            free_sum += yg;
        }
    }
    let rho = if free > 0 {
        free_sum / free as f64
    } else {
        (ub + lb) / 2.0
    };
    Ok(Solution {
        alpha,
        rho,
        iterations,
        kernel_rows: kernel.computed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn svc(x: &[f32], dim: usize, y: &[i8], c: f64, gamma: f64) -> Solution {
        solve(&Problem {
            x,
            dim,
            y: y.to_vec(),
            p: vec![-1.0; y.len()],
            c,
            gamma,
            tol: 1e-6,
        })
        .unwrap()
    }

    #[test]
    fn two_points_hard_margin() {
        // x = 0 (+1) and x = 1 (-1), gamma 1: K_12 = e^-1. With C large both alphas are
        // 1 / (1 - K_12) = 1.582, rho 0, and the decision at each point is exactly +-1.
        let s = svc(&[0.0, 1.0], 1, &[1, -1], 10.0, 1.0);
        let k12 = (-1.0f64).exp();
        let want = 1.0 / (1.0 - k12);
        for a in &s.alpha {
            assert!((a - want).abs() < 1e-4, "{:?}", s.alpha);
        }
        assert!(s.rho.abs() < 1e-6);
    }

    #[test]
    fn two_points_soft_margin_sit_at_c() {
        // C = 1 < 1.582: both alphas at the bound; rho the middle of [-0.368, 0.368] = 0.
        let s = svc(&[0.0, 1.0], 1, &[1, -1], 1.0, 1.0);
        assert_eq!(s.alpha, vec![1.0, 1.0]);
        assert!(s.rho.abs() < 1e-9);
    }

    #[test]
    fn the_cache_gives_the_whole_matrix_rows() {
        // A budget of two rows for four: evictions, same values as the whole matrix.
        let x = [0.0f32, 1.0, 3.0, 0.5];
        let mut small = Kernel::new(&x, 1, 0.5, 2 * 4 * 4);
        let mut whole = Kernel::new(&x, 1, 0.5, CACHE_BYTES);
        for i in [0, 1, 2, 3, 0, 2, 1, 3] {
            assert_eq!(small.row(i).to_vec(), whole.row(i).to_vec());
        }
        assert!(small.computed > 4 && whole.computed == 4);
        // exp(-0.5 (0 - 3)^2) = exp(-4.5).
        assert!((whole.row(0)[2] - (-4.5f32).exp()).abs() < 1e-7);
    }
}
