//! The command line end to end: one test binary for every command's integration tests, so
//! that they are linked once and run side by side in one harness (`cargo test` runs test
//! binaries one after another). Each module is one area; `common` is what they share.
//! The fuzzer (`tests/fuzz.rs`) stays a binary of its own: it installs a global allocator.

mod common;

mod evaluate;
mod fault;
mod pairs_cli;
mod reproduce_cli;
mod retrieval_cli;
mod safety_cli;
mod workflow;
