//! The learning rate over a run (`train --lr-schedule`): constant, as in the paper, or
//! decayed along a half cosine to zero by the run's last step (Loshchilov and Hutter 2017,
//! without restarts). Issue 13 lists "longer schedules with decay" among the ideas to
//! measure; the rate of every step is a function of the step's number alone, so a resumed
//! run takes exactly the rates it would have taken unstopped.

use serde::{Deserialize, Serialize};

/// How the learning rate moves from step to step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LrSchedule {
    /// The same rate at every step: the paper's, and that of runs saved before this option.
    #[default]
    Constant,
    /// `rate * (1 + cos(pi * step / steps)) / 2` at step `step` (0-based) of the run's
    /// `steps` (every epoch's batches, early stopping or not): the full rate at the first
    /// step, half of it halfway, about `rate * (pi / steps)^2 / 4` at the last.
    Cosine,
}

impl LrSchedule {
    /// Every schedule.
    pub const ALL: [LrSchedule; 2] = [LrSchedule::Constant, LrSchedule::Cosine];

    /// The `--lr-schedule` name.
    pub fn name(self) -> &'static str {
        match self {
            LrSchedule::Constant => "constant",
            LrSchedule::Cosine => "cosine",
        }
    }

    /// The learning rate of step `step` (0-based) of a run of `steps` steps whose rate is
    /// `rate`. A step past the end (a run resumed with more epochs is refused for this
    /// reason) gets the last step's rate, never a rising one.
    pub fn rate(self, rate: f64, step: usize, steps: usize) -> f64 {
        match self {
            LrSchedule::Constant => rate,
            LrSchedule::Cosine => {
                let steps = steps.max(1);
                let t = step.min(steps - 1) as f64 / steps as f64;
                rate * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }

    /// Whether the rate of a step depends on how many steps the run has: then a run
    /// cannot resume with another number of epochs.
    pub fn depends_on_length(self) -> bool {
        self != LrSchedule::Constant
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_is_the_rate_at_every_step() {
        for step in [0, 1, 677, 10_000] {
            assert_eq!(LrSchedule::Constant.rate(1e-3, step, 678), 1e-3);
        }
    }

    #[test]
    fn cosine_starts_at_the_rate_halves_halfway_and_ends_near_zero() {
        let c = LrSchedule::Cosine;
        assert_eq!(c.rate(1e-3, 0, 4), 1e-3);
        // Steps 1, 2, 3 of 4: (1 + cos(pi/4)) / 2 = 0.853553..., 1/2, (1 - cos(pi/4)) / 2.
        assert!((c.rate(1e-3, 1, 4) - 0.853_553_390_593e-3).abs() < 1e-15);
        assert!((c.rate(1e-3, 2, 4) - 0.5e-3).abs() < 1e-15);
        assert!((c.rate(1e-3, 3, 4) - 0.146_446_609_407e-3).abs() < 1e-15);
        // Past the end: the last step's rate, not a rise back up the cosine.
        assert_eq!(c.rate(1e-3, 9, 4), c.rate(1e-3, 3, 4));
        // One step: the full rate.
        assert_eq!(c.rate(1e-3, 0, 1), 1e-3);
        assert_eq!(c.rate(1e-3, 0, 0), 1e-3);
    }

    #[test]
    fn cosine_only_falls() {
        let c = LrSchedule::Cosine;
        let rates: Vec<f64> = (0..678).map(|s| c.rate(1e-3, s, 678)).collect();
        assert!(rates.windows(2).all(|w| w[1] < w[0]));
        assert!(rates[677] > 0.0 && rates[677] < 1e-8);
    }

    #[test]
    fn names_are_kebab_case_and_serde_agrees() {
        for s in LrSchedule::ALL {
            let json = serde_json::to_string(&s).unwrap();
            assert_eq!(json, format!("\"{}\"", s.name()));
        }
        assert!(!LrSchedule::Constant.depends_on_length());
        assert!(LrSchedule::Cosine.depends_on_length());
    }
}
