//! An exponential moving average of a network's weights during training (Polyak averaging),
//! bias-corrected as Adam corrects its moments.
//!
//! Why: on split D one training run is a draw (issue 13): the weights after the last step
//! are one point of a noisy walk, and which point generalises to unseen classes varies from
//! seed to seed. Averaging the weights over the last few hundred steps lands nearer the
//! centre of the region the walk explores, the flat minima that weight averaging for domain
//! generalisation (SWA, SWAD) is about. Training itself is unchanged: the optimiser steps
//! the raw weights; validation, the kept epoch and the published `model.bpk` use the average.
//!
//! The average is kept as plain `f32` vectors, one a float parameter in the module's visiting
//! order (fixed by the architecture), so that updating it is a fused multiply-add a weight
//! and nothing of it enters the autodiff graph.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::prelude::*;

use crate::model::MatchNet;
use crate::{Error, Result};

/// How much of the average survives update number `updates_before + 1`: the bias-corrected
/// exponential average with decay `decay` (`m_t = decay m_(t-1) + (1 - decay) w_t` from
/// `m_0 = 0`, divided by `1 - decay^t`) as a running mean, `1 - (1 - decay) / (1 - decay^t)`.
/// 0 at the first update (the average is the weights), `decay / (1 + decay)` at the second
/// (about one half), and `decay` once `decay^t` is small: so the early steps count as in a plain mean of every step so far,
/// and after about `1 / (1 - decay)` steps the average spans the last `1 / (1 - decay)` or so.
pub fn step_decay(decay: f64, updates_before: u64) -> f64 {
    let t = updates_before.saturating_add(1);
    // Past i32::MAX updates the power stays decay^i32::MAX: below 1e-9 for any decay up to
    // 1 - 1e-8, so the step's decay is `decay` to nine digits there.
    let power = decay.powi(i32::try_from(t).unwrap_or(i32::MAX));
    1.0 - (1.0 - decay) / (1.0 - power)
}

/// The running average of one network's float parameters.
#[derive(Debug, Clone)]
pub struct WeightAverage {
    decay: f64,
    /// Updates folded in so far (the first one sets the average to the weights).
    updates: u64,
    values: Vec<Vec<f32>>,
}

impl WeightAverage {
    /// An empty average with the given decay; checked by [`check_decay`].
    pub fn new(decay: f64) -> Result<WeightAverage> {
        check_decay(decay)?;
        Ok(WeightAverage {
            decay,
            updates: 0,
            values: Vec::new(),
        })
    }

    /// An average resumed from saved averaged weights after `updates` updates.
    pub fn resumed(decay: f64, averaged: &MatchNet, updates: u64) -> Result<WeightAverage> {
        let mut average = WeightAverage::new(decay)?;
        average.values = collect(averaged);
        average.updates = updates;
        Ok(average)
    }

    /// Updates folded in so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Folds the current weights of `model` into the average.
    pub fn update(&mut self, model: &MatchNet) -> Result<()> {
        let current = collect(model);
        if self.updates == 0 || self.values.is_empty() {
            self.values = current;
        } else {
            if current.len() != self.values.len()
                || current
                    .iter()
                    .zip(&self.values)
                    .any(|(c, v)| c.len() != v.len())
            {
                return Err(Error::Config(
                    "the averaged weights do not fit this network's parameters".into(),
                ));
            }
            let d = step_decay(self.decay, self.updates) as f32;
            for (avg, now) in self.values.iter_mut().zip(&current) {
                for (a, &w) in avg.iter_mut().zip(now) {
                    *a = d * *a + (1.0 - d) * w;
                }
            }
        }
        self.updates += 1;
        Ok(())
    }

    /// `model` (same architecture) with the averaged weights in place of its own; `model`
    /// unchanged when nothing has been averaged yet.
    pub fn apply(&self, model: MatchNet) -> Result<MatchNet> {
        if self.values.is_empty() {
            return Ok(model);
        }
        let mut mapper = Replace {
            values: &self.values,
            next: 0,
            misfit: false,
        };
        let model = model.map(&mut mapper);
        if mapper.misfit || mapper.next != self.values.len() {
            return Err(Error::Config(
                "the averaged weights do not fit this network's parameters".into(),
            ));
        }
        Ok(model)
    }
}

/// Decays in (0, 1) are averages; 0 would be the raw weights and 1 the initial ones.
pub fn check_decay(decay: f64) -> Result<()> {
    if decay.is_finite() && decay > 0.0 && decay < 1.0 {
        Ok(())
    } else {
        Err(Error::Config(format!(
            "the weight average's decay must be in (0, 1), got {decay}"
        )))
    }
}

/// Every float parameter of `model`, flattened, in visiting order.
fn collect(model: &MatchNet) -> Vec<Vec<f32>> {
    let mut visitor = Collect { values: Vec::new() };
    model.visit(&mut visitor);
    visitor.values
}

struct Collect {
    values: Vec<Vec<f32>>,
}

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.values
            .push(param.val().into_data().iter::<f32>().collect());
    }
}

struct Replace<'a> {
    values: &'a [Vec<f32>],
    next: usize,
    misfit: bool,
}

impl ModuleMapper for Replace<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(values) = self.values.get(self.next) else {
            self.misfit = true;
            return param;
        };
        self.next += 1;
        param.map(|tensor| {
            let shape = tensor.shape();
            if shape.num_elements() != values.len() {
                self.misfit = true;
                return tensor;
            }
            let device = tensor.device();
            Tensor::from_data(TensorData::new(values.clone(), shape), &device)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Architecture, ModelConfig};

    #[test]
    fn the_decay_is_the_bias_corrected_one() {
        // 1 - (1 - d) / (1 - d^t): decay 0.5 gives 0, 1 - 0.5 / 0.75 = 1/3, 1 - 0.5 / 0.875
        // = 3/7; decay 0.9 at the second update 1 - 0.1 / 0.19 = 9/19.
        assert_eq!(step_decay(0.5, 0), 0.0);
        assert!((step_decay(0.5, 1) - 1.0 / 3.0).abs() < 1e-12);
        assert!((step_decay(0.5, 2) - 3.0 / 7.0).abs() < 1e-12);
        assert!((step_decay(0.9, 1) - 9.0 / 19.0).abs() < 1e-12);
        // Long after the start it is the decay itself.
        assert!((step_decay(0.99, 10_000) - 0.99).abs() < 1e-12);
        assert!((step_decay(0.998, u64::MAX) - 0.998).abs() < 1e-12);
    }

    #[test]
    fn decays_outside_zero_to_one_are_refused() {
        for bad in [0.0, 1.0, -0.5, 1.5, f64::NAN] {
            assert!(WeightAverage::new(bad).is_err(), "{bad}");
        }
        assert!(WeightAverage::new(0.99).is_ok());
    }

    fn net(seed: u64) -> MatchNet {
        let device = Device::flex();
        device.seed(seed);
        ModelConfig::new(Architecture::SiameseDescriptor).init(&device)
    }

    #[test]
    fn the_average_of_three_networks_is_the_hand_computed_mix() {
        let (m1, m2, m3) = (net(1), net(2), net(3));
        let mut average = WeightAverage::new(0.5).unwrap();
        average.update(&m1).unwrap();
        average.update(&m2).unwrap();
        average.update(&m3).unwrap();
        assert_eq!(average.updates(), 3);
        // The bias-corrected average with decay 1/2 weighs the three steps 1/4 : 1/2 : 1,
        // that is 1/7, 2/7 and 4/7 (by the running mean: 3/7 * (1/3 m1 + 2/3 m2) + 4/7 m3).
        let mixed = collect(&average.apply(net(4)).unwrap());
        let (w1, w2, w3) = (collect(&m1), collect(&m2), collect(&m3));
        assert_eq!(mixed.len(), w1.len());
        // (Three different draws, or the mix would be any weighting of one network.)
        assert!(w1 != w2 && w2 != w3);
        for (p, got) in mixed.iter().enumerate() {
            for i in [0, got.len() / 2, got.len() - 1] {
                let want = (w1[p][i] + 2.0 * w2[p][i] + 4.0 * w3[p][i]) / 7.0;
                assert!(
                    (got[i] - want).abs() < 1e-6,
                    "param {p}[{i}]: {} vs {want}",
                    got[i]
                );
            }
        }
    }

    #[test]
    fn an_average_does_not_fit_another_architecture() {
        let mut average = WeightAverage::new(0.5).unwrap();
        average.update(&net(1)).unwrap();
        let device = Device::flex();
        let other = ModelConfig::new(Architecture::TwoChanClass).init(&device);
        assert!(average.apply(other).is_err());
        let other = ModelConfig::new(Architecture::TwoChanClass).init(&device);
        assert!(average.update(&other).is_err());
    }

    #[test]
    fn an_empty_average_leaves_the_network_as_it_is() {
        let m = net(7);
        let before = collect(&m);
        let average = WeightAverage::new(0.5).unwrap();
        assert_eq!(collect(&average.apply(m).unwrap()), before);
    }
}
