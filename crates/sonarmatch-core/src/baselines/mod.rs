//! The paper's baselines: keypoint matching and learned classifiers on raw pixels.

pub mod keypoints;
pub mod learned;
