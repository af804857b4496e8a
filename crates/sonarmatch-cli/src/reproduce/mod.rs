//! `reproduce`: the paper's whole experiment on one data set, as resumable steps.
//!
//! Every step keeps its small result in `REPORT/steps/<step>.json` (metrics, ROC points,
//! configuration, time taken) and its large outputs (pair files, weights) under
//! `REPORT/work/`, which stays out of version control. A finished step is never redone, so
//! a killed run resumes where it stopped, and the full report can be built over several
//! runs (`--steps two-chan-class,sift`), on different days or machines. The report is
//! assembled from whatever steps have finished.

mod report;
mod steps;

pub use report::assemble;
pub use steps::{run_step, Budget, Plan, Step};

/// Folder (inside the report folder) of the per-step results, committed with the report.
pub const STEPS_DIR: &str = "steps";
/// Folder (inside the report folder) of pair files and weights: large, never committed.
pub const WORK_DIR: &str = "work";
