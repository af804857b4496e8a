//! Splits D and S.
