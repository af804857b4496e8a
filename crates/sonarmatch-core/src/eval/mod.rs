//! Evaluation of any scorer on any pair set.
