//! `reproduce`: the paper's whole experiment on one data set, as resumable steps.
//!
//! Every step keeps its small result in `REPORT/steps/<step>.json` (metrics, ROC points,
//! configuration, time taken, and the inputs it was made from) and its large outputs (pair
//! files, run directories) under `REPORT/work/`, which stays out of version control. A
//! finished step is kept while its inputs (a fingerprint of the data or of the pair files,
//! the seed, the budget or pair parameters) are unchanged, and redone otherwise; so a killed
//! run resumes where it stopped, and a report can be built over several runs (`--steps
//! two-chan-class,sift`). The report is assembled from the finished steps whose inputs
//! match the plan, and says which are missing or stale.

mod fingerprint;
mod kept_scores;
mod report;
pub mod seeds;
mod steps;

pub use fingerprint::{of_files, of_tree};
pub use report::{assemble, Assembled};
pub use steps::{
    read_record, record_state, run_step, Budget, Plan, RecordState, Step, StepInputs, StepRecord,
    PAIRS_STEP, SEEDS_SUFFIX,
};

/// Folder (inside the report folder) of the per-step results, committed with the report.
pub const STEPS_DIR: &str = "steps";
/// Folder (inside the report folder) of pair files and weights: large, never committed.
pub const WORK_DIR: &str = "work";
