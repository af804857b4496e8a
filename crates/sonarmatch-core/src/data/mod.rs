//! Labelled frames.
