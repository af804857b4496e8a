//! Choosing a detector threshold on validation data (never on test).
//!
//! Default thresholds are made for photographs and find almost no keypoints on 96x96
//! speckled sonar patches, which leaves nearly every pair with score 0. Two rules:
//!
//! - [`tune_threshold`]: the largest threshold on a geometric grid around the default
//!   whose mean keypoints per validation patch reaches a target. Cheap, needs only
//!   patches, and says directly how many keypoints the matcher works with.
//! - [`tune_threshold_by_auc`]: the grid threshold with the best ROC AUC on the
//!   validation pairs, the figure the paper's tables report.

use super::{keypoints_per_patch, score_pair_set, KeypointMatcher, KeypointMethod, KeypointParams};
use crate::pairs::PairSet;
use crate::{Error, Result};

/// A default target for [`tune_threshold`]: enough keypoints per patch that every
/// method has some to match, few enough that a 96x96 patch is not tiled with them.
pub const DEFAULT_TARGET_KEYPOINTS: f64 = 30.0;
/// Successive grid thresholds differ by this factor (a half octave).
const GRID_FACTOR: f64 = std::f64::consts::SQRT_2;
/// Grid points above the default: the largest is `default * sqrt(2)^6 = 8 default`
/// (speckle can give too many weak keypoints at the default, as SIFT's ~80 per patch).
const GRID_STEPS_UP: i32 = 6;
/// Grid points below the default: the smallest is `default / sqrt(2)^24 = default / 4096`.
const GRID_STEPS_DOWN: i32 = 24;
/// SIFT's grid stops 12 steps below its default, at 0.04 / 64 = 0.000625: there its
/// contrast test already passes every extremum, so each lower threshold finds the same
/// keypoints (measured: the same mean keypoints per patch to three decimals from 0.000625
/// down to 0.04 / 4096, on the real pairs and on the demo's synthetic ones) and scores the
/// same AUC, and those are the grid's most expensive points (about 220 keypoints a patch).
const SIFT_GRID_STEPS_DOWN: i32 = 12;
/// AUC tuning stops once a threshold gives more keypoints per patch than this: a 96x96
/// patch has 9216 pixels, so past a few hundred keypoints they overlap heavily.
pub const MAX_KEYPOINTS_PER_PATCH: f64 = 300.0;

/// The candidate thresholds for `method`, largest first: half-octave steps from 8 times
/// the default down to 1/4096 of it (SIFT: 1/64, see [`SIFT_GRID_STEPS_DOWN`]), keeping
/// only valid ones.
pub fn threshold_grid(method: KeypointMethod) -> Vec<KeypointParams> {
    let default = KeypointParams::default_for(method);
    let steps_down = match method {
        KeypointMethod::Sift => SIFT_GRID_STEPS_DOWN,
        KeypointMethod::Surf | KeypointMethod::Orb | KeypointMethod::Akaze => GRID_STEPS_DOWN,
    };
    (-GRID_STEPS_UP..=steps_down)
        .map(|k| KeypointParams {
            detector_threshold: default.detector_threshold / GRID_FACTOR.powi(k),
            ..default
        })
        .filter(|p| p.validate(method).is_ok())
        .collect()
}

/// The largest grid threshold whose mean keypoints per patch over `val_patches` reaches
/// `target_mean_keypoints`; the smallest grid threshold when none does.
///
/// # Errors
/// [`Error::Config`] for no patches or a target that is not finite and positive;
/// extraction errors otherwise.
pub fn tune_threshold(
    method: KeypointMethod,
    val_patches: &[&crate::Patch],
    target_mean_keypoints: f64,
) -> Result<KeypointParams> {
    if val_patches.is_empty() {
        return Err(Error::Config(format!(
            "{method}: tuning a threshold needs validation patches, got none"
        )));
    }
    if !(target_mean_keypoints.is_finite() && target_mean_keypoints > 0.0) {
        return Err(Error::Config(format!(
            "{method}: target keypoints per patch must be finite and positive, got {target_mean_keypoints}"
        )));
    }
    let grid = threshold_grid(method);
    let mut chosen = KeypointParams::default_for(method);
    for params in grid {
        chosen = params;
        let matcher = KeypointMatcher::new(method, params)?;
        // Lower thresholds only add keypoints, so the first to reach the target is the
        // largest that does.
        if keypoints_per_patch(&matcher, val_patches)? >= target_mean_keypoints {
            break;
        }
    }
    Ok(chosen)
}

/// One grid point of [`tune_threshold_by_auc`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuningPoint {
    /// The parameters tried.
    pub params: KeypointParams,
    /// ROC AUC on the validation pairs.
    pub auc: f64,
    /// Mean keypoints per validation patch.
    pub keypoints_per_patch: f64,
}

/// The grid threshold with the best ROC AUC on the validation pairs (the largest
/// threshold among equal AUCs, as the cheapest), and every grid point tried.
///
/// The grid runs down from 8 times the default and stops after the first threshold giving more
/// than [`MAX_KEYPOINTS_PER_PATCH`]: lower thresholds only add keypoints and time.
///
/// # Errors
/// [`Error::Dataset`] when the pairs lack positives or negatives; scoring errors.
pub fn tune_threshold_by_auc(
    method: KeypointMethod,
    val: &PairSet,
) -> Result<(KeypointParams, Vec<TuningPoint>)> {
    let labels: Vec<bool> = val.pairs.iter().map(|p| p.label).collect();
    let mut points: Vec<TuningPoint> = Vec::new();
    for params in threshold_grid(method) {
        let scored = score_pair_set(&KeypointMatcher::new(method, params)?, val)?;
        points.push(TuningPoint {
            params,
            auc: roc_auc(&scored.scores, &labels)?,
            keypoints_per_patch: scored.keypoints_per_patch,
        });
        if scored.keypoints_per_patch > MAX_KEYPOINTS_PER_PATCH {
            break;
        }
    }
    let mut best = points.first().copied();
    for p in &points {
        if best.is_some_and(|b| p.auc > b.auc) {
            best = Some(*p);
        }
    }
    let best = best.map_or_else(|| KeypointParams::default_for(method), |b| b.params);
    Ok((best, points))
}

/// ROC AUC as the Mann-Whitney statistic: the probability that a random positive
/// scores above a random negative, ties counting one half.
///
/// # Errors
/// [`Error::Dataset`] when the lengths differ or a class is missing.
pub fn roc_auc(scores: &[f32], labels: &[bool]) -> Result<f64> {
    crate::eval::auc(scores, labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auc_by_hand() {
        // Perfect separation -> 1; reversed -> 0.
        assert_eq!(
            roc_auc(&[0.1, 0.2, 0.8, 0.9], &[false, false, true, true]).unwrap(),
            1.0
        );
        assert_eq!(
            roc_auc(&[0.9, 0.8, 0.2, 0.1], &[false, false, true, true]).unwrap(),
            0.0
        );
        // All tied -> 0.5. One positive (score 1) against negatives 0 and 1:
        // beats one, ties one -> (1 + 0.5) / 2 = 0.75.
        assert_eq!(
            roc_auc(&[3.0, 3.0, 3.0], &[true, false, true]).unwrap(),
            0.5
        );
        assert_eq!(
            roc_auc(&[1.0, 0.0, 1.0], &[true, false, false]).unwrap(),
            0.75
        );
        assert!(roc_auc(&[1.0], &[true]).is_err());
        assert!(roc_auc(&[1.0, 2.0], &[true]).is_err());
    }

    #[test]
    fn grid_holds_the_default_and_stays_valid() {
        for m in KeypointMethod::ALL {
            let grid = threshold_grid(m);
            assert!(grid.contains(&KeypointParams::default_for(m)));
            assert!(grid
                .windows(2)
                .all(|w| w[1].detector_threshold < w[0].detector_threshold));
        }
        // ORB: 20 / sqrt(2)^k for k = -6 (160 grey levels) to 8 (20/16 = 1.25); k = 9
        // gives 20/22.6 < 1, below the smallest FAST threshold: 15 points.
        assert_eq!(threshold_grid(KeypointMethod::Orb).len(), 15);
        // SIFT: 0.04 / sqrt(2)^k for k = -6 (0.32) to 12 (0.04 / 64 = 0.000625): 19 points.
        let sift = threshold_grid(KeypointMethod::Sift);
        assert_eq!(sift.len(), 19);
        assert!((sift[0].detector_threshold - 0.32).abs() < 1e-12);
        assert!((sift[18].detector_threshold - 0.000625).abs() < 1e-12);
        // SURF keeps the full range: k = -6 to 24, 31 points.
        assert_eq!(threshold_grid(KeypointMethod::Surf).len(), 31);
    }

    #[test]
    fn tuning_rejects_bad_input() {
        let p = crate::Patch::zeros();
        assert!(tune_threshold(KeypointMethod::Surf, &[], 10.0).is_err());
        assert!(tune_threshold(KeypointMethod::Surf, &[&p], 0.0).is_err());
        // A blank patch never reaches the target: the smallest grid threshold comes back.
        let params = tune_threshold(KeypointMethod::Surf, &[&p], 10.0).unwrap();
        assert_eq!(
            params,
            *threshold_grid(KeypointMethod::Surf).last().unwrap()
        );
    }
}
