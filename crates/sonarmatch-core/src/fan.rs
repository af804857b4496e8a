//! The sonar fan.
