//! sonarmatch as a library: everything the command line does, callable from Rust.
//!
//! - [`Method`] (from `sonarmatch-core`'s registry): every method's name, label and family.
//! - [`fit`]: one [`FitSpec`] for any method, checked once, fitted into a run directory.
//! - [`load`] / [`scorer`]: any run directory, or a built-in matcher name, as a
//!   [`Scorer`].
//! - [`reproduce`]: the paper's experiment as resumable steps that run through the same
//!   functions, and its report.
//!
//! ```no_run
//! # fn main() -> Result<(), sonarmatch::Error> {
//! use sonarmatch::{eval, pairs::format, progress::Silent, Fit, FitData, FitSpec, Method, ParamGuard};
//! let (train, val) = (format::read("d/train.pairs".as_ref())?, format::read("d/val.pairs".as_ref())?);
//! let data = FitData { train: &train, val: Some(&val), train_path: None, val_path: None };
//! FitSpec::defaults(Method::TwoChanClass, 1).check()?.fit(&data, "runs/2ch".as_ref(), &Silent)?;
//! let scorer = sonarmatch::load("runs/2ch".as_ref())?; // any run directory
//! let test = format::read("d/test.pairs".as_ref())?;
//! let e = eval::evaluate(scorer.as_ref(), &test, &eval::EvalOptions::default(), &Silent)?;
//! assert!(e.auc > 0.5);
//! # Ok(()) }
//! ```

#![forbid(unsafe_code)]

pub mod error;
pub mod fit;
pub mod load;
pub mod reproduce;

pub use error::{Error, Result};
pub use fit::{CheckedFit, FitSpec, Preset};
pub use load::{describer, load, load_on, scorer};
pub use sonarmatch_core as core;
pub use sonarmatch_core::fit::{Fit, FitData, FitReport, ParamGuard};
pub use sonarmatch_core::{eval, pairs, progress, Family, Method, Patch, Scorer};
pub use sonarmatch_nets as nets;
