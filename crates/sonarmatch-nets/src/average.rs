//! An exponential moving average of a network's weights during training (Polyak averaging;
//! as TensorFlow's `ExponentialMovingAverage` with `num_updates`).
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

/// How far each step's weights move the average: the decay of step `t` (0-based count of
/// the updates before it) is `min(decay, (1 + t) / (10 + t))`, so that the first steps,
/// far from any minimum, are forgotten quickly whatever `decay` is.
pub fn step_decay(decay: f64, updates_before: u64) -> f64 {
    let t = updates_before as f64;
    decay.min((1.0 + t) / (10.0 + t))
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
    fn the_decay_warms_up_from_small_to_the_given_one() {
        // (1 + t) / (10 + t): 0.1, 2/11, 0.25, ... until it reaches `decay`.
        assert!((step_decay(0.999, 0) - 0.1).abs() < 1e-12);
        assert!((step_decay(0.999, 1) - 2.0 / 11.0).abs() < 1e-12);
        assert!((step_decay(0.999, 2) - 0.25).abs() < 1e-12);
        assert!((step_decay(0.2, 2) - 0.2).abs() < 1e-12);
        assert!((step_decay(0.99, 10_000) - 0.99).abs() < 1e-12);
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
        let mut average = WeightAverage::new(0.1).unwrap();
        average.update(&m1).unwrap();
        average.update(&m2).unwrap();
        average.update(&m3).unwrap();
        assert_eq!(average.updates(), 3);
        // Step 1 sets the average to m1; steps 2 and 3 decay by min(0.1, 2/11) and
        // min(0.1, 3/12), both 0.1: 0.1 * (0.1 * m1 + 0.9 * m2) + 0.9 * m3.
        let mixed = collect(&average.apply(net(4)).unwrap());
        let (w1, w2, w3) = (collect(&m1), collect(&m2), collect(&m3));
        assert_eq!(mixed.len(), w1.len());
        // (Three different draws, or the mix would be any weighting of one network.)
        assert!(w1 != w2 && w2 != w3);
        for (p, got) in mixed.iter().enumerate() {
            for i in [0, got.len() / 2, got.len() - 1] {
                let want = 0.1 * (0.1 * w1[p][i] + 0.9 * w2[p][i]) + 0.9 * w3[p][i];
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
