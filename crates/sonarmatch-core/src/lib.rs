//! sonarmatch-core: everything sonarmatch needs that is not a neural network.
//!
//! In layers: without default features, the data, patches, pairs, pair files, the method
//! registry and evaluation; feature `baselines` adds the keypoint and learned baselines,
//! feature `plot` the figures and the report.
//!
//! - [`data`]: labelled sonar frames (water-tank layout, Pascal VOC, crop folders, pair CSVs).
//! - [`patch`]: 96x96 patches cut from frames, and the sonar fan they must lie in.
//! - [`pairs`]: the paper's Algorithm 1, the splits D and S, and the pair-set file format.
//! - [`scorer`]: the one trait every matcher implements (CNNs, keypoints, forests, SVMs).
//! - [`baselines`]: keypoint matchers (SIFT, SURF, ORB, AKAZE), forests and SVMs.
//! - [`eval`]: ROC, AUC, FPR95, accuracy per pair kind, plots and reports.
//! - [`descriptors`]: descriptor files, one descriptor a patch; [`retrieval`]: indexes
//!   (exact, and approximate with feature `hnsw`) and retrieval figures (mAP, recall@k).
//! - [`distance`]: the squared Euclidean distance of matchers, kernel machines and retrieval.
//! - [`synth`]: a synthetic forward-looking sonar, the built-in default data.

// Denied, not forbidden: one block may call an AVX-512 function after detecting the CPU's
// features (`baselines::keypoints::matching`, with its register loads and stores), allowed
// there alone.
#![deny(unsafe_code)]

#[cfg(feature = "baselines")]
pub mod baselines;
pub mod data;
pub mod descriptors;
pub mod distance;
pub mod error;
pub mod eval;
pub mod fan;
pub mod fit;
pub mod geometry;
pub mod io;
pub mod method;
pub mod pairs;
pub mod patch;
pub mod progress;
pub mod retrieval;
pub mod scorer;
pub mod synth;

pub use error::{Error, Result};
pub use method::{Family, Method};
pub use patch::{Patch, PATCH_PIXELS, PATCH_SIZE};
pub use scorer::{BothOrders, Ensemble, Mirrored, Scorer, TestViews};
